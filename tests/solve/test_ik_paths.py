"""The compiled whole-solve kernel (fast path) against the Python loop on NumPy kernels."""

import numpy as np
import pytest

from handik.geometry.capsules import closest_points, sample_capsule_surface
from handik.hand.collision import random_posture
from handik.hand.jacobian import normal_equations_into, normal_equations_reference
from handik.hand.kinematics import capsules, kinematics, kinematics_reference
from handik.solve.benchmark import perturbed_start
from handik.solve.ik import IKConfig, IKSolver
from handik.solve.ik_kernel import STAGES, normal_equations_moments
from handik.solve.subspace import Subspace
from handik.tracker import TrackerConfig, default_synergy


def problem(model, rng, k=300, error_deg=10.0, offset_m=0.01, noise_m=0.0):
    truth = random_posture(model, rng)
    points, *_ = sample_capsule_surface(*capsules(model, truth), k, rng)
    points = points + rng.normal(size=points.shape) * noise_m
    return truth, points, perturbed_start(model, truth, rng, error_deg, offset_m)


def test_kinematics_reference_matches_the_kernel(model, random_thetas):
    for theta in random_thetas(20):
        a, b = kinematics(model, theta), kinematics_reference(model, theta)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_allclose(x, y, atol=1e-14)


@pytest.mark.parametrize("plane_weight", [0.0, 10.0])
def test_moment_normal_equations_match_point_by_point(model, rng, plane_weight):
    """Three implementations of J^T W Q J, J^T W Q r and the energy, on residuals of 3 mm."""
    truth, points, _ = problem(model, rng, k=400)
    solver = IKSolver(model)
    solver._allocate(len(points))
    solver.correspond(truth, points)
    solver._targets += rng.normal(size=solver._targets.shape) * 0.003
    solver._weights[:] = rng.uniform(0.0, 2.0, len(points)) * (rng.random(len(points)) > 0.1)
    state = kinematics(model, truth)
    args = (*state, model.arrays.chain_dofs, solver._joints, solver._local, solver._targets, solver._weights,
            solver._local_normals, plane_weight)  # fmt: skip
    H1, g1 = np.empty((26, 26)), np.empty(26)
    e1 = normal_equations_into(*args, H1, g1)
    H2, g2 = np.empty((26, 26)), np.empty(26)
    e2 = normal_equations_moments(*args, np.empty((16, 44)), H2, g2)
    H3, g3, e3 = normal_equations_reference(*args)
    for H, g, e in ((H2, g2, e2), (H3, g3, e3)):
        np.testing.assert_allclose(H, H1, rtol=0, atol=1e-13 * np.abs(H1).max())
        np.testing.assert_allclose(g, g1, rtol=0, atol=1e-12 * np.abs(g1).max())
        assert e == pytest.approx(e1, rel=1e-12)
    np.testing.assert_array_equal(H2, H2.T)


def subspaces():
    synergy = default_synergy()
    return {
        "full": None,
        "pca-3": Subspace.from_posture_basis(synergy.basis[:, :3], synergy.mean),
        "pca-6": Subspace.from_posture_basis(synergy.basis[:, :6], synergy.mean),
    }


@pytest.mark.parametrize("space", ["full", "pca-3", "pca-6"])
@pytest.mark.parametrize("setting", ["recovery", "tracking"])
def test_fast_and_reference_paths_agree(model, space, setting):
    """Same decisions, same result: theta to 1e-9 on seeded problems (a poor start with the
    coarse-to-fine rounds, and the tracker's per-frame setting on noisy points)."""
    rng = np.random.default_rng(7)
    tracking = TrackerConfig(method="full" if space == "full" else "pca")  # the damping of the space
    config = IKConfig() if setting == "recovery" else tracking.ik_config()
    subspace = subspaces()[space]
    for _ in range(3):
        if setting == "recovery":
            _, points, start = problem(model, rng)
        else:
            _, points, start = problem(model, rng, k=256, error_deg=3.0, offset_m=0.003, noise_m=0.001)
        fast = IKSolver(model, config, "fast").solve(points, start, subspace=subspace)
        reference = IKSolver(model, config, "reference").solve(points, start, subspace=subspace)
        np.testing.assert_allclose(fast.theta, reference.theta, rtol=0, atol=1e-9)
        assert (fast.iterations, fast.rounds, fast.reason) == (reference.iterations, reference.rounds, reference.reason)
        assert fast.mean_distance_m == pytest.approx(reference.mean_distance_m, rel=1e-9, abs=1e-15)
        assert fast.energy == pytest.approx(reference.energy, rel=1e-6, abs=1e-18)


def test_fast_path_with_target_normals_matches_the_python_loop(model):
    """With normals the reference path refuses; the Python loop on the numba kernels (which
    runs when a model-to-data term is on) is then the comparison."""
    rng = np.random.default_rng(3)
    truth, points, start = problem(model, rng)
    normals = closest_points(points, *capsules(model, truth))[3]
    fast = IKSolver(model, IKConfig(), "fast").solve(points, start, target_normals=normals)
    loop = IKSolver(model, IKConfig(), "fast")
    loop._compiled = False
    looped = loop.solve(points, start, target_normals=normals)
    np.testing.assert_allclose(fast.theta, looped.theta, rtol=0, atol=1e-9)
    assert fast.iterations == looped.iterations
    with pytest.raises(ValueError, match="reference path does not match with target normals"):
        IKSolver(model, IKConfig(), "reference").solve(points, start, target_normals=normals)


def test_profile_accumulates_seconds_per_stage(model):
    rng = np.random.default_rng(5)
    _, points, start = problem(model, rng, k=200)
    solver = IKSolver(model, TrackerConfig().ik_config())
    plain = solver.solve(points, start)
    solver.profile = np.zeros(len(STAGES))
    profiled = solver.solve(points, start)
    assert np.all(solver.profile > 0) and solver.profile.sum() < 1.0
    np.testing.assert_array_equal(plain.theta, profiled.theta)


def test_unknown_path_is_refused(model):
    with pytest.raises(ValueError, match="path must be one of fast, reference"):
        IKSolver(model, path="gpu")
