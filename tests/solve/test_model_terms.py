"""The free-space, collision and velocity terms: literal correspondences, both loops, and fits."""

import numpy as np
import pytest

from handik.geometry.capsules import segment_distances
from handik.hand.collision import self_penetration
from handik.hand.kinematics import capsules, kinematics
from handik.hand.layout import N_POSE, PARAM_NAMES
from handik.sensor.camera import CameraIntrinsics
from handik.solve import lm
from handik.solve.collisions import (
    _closest_parameters,
    checked_segments,
    collision_pairs,
    collision_targets,
    object_targets,
)
from handik.solve.free_space import free_space_targets
from handik.solve.ik import IKConfig, IKSolver, _prior_arrays
from handik.solve.silhouette import SilhouetteMap, model_sample_radii, model_samples, silhouette_targets
from handik.solve.subspace import Subspace
from handik.synergy.pca import SynergyModel
from handik.synthetic.render import render_hand

CAMERA = CameraIntrinsics.default(320, 240)
INTRINSICS = (CAMERA.fx, CAMERA.fy, CAMERA.cx, CAMERA.cy)


def _flat_hand(model):
    theta = np.zeros(26)
    theta[2] = 0.45
    return theta


# --- free space ---


def test_a_sample_in_front_of_the_measurement_is_pushed_along_its_ray_behind_it():
    """A wall measured at 0.5 m; samples of radius 0.01 at depths 0.46 (front 0.45: 5 cm in
    front, pushed to 0.51 along its ray), 0.508 (front 2 mm in front: within the 5 mm margin)
    and 0.6 (behind: hidden, not wrong)."""
    mask = np.ones((240, 320), dtype=bool)
    smap = SilhouetteMap.from_mask(mask, INTRINSICS, step=2, depth_m=np.full((240, 320), 0.5))
    local = np.array([[0.02, -0.01, 0.46], [0.0, 0.0, 0.508], [0.01, 0.01, 0.6]])
    targets, weights = local.copy(), np.full(3, -1.0)
    n = free_space_targets(np.eye(4)[None], np.zeros(3, dtype=np.int64), local, np.full(3, 0.01), smap.inside,
                           smap.depth_grid(), smap.arrays()[3], 3.0, 0.005, targets, weights)  # fmt: skip
    assert n == 1
    np.testing.assert_allclose(targets[0], local[0] * 0.51 / 0.46, atol=1e-12)
    np.testing.assert_allclose(weights, [1.0, -1.0, -1.0])  # (3 / 3 samples; the others left as they were)
    np.testing.assert_array_equal(targets[1:], local[1:])


def test_the_map_depth_is_the_nearest_measured_beside_each_cell_and_none_where_only_grown():
    """A mask of columns 100-199, measured at 0.5 m left of column 150 and 0.6 m from it, grown
    by 2 pixels, every pixel a cell: a cell beside the step sees the nearer 0.5 m, one two
    cells into the far side 0.6 m; the grown rim has no depth."""
    mask = np.zeros((240, 320), dtype=bool)
    mask[:, 100:200] = True
    depth = np.where(np.arange(320) < 150, 0.5, 0.6) * mask
    smap = SilhouetteMap.from_mask(mask, INTRINSICS, step=1, margin_px=5, grow_px=2, depth_m=depth)
    grid = smap.depth_grid()
    column = {u: grid[120, u - smap.u0] for u in (98, 99, 100, 149, 150, 151, 152, 199, 200)}
    assert column[98] == 0.0  # (grown, one cell from the first grown column: no measurement beside it)
    assert column[99] == 0.5 and column[100] == 0.5  # (beside the mask's first column)
    assert column[150] == 0.5 and column[151] == 0.6 and column[152] == 0.6
    assert column[199] == 0.6 and column[200] == 0.6
    assert smap.inside[120, 98 - smap.u0]


def test_a_map_without_depth_has_no_free_space():
    smap = SilhouetteMap.from_mask(np.ones((240, 320), dtype=bool), INTRINSICS, step=2)
    local = np.array([[0.0, 0.0, 0.3]])
    weights = np.zeros(1)
    args = (smap.inside, smap.depth_grid(), smap.arrays()[3], 1.0, 0.005, local.copy(), weights)
    assert free_space_targets(np.eye(4)[None], np.zeros(1, dtype=np.int64), local, np.zeros(1), *args) == 0


def test_sample_radii_match_the_samples(model):
    joints, _ = model_samples(model)
    radii = model_sample_radii(model)
    assert radii.shape == joints.shape
    assert np.count_nonzero(radii == 0) == 5  # the five fingertips' far ends lie on the surface


