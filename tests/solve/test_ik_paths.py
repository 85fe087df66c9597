"""The one Levenberg-Marquardt loop, compiled (the fast path) and interpreted on the NumPy
specifications of its stages (the reference path): every stage kernel against its
specification, and whole fits against each other."""

import numba
import numpy as np
import pytest

from handik.bench.fit import perturbed_start
from handik.geometry.capsules import closest_points, sample_capsule_surface
from handik.hand.collision import random_posture
from handik.hand.jacobian import N_MOMENTS, normal_equations_into
from handik.hand.kinematics import capsules, kinematics, kinematics_reference
from handik.solve import lm, stages
from handik.solve.ik import IKConfig, IKSolver
from handik.solve.subspace import Subspace
from handik.synergy.pca import SynergyModel
from handik.tracker import TrackerConfig


def problem(model, rng, k=300, error_deg=10.0, offset_m=0.01, noise_m=0.0):
    truth = random_posture(model, rng)
    points, *_ = sample_capsule_surface(*capsules(model, truth), k, rng)
    points = points + rng.normal(size=points.shape) * noise_m
    return truth, points, perturbed_start(model, truth, rng, error_deg, offset_m)


def attached(model, theta, points):
    """Closest points of ``points`` at ``theta``, attached to their joints: ``(joints, local
    points, local normals)`` as the loop's correspondence step makes them."""
    seg, surface, _, normals = closest_points(points, *capsules(model, theta))
    a = model.arrays
    joints = a.segment_joints[seg]
    F = kinematics(model, theta).frames[joints]
    local = np.einsum("kji,kj->ki", F[:, :3, :3], surface - F[:, :3, 3])
    local_normals = np.einsum("kji,kj->ki", F[:, :3, :3], normals)
    return joints, local, local_normals


@numba.njit
def _compiled_joint_frames(theta, a, frames, axes, origins):
    stages.joint_frames(theta, a.parents, a.offsets, a.rest_rotations, a.joint_dofs, a.dof_axes, frames, axes, origins)


@numba.njit
def _compiled_closest(targets, starts, ends, radii, seg, surface, dist, normals, query_normals, min_cos):
    stages.closest_points(targets, starts, ends, radii, seg, surface, dist, normals, query_normals, min_cos, 1)


@numba.njit
def _compiled_normal_equations(frames, axes, origins, chain, joints, local, targets, weights, normals, w, H, g):
    moments = np.empty((frames.shape[0], N_MOMENTS))
    return stages.normal_equations(frames, axes, origins, chain, joints, local, targets, weights, normals, w, moments,
                                   H, g)  # fmt: skip


@numba.njit
def _compiled_energy(frames, joints, local, targets, weights, normals, plane_weight):
    return stages.energy(frames, joints, local, targets, weights, normals, plane_weight)


def test_compiled_stages_equal_their_specifications(model, rng, random_thetas):
    """Each stage called from compiled code (its kernel) against the same stage called from
    Python (its NumPy specification)."""
    a = model.arrays
    for theta in random_thetas(5):
        out = [np.empty((16, 4, 4)), np.empty((26, 3)), np.empty((26, 3))]
        ref = [np.empty((16, 4, 4)), np.empty((26, 3)), np.empty((26, 3))]
        _compiled_joint_frames(theta, a, *out)
        stages.joint_frames(theta, a.parents, a.offsets, a.rest_rotations, a.joint_dofs, a.dof_axes, *ref)
        for x, y in zip(out, ref, strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-14)
    truth, points, _ = problem(model, rng, k=400)
    starts, ends, radii = capsules(model, truth)
    query_normals = rng.normal(size=points.shape)
    query_normals /= np.linalg.norm(query_normals, axis=1, keepdims=True)
    for min_cos in (-2.0, 0.0, 0.5):
        kernel = [np.empty(400, dtype=np.int64), np.empty((400, 3)), np.empty(400), np.empty((400, 3))]
        spec = [np.empty(400, dtype=np.int64), np.empty((400, 3)), np.empty(400), np.empty((400, 3))]
        _compiled_closest(points, starts, ends, radii, *kernel, query_normals, min_cos)
        stages.closest_points(points, starts, ends, radii, *spec, query_normals, min_cos, 1)
        np.testing.assert_array_equal(kernel[0], spec[0])
        for x, y in zip(kernel[1:], spec[1:], strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-14)
    joints, local, local_normals = attached(model, truth, points)
    targets = points + rng.normal(size=points.shape) * 0.003
    weights = rng.uniform(0.0, 2.0, len(points)) * (rng.random(len(points)) > 0.1)
    state = kinematics(model, truth)
    for plane_weight in (0.0, 10.0):
        args = (*state, a.chain_dofs, joints, local, targets, weights, local_normals, plane_weight)
        H1, g1, H2, g2 = np.empty((26, 26)), np.empty(26), np.empty((26, 26)), np.empty(26)
        e1 = _compiled_normal_equations(*args, H1, g1)
        e2 = stages.normal_equations(*args, np.empty((16, N_MOMENTS)), H2, g2)
        np.testing.assert_allclose(H1, H2, rtol=0, atol=1e-13 * np.abs(H2).max())
        np.testing.assert_allclose(g1, g2, rtol=0, atol=1e-12 * np.abs(g2).max())
        assert e1 == pytest.approx(e2, rel=1e-12)
        energy_args = (state.frames, joints, local, targets, weights, local_normals, plane_weight)
        assert _compiled_energy(*energy_args) == pytest.approx(stages.energy(*energy_args), rel=1e-12)
        assert stages.energy(*energy_args) == pytest.approx(e2, rel=1e-12)


