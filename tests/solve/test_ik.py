import numpy as np
import pytest

from handik.bench.fit import fit_trials
from handik.geometry.capsules import sample_capsule_surface
from handik.geometry.rotations import rotvec_to_matrix
from handik.hand.collision import random_posture, self_penetration
from handik.hand.kinematics import capsules
from handik.solve.ik import IKConfig, IKSolver, apply_step, solve_ik


@pytest.mark.slow
def test_recovers_random_poses_from_perturbed_starts():
    """The acceptance experiment: 95 of 100 seeded trials to < 0.1 mm and < 0.5 degree.

    Ground truths are drawn uniformly within the joint limits and redrawn when non-adjacent
    capsules interpenetrate by more than 1 mm (a hand cannot take such a posture, and a
    buried segment cannot be observed); 1000 surface points with normals each; the start is
    15 degrees off on every angle and in orientation, and 2 cm off in position.
    """
    results = fit_trials(100, points=1000, start_error_deg=15.0, start_offset_m=0.02, seed=0)
    recovered = sum(r.recovered for r in results)
    surface = np.array([r.surface_error_mm for r in results])
    joints = np.array([r.joint_error_deg for r in results])
    print(f"recovered {recovered}/100, median surface error {np.median(surface):.2e} mm, "
          f"median joint error {np.median(joints):.2e} deg")  # fmt: skip
    assert recovered >= 95


def test_exact_start_stays_put(model):
    rng = np.random.default_rng(4)
    truth = random_posture(model, rng)
    targets, _, normals = sample_capsule_surface(*capsules(model, truth), 500, rng)
    result = IKSolver(model).solve(targets, truth, normals)
    assert result.converged and result.reason == "converged"
    np.testing.assert_allclose(result.theta, truth, atol=1e-9)
    assert result.mean_distance_m < 1e-10


def test_joint_limits_are_respected(model):
    """Targets from a posture beyond the limits: the fit stays inside them."""
    rng = np.random.default_rng(5)
    beyond = model.zero_pose()
    beyond[6:] = model.upper[6:] + 0.3  # everything over-flexed
    beyond[[6, 10, 14, 18, 22]] = 0.0  # abductions at zero keep it a plausible point set
    targets, _, _ = sample_capsule_surface(*capsules(model, beyond), 800, rng)
    start = model.zero_pose()
    start[6:] = model.upper[6:] - 0.2
    result = solve_ik(model, targets, start)
    assert np.all(result.theta[6:] <= model.upper[6:])
    assert np.all(result.theta[6:] >= model.lower[6:])
    # the flexions that the data push beyond the limit end at the limit
    flexions = [d for d in range(6, 26) if d not in (6, 10, 14, 18, 22)]
    assert np.mean(np.isclose(result.theta[flexions], model.upper[flexions], atol=1e-6)) > 0.5


def test_the_rigid_start_only_moves_the_pose(model):
    rng = np.random.default_rng(6)
    truth = random_posture(model, rng)
    targets, _, _ = sample_capsule_surface(*capsules(model, truth), 500, rng)
    start = truth.copy()
    start[0] += 0.01
    start[7] += 0.1
    solver = IKSolver(model, IKConfig(rigid_rounds=2, base_rounds=0, max_rounds=2))
    result = solver.solve(targets, start)
    np.testing.assert_array_equal(result.theta[6:], start[6:])
    assert abs(result.theta[0] - truth[0]) < 0.01


def test_apply_step_composes_the_orientation():
    theta = np.zeros(26)
    theta[3:6] = [0.0, 0.0, 0.5]
    delta = np.zeros(26)
    delta[0] = 0.1
    delta[3:6] = [0.0, 0.0, 0.25]
    delta[10] = 0.2
    out = apply_step(theta, delta)
    np.testing.assert_allclose(out[3:6], [0.0, 0.0, 0.75], atol=1e-15)
    assert out[0] == 0.1 and out[10] == 0.2
    theta[3:6] = [1.0, 0.0, 0.0]
    delta[3:6] = [0.0, 1.0, 0.0]
    np.testing.assert_allclose(
        rotvec_to_matrix(apply_step(theta, delta)[3:6]),
        rotvec_to_matrix(delta[3:6]) @ rotvec_to_matrix(theta[3:6]),
        atol=1e-15,
    )


def test_invalid_input_is_rejected(model):
    solver = IKSolver(model)
    with pytest.raises(ValueError, match=r"targets must have shape \(k, 3\)"):
        solver.solve(np.zeros((4, 2)), model.zero_pose())
    with pytest.raises(ValueError, match=r"theta0 must have shape \(26,\)"):
        solver.solve(np.zeros((4, 3)), np.zeros(20))
    with pytest.raises(ValueError, match="must be finite"):
        solver.solve(np.full((4, 3), np.nan), model.zero_pose())
    with pytest.raises(ValueError, match="target_normals must have shape"):
        solver.solve(np.zeros((4, 3)), model.zero_pose(), np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"loop must be handik\.solve\.lm\.COMPILED or INTERPRETED"):
        IKSolver(model, loop="fast")


def test_no_targets_returns_the_start(model):
    result = IKSolver(model).solve(np.zeros((0, 3)), model.zero_pose())
    assert result.reason == "no_points" and not result.converged
    np.testing.assert_array_equal(result.theta, model.zero_pose())


def test_far_targets_can_be_gated_out(model):
    rng = np.random.default_rng(8)
    truth = random_posture(model, rng)
    targets, _, _ = sample_capsule_surface(*capsules(model, truth), 600, rng)
    outliers = truth[0:3] + rng.uniform(-0.3, 0.3, size=(60, 3)) + [0, 0, 0.4]
    noisy = np.vstack([targets, outliers])
    start = truth.copy()
    start[6:] = model.clip_to_limits(start + 0.05)[6:]
    gated = solve_ik(model, noisy, start, IKConfig(max_distance_m=0.02))
    assert np.rad2deg(np.abs(gated.theta[6:] - truth[6:])).mean() < 0.5


def test_random_postures_do_not_interpenetrate(model):
    rng = np.random.default_rng(9)
    thetas = np.stack([random_posture(model, rng) for _ in range(20)])
    assert np.all(self_penetration(model, thetas) <= 1e-3)
    assert self_penetration(model, model.zero_pose()) == 0.0