def _free_samples(model, theta, smap):
    joints, local = model_samples(model)
    frames = kinematics(model, theta).frames
    targets, weights = np.empty((len(joints), 3)), np.zeros(len(joints))
    silhouette_targets(frames, joints, local, *smap.arrays(), 1.0, targets, weights)
    return free_space_targets(frames, joints, local, model_sample_radii(model), smap.inside, smap.depth_grid(),
                              smap.arrays()[3], 1.0, 0.005, targets, weights)  # fmt: skip


def _without_index(model, truth):
    """The points of every segment but the index finger's (as if segmentation lost them), and
    the map of the whole measured depth."""
    frame = render_hand(model, truth, CAMERA)
    index = [i for i, name in enumerate(model.segment_names) if name.startswith("index")]
    v, u = np.nonzero((frame.depth_m > 0) & ~np.isin(frame.segment, index))
    points = CAMERA.backproject_pixels(u, v, frame.depth_m[v, u])[::3]
    return points, SilhouetteMap.around_hand(frame.depth_m, frame.depth_m > 0, INTRINSICS, 2)


def test_a_finger_bent_towards_the_camera_is_taken_out_of_free_space(model):
    """The index finger's points are lost, the camera saw its straight surface; the fit starts
    with its PIP bent 57 degrees, the middle and distal phalanges in front of that surface
    (6 samples in free space). Data alone leave them there; with the term none stays in front."""
    truth = _flat_hand(model)
    points, smap = _without_index(model, truth)
    start = truth.copy()
    start[PARAM_NAMES.index("index_pip_flex")] = 1.0
    assert _free_samples(model, start, smap) == 6
    data_only = IKSolver(model, IKConfig()).solve(points, start, silhouette=smap)
    pushed = IKSolver(model, IKConfig(free_space_weight=3.0)).solve(points, start, silhouette=smap)
    assert _free_samples(model, data_only.theta, smap) >= 5
    assert _free_samples(model, pushed.theta, smap) == 0
    assert pushed.mean_distance_m < 1e-3  # (the points stay explained)


@pytest.mark.parametrize("terms", [{"free_space_weight": 3.0}, {"collision_weight": 1.0},
                                   {"free_space_weight": 1.0, "silhouette_weight": 1.0, "collision_weight": 1.0}],
                         ids=["free-space", "collisions", "all"])  # fmt: skip
def test_loops_agree_with_the_model_terms(model, terms):
    truth = _flat_hand(model)
    points, smap = _without_index(model, truth)
    start = truth.copy()
    start[PARAM_NAMES.index("index_pip_flex")] = 1.0
    start[PARAM_NAMES.index("index_mcp_abd")] = model.lower[PARAM_NAMES.index("index_mcp_abd")]
    start[PARAM_NAMES.index("middle_mcp_abd")] = model.upper[PARAM_NAMES.index("middle_mcp_abd")]
    config = IKConfig(**terms)
    fast = IKSolver(model, config, lm.COMPILED).solve(points, start, silhouette=smap)
    reference = IKSolver(model, config, lm.INTERPRETED).solve(points, start, silhouette=smap)
    np.testing.assert_allclose(fast.theta, reference.theta, rtol=0, atol=1e-9)
    assert (fast.iterations, fast.rounds) == (reference.iterations, reference.rounds)


# --- collisions ---


def test_closest_parameters_agree_with_the_vectorised_segment_distance(rng):
    """1000 random segment pairs (some degenerate): the scalar closest points' distance equals
    :func:`segment_distances`."""
    p0, p1, q0, q1 = (rng.normal(size=(1000, 3)) for _ in range(4))
    p1[:50] = p0[:50]  # point-like first segments
    q1[50:100] = q0[50:100]  # point-like second segments
    q1[100:150] = q0[100:150] + 2 * (p1[100:150] - p0[100:150])  # parallel
    distances = []
    for a, b, c, d in zip(p0, p1, q0, q1, strict=True):
        s, t = _closest_parameters(a, b - a, c, d - c)
        assert 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0
        distances.append(np.linalg.norm(a + s * (b - a) - c - t * (d - c)))
    np.testing.assert_allclose(distances, segment_distances(p0, p1, q0, q1), rtol=0, atol=1e-12)