def test_kinematics_reference_matches_the_kernel(model, random_thetas):
    for theta in random_thetas(20):
        a, b = kinematics(model, theta), kinematics_reference(model, theta)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_allclose(x, y, atol=1e-14)


@pytest.mark.parametrize("plane_weight", [0.0, 10.0])
def test_moment_normal_equations_match_point_by_point(model, rng, plane_weight):
    """The moment kernel (fast path) against the point-by-point kernel, on residuals of 3 mm."""
    truth, points, _ = problem(model, rng, k=400)
    joints, local, local_normals = attached(model, truth, points)
    targets = points + rng.normal(size=points.shape) * 0.003
    weights = rng.uniform(0.0, 2.0, len(points)) * (rng.random(len(points)) > 0.1)
    state = kinematics(model, truth)
    args = (*state, model.arrays.chain_dofs, joints, local, targets, weights, local_normals, plane_weight)
    H1, g1 = np.empty((26, 26)), np.empty(26)
    e1 = normal_equations_into(*args, H1, g1)
    H2, g2 = np.empty((26, 26)), np.empty(26)
    e2 = _compiled_normal_equations(*args, H2, g2)
    np.testing.assert_allclose(H2, H1, rtol=0, atol=1e-13 * np.abs(H1).max())
    np.testing.assert_allclose(g2, g1, rtol=0, atol=1e-12 * np.abs(g1).max())
    assert e2 == pytest.approx(e1, rel=1e-12)
    np.testing.assert_array_equal(H2, H2.T)


def subspaces():
    synergy = SynergyModel.default()
    return {
        "full": None,
        "pca-3": Subspace.from_posture_basis(synergy.components_[:3].T, synergy.mean_),
        "pca-6": Subspace.from_posture_basis(synergy.components_[:6].T, synergy.mean_),
    }


@pytest.mark.parametrize("space", ["full", "pca-3", "pca-6"])
@pytest.mark.parametrize("setting", ["recovery", "tracking"])
def test_compiled_and_interpreted_loops_agree(model, space, setting):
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
        fast = IKSolver(model, config, lm.COMPILED).solve(points, start, subspace=subspace)
        reference = IKSolver(model, config, lm.INTERPRETED).solve(points, start, subspace=subspace)
        np.testing.assert_allclose(fast.theta, reference.theta, rtol=0, atol=1e-9)
        assert (fast.iterations, fast.rounds, fast.reason) == (reference.iterations, reference.rounds, reference.reason)
        assert fast.mean_distance_m == pytest.approx(reference.mean_distance_m, rel=1e-9, abs=1e-15)
        assert fast.energy == pytest.approx(reference.energy, rel=1e-6, abs=1e-18)


def test_loops_agree_with_target_normals(model):
    """Matching with normals (the from-scratch search's view rule) on both loops."""
    rng = np.random.default_rng(3)
    truth, points, start = problem(model, rng)
    normals = closest_points(points, *capsules(model, truth))[3]
    fast = IKSolver(model, IKConfig(), lm.COMPILED).solve(points, start, target_normals=normals)
    reference = IKSolver(model, IKConfig(), lm.INTERPRETED).solve(points, start, target_normals=normals)
    np.testing.assert_allclose(fast.theta, reference.theta, rtol=0, atol=1e-9)
    assert fast.iterations == reference.iterations


@pytest.mark.parametrize("loop", [lm.COMPILED, lm.INTERPRETED], ids=lambda loop: loop.name)
def test_profile_accumulates_seconds_per_stage(model, loop):
    rng = np.random.default_rng(5)
    _, points, start = problem(model, rng, k=200)
    solver = IKSolver(model, TrackerConfig().ik_config(), loop)
    plain = solver.solve(points, start)
    solver.profile = np.zeros(len(lm.STAGES))
    profiled = solver.solve(points, start)
    assert np.all(solver.profile > 0) and solver.profile.sum() < 5.0
    np.testing.assert_array_equal(plain.theta, profiled.theta)


def test_distances_agree(model, rng):
    truth, points, _ = problem(model, rng, k=300)
    fast = IKSolver(model, loop=lm.COMPILED).distances(truth, points + 0.002)
    reference = IKSolver(model, loop=lm.INTERPRETED).distances(truth, points + 0.002)
    np.testing.assert_allclose(fast, reference, rtol=0, atol=1e-15)
    np.testing.assert_allclose(fast, closest_points(points + 0.002, *capsules(model, truth))[2], rtol=0, atol=1e-15)
