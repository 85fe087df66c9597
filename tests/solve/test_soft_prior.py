"""The soft prior of a full-space fit: its energy, both loops, and what it does to a fit."""

import numpy as np
import pytest

from handik.hand.layout import N_POSE
from handik.sensor.camera import CameraIntrinsics
from handik.solve import lm
from handik.solve.ik import IKConfig, IKSolver, _prior_arrays
from handik.solve.subspace import Subspace
from handik.synergy.pca import SynergyModel
from handik.synthetic.render import render_hand
from handik.tracker import Tracker, TrackerConfig

CAMERA = CameraIntrinsics.default()


def test_prior_energy_is_half_the_weighted_squared_distance_from_the_subspace():
    """Posture directions e_7 and e_8 (indices 6, 7), mean 0.1 on index 6: theta with 0.3 on 6,
    0.2 on 8, 0.4 on 9 lies 0.2 and 0.4 off the subspace, so 0.5 w (0.04 + 0.16) = 0.1 w."""
    basis = np.zeros((26, 8))
    basis[:6, :6] = np.eye(6)
    basis[6, 6] = basis[7, 7] = 1.0
    mean = np.zeros(26)
    mean[6] = 0.1
    Q, mu = _prior_arrays(Subspace(basis, mean))
    theta = np.zeros(26)
    theta[:3] = [0.1, -0.2, 0.5]  # (the pose is not penalised)
    theta[6], theta[8], theta[9] = 0.3, 0.2, 0.4
    assert lm.prior_energy(theta, Q, mu, 2.0) == pytest.approx(0.2)
    H, g = np.zeros((26, 26)), np.zeros(26)
    assert lm.add_prior(theta, Q, mu, 2.0, H, g) == pytest.approx(0.2)
    np.testing.assert_allclose(g[8:10], [-0.4, -0.8])  # (minus the gradient w Q (theta - mu))
    assert g[6] == 0.0 and np.all(H[:N_POSE] == 0)


def _palm_points(model, theta):
    """Points of the palm and thumb only: the four fingers hidden."""
    frame = render_hand(model, theta, CAMERA)
    fingers = [i for i, n in enumerate(model.segment_names) if n.split("_")[0] in ("index", "middle", "ring", "pinky")]
    v, u = np.nonzero((frame.depth_m > 0) & ~np.isin(frame.segment, fingers))
    return CAMERA.backproject_pixels(u, v, frame.depth_m[v, u])


@pytest.mark.parametrize("loop", [lm.COMPILED, lm.INTERPRETED], ids=lambda loop: loop.name)
def test_hidden_fingers_follow_the_prior(model, loop):
    """The fingers hidden, started with their middle joints bent 0.6 rad off the PCA space:
    without the prior they stay where they started (no point pulls them: 0.76 rad off it
    before and after), with it they move onto the subspace, while the seen palm keeps its fit."""
    synergy = SynergyModel.default().truncated(3)
    prior = Subspace.from_posture_basis(synergy.components_.T, synergy.mean_)
    truth = model.zero_pose(0.45)
    truth[N_POSE:] = synergy.mean_
    points = _palm_points(model, truth)
    start = truth.copy()
    start[12:26:4] += 0.6  # (every finger's PIP flexion)
    off = [np.linalg.norm(prior.project(start) - start)]
    fits = {w: IKSolver(model, IKConfig(prior_weight=w, max_rounds=30), loop).solve(points, start, prior=prior)
            for w in (0.0, 1e-4)}  # fmt: skip
    distance = {w: np.linalg.norm(prior.project(f.theta) - f.theta) for w, f in fits.items()}
    assert distance[0.0] > 0.8 * off[0]
    assert distance[1e-4] < 0.1 * off[0]
    assert fits[1e-4].mean_distance_m < 1e-3


def test_loops_agree_with_the_prior(model):
    synergy = SynergyModel.default().truncated(3)
    prior = Subspace.from_posture_basis(synergy.components_.T, synergy.mean_)
    truth = model.zero_pose(0.45)
    points = _palm_points(model, truth)[::7]
    start = truth.copy()
    start[12:26:4] += 0.6
    config = IKConfig(prior_weight=3e-5)
    fast = IKSolver(model, config, lm.COMPILED).solve(points, start, prior=prior)
    reference = IKSolver(model, config, lm.INTERPRETED).solve(points, start, prior=prior)
    # the fingers are held by the weak prior alone (points on the palm only): the two loops'
    # rounding differs by 2.8e-9 on an AMD EPYC (under 1e-9 on the Intel Xeon this was written on)
    np.testing.assert_allclose(fast.theta, reference.theta, rtol=0, atol=1e-8)
    assert fast.iterations == reference.iterations


def test_adaptive_soft_tracks_and_learns(model):
    """``adaptive-soft`` on 40 frames of thumb-touch: close to the truth, and its adaptive model
    (fed the full-DoF fits) updates."""
    from handik.evaluate.metrics import joint_angle_error_deg
    from handik.synthetic.render import SensorNoise
    from handik.synthetic.scenarios import scenario

    truth = scenario("thumb-touch", model).theta[:40]
    rng = np.random.default_rng(0)
    config = TrackerConfig(method="adaptive-soft", n_points=128, adapt_before_full=True)
    tracker = Tracker(model, CAMERA, config=config, initial_theta=truth[0])
    results = list(tracker.track(SensorNoise().apply(render_hand(model, t, CAMERA), CAMERA, rng) for t in truth))
    theta = np.array([r.theta for r in results])
    assert np.mean(joint_angle_error_deg(theta, truth)) < 6.0
    assert tracker.adaptive.n_updates_ > 0