def test_two_overlapping_capsules_get_targets_half_the_penetration_apart():
    """Two parallel capsules of radius 0.01 along x, 0.015 apart in y: 5 mm of overlap, so
    each closest axis point's target moves 2.5 mm away from the other; a third, far away,
    overlaps nothing."""
    starts = np.array([[0.0, 0.0, 0.5], [0.0, 0.015, 0.5], [0.0, 0.5, 0.5]])
    ends = starts + [0.04, 0.0, 0.0]
    frames = np.eye(4)[None].repeat(3, axis=0)
    pairs = np.array([[0, 1], [0, 2]])
    joints, local, targets, weights = np.zeros(4, dtype=np.int64), np.zeros((4, 3)), np.zeros((4, 3)), np.zeros(4)
    deepest = collision_targets(frames, np.arange(3), starts, ends, np.full(3, 0.01), pairs, 2.0, joints, local,
                                targets, weights)  # fmt: skip
    assert deepest == pytest.approx(0.005)
    np.testing.assert_array_equal(joints, [0, 1, 0, 2])
    np.testing.assert_allclose(weights, [2.0, 2.0, 0.0, 0.0])
    np.testing.assert_allclose(targets[1] - targets[0], [0.0, 0.02, 0.0], atol=1e-12)
    np.testing.assert_allclose(local[:2, 1], [0.0, 0.015], atol=1e-12)  # (the points in their joints' frames)


def test_collision_pairs_leave_out_the_forearm(model):
    pairs = collision_pairs(model)
    assert model.segment_names.index("forearm") not in pairs
    assert len(pairs) > 100 and np.all(pairs[:, 0] < pairs[:, 1])


def test_fingers_pushed_into_each_other_are_pushed_apart(model):
    """The index finger's points lost; the fit starts with the index and the middle finger
    spread towards each other to their limits (18 mm of overlap). Data alone leave the index
    inside the middle finger (over 5 mm); with the term they do not overlap."""
    truth = _flat_hand(model)
    points, _ = _without_index(model, truth)
    start = truth.copy()
    start[PARAM_NAMES.index("index_mcp_abd")] = model.lower[PARAM_NAMES.index("index_mcp_abd")]
    start[PARAM_NAMES.index("middle_mcp_abd")] = model.upper[PARAM_NAMES.index("middle_mcp_abd")]
    assert self_penetration(model, start) > 0.015
    data_only = IKSolver(model, IKConfig()).solve(points, start)
    pushed = IKSolver(model, IKConfig(collision_weight=1.0)).solve(points, start)
    assert self_penetration(model, data_only.theta) > 0.005
    assert self_penetration(model, pushed.theta) < 0.5e-3
    assert pushed.mean_distance_m < 1e-3


# --- a held object ---


def test_a_capsule_in_a_held_object_gets_a_target_the_whole_penetration_out():
    """Two hand capsules of radius 0.01 along x, one in a held object (a capsule of radius 0.02
    along x, 0.015 away in y: 15 mm of overlap), one far from it, and a third inside the object
    but not checked (the forearm stub): one target, moved 15 mm away from the object's axis
    (the object does not move)."""
    starts = np.array([[0.0, 0.0, 0.5], [0.0, 0.5, 0.5], [0.0, 0.015, 0.5]])
    ends = starts + [0.04, 0.0, 0.0]
    frames = np.eye(4)[None].repeat(3, axis=0)
    held = (np.array([[0.0, 0.015, 0.5]]), np.array([[0.04, 0.015, 0.5]]), np.array([0.02]))
    joints, local, targets, weights = np.zeros(3, dtype=np.int64), np.zeros((3, 3)), np.zeros((3, 3)), np.ones(3)
    deepest = object_targets(frames, np.arange(3), starts, ends, np.full(3, 0.01), np.array([True, True, False]),
                             *held, 2.0, joints, local, targets, weights)  # fmt: skip
    assert deepest == pytest.approx(0.015)
    np.testing.assert_allclose(weights, [2.0, 0.0, 0.0])
    np.testing.assert_array_equal(joints, [0, 1, 2])
    np.testing.assert_allclose(targets[0] - local[0], [0.0, -0.015, 0.0], atol=1e-12)  # (identity frames)


def _index_in_a_ball(model):
    """The flat hand without the index finger's points, a start with its PIP bent 57 degrees,
    and a ball (radius 12 mm) around the bent finger's tip that the straight finger is clear of."""
    truth = _flat_hand(model)
    points, _ = _without_index(model, truth)
    start = truth.copy()
    start[PARAM_NAMES.index("index_pip_flex")] = 1.0
    tip = capsules(model, start)[1][model.segment_names.index("index_dp")]
    ball = (tip[None], tip[None], np.array([0.012]))
    return truth, points, start, ball


def test_a_finger_curled_into_a_held_object_is_kept_out_of_it(model):
    """:func:`_index_in_a_ball`: the data alone leave the hidden finger in the ball; with the
    collision term and the ball as a held object it leaves it, the other points explained."""
    from handik.synthetic.scenes import penetration

    truth, points, start, ball = _index_in_a_ball(model)
    assert penetration(model, truth, ball) < 0 and penetration(model, start, ball) > 0.015
    data_only = IKSolver(model, IKConfig()).solve(points, start, objects=ball)  # (weight 0: the term is off)
    pushed = IKSolver(model, IKConfig(collision_weight=1.0)).solve(points, start, objects=ball)
    assert penetration(model, data_only.theta, ball) > 0.01
    assert penetration(model, pushed.theta, ball) < 1e-3
    assert pushed.mean_distance_m < 1e-3
    assert checked_segments(model).sum() == len(model.segment_names) - 1  # (all but the forearm stub)


def test_loops_agree_with_a_held_object(model):
    """Compiled and interpreted loops, 8 rounds with the finger being pushed out of the ball.
    (Run to convergence they part by 7e-6 rad: the finger ends on the ball's surface, where
    its slot switches on and off from round to round with the last bits of the overlap.)"""
    _, points, start, ball = _index_in_a_ball(model)
    config = IKConfig(collision_weight=1.0, max_rounds=8)
    fast = IKSolver(model, config, lm.COMPILED).solve(points, start, objects=ball)
    reference = IKSolver(model, config, lm.INTERPRETED).solve(points, start, objects=ball)
    np.testing.assert_allclose(fast.theta, reference.theta, rtol=0, atol=1e-9)
    assert (fast.iterations, fast.rounds) == (reference.iterations, reference.rounds)


def test_the_held_objects_are_checked():
    from handik.solve.ik import _object_arrays

    with pytest.raises(ValueError, match="objects must be finite"):
        _object_arrays((np.zeros((1, 3)), np.zeros((2, 3)), np.ones(1)))
    with pytest.raises(ValueError, match="objects must be finite"):
        _object_arrays((np.full((1, 3), np.nan), np.zeros((1, 3)), np.ones(1)))


# --- velocity prior ---


def test_velocity_prior_arrays_are_the_sum_of_both_priors():
    """The combined quadratic equals the soft prior plus the velocity prior up to a constant:
    the same energy differences between any two postures."""
    rng = np.random.default_rng(3)
    synergy = SynergyModel.default().truncated(3)
    prior = Subspace.from_posture_basis(synergy.components_.T, synergy.mean_)
    previous = rng.normal(size=26) * 0.3
    Q, mean = _prior_arrays(prior, 2e-5, previous, 5e-5)
    Qs, ms = _prior_arrays(prior)

    def separate(theta):
        d = theta[N_POSE:] - previous[N_POSE:]
        return lm.prior_energy(theta, Qs, ms, 2e-5) + 0.5 * 5e-5 * d @ d

    a, b = rng.normal(size=(2, 26)) * 0.3
    combined = lm.prior_energy(a, Q, mean, 1.0) - lm.prior_energy(b, Q, mean, 1.0)
    assert combined == pytest.approx(separate(a) - separate(b), rel=1e-9)
    assert np.all(Q[:N_POSE] == 0) and np.all(Q[:, :N_POSE] == 0)
    # the velocity prior alone: centred on the previous posture
    Qv, mv = _prior_arrays(None, 1.0, previous, 5e-5)
    np.testing.assert_allclose(np.diag(Qv)[N_POSE:], 5e-5)
    np.testing.assert_allclose(mv[N_POSE:], previous[N_POSE:])


@pytest.mark.parametrize("loop", [lm.COMPILED, lm.INTERPRETED], ids=lambda loop: loop.name)
def test_a_hidden_finger_stays_where_it_was(model, loop):
    """The index finger's points lost; the fit starts from a wrong index (PIP 0.6 rad) while the
    previous frame had it straight. Without the prior it stays bent; with it it returns to the
    previous frame's posture, and the seen fingers keep their fit."""
    truth = _flat_hand(model)
    points, _ = _without_index(model, truth)
    pip = PARAM_NAMES.index("index_pip_flex")
    start = truth.copy()
    start[pip] = 0.6
    fits = {w: IKSolver(model, IKConfig(velocity_weight=w), loop).solve(points, start, previous=truth)
            for w in (0.0, 1e-4)}  # fmt: skip
    assert abs(fits[0.0].theta[pip]) > 0.4
    assert abs(fits[1e-4].theta[pip]) < 0.05
    assert fits[1e-4].mean_distance_m < 1e-3


def test_the_velocity_prior_applies_in_a_subspace_too(model):
    """In the full 20-dimensional posture subspace (an explicit basis), the prior moves the fit
    as in the full space."""
    truth = _flat_hand(model)
    points, _ = _without_index(model, truth)
    pip = PARAM_NAMES.index("index_pip_flex")
    start = truth.copy()
    start[pip] = 0.6
    subspace = Subspace.from_posture_basis(np.eye(20), np.zeros(20))
    fits = [IKSolver(model, IKConfig(velocity_weight=w)).solve(points, start, subspace=subspace, previous=truth)
            for w in (0.0, 1e-4)]  # fmt: skip
    assert abs(fits[0].theta[pip]) > 0.4 and abs(fits[1].theta[pip]) < 0.05
