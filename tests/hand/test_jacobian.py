"""Analytic Jacobians against central differences (float64, seeded poses, relative error)."""

import numpy as np
import pytest

from handik.geometry.rotations import compose_rotvec
from handik.hand.jacobian import attached_energy, normal_equations, point_jacobian
from handik.hand.kinematics import forward_kinematics, kinematics, transform_points

STEP = 1e-6


def attached_points(model, theta, rng, per_segment=3):
    """Random points near every segment's capsule, as (joints, local points, world points, segments)."""
    a = model.arrays
    segments = np.repeat(np.arange(model.n_segments), per_segment)
    t = rng.random(len(segments))
    local = a.segment_starts[segments] + t[:, None] * (a.segment_ends[segments] - a.segment_starts[segments])
    local += rng.normal(size=local.shape) * 0.01
    joints = a.segment_joints[segments]
    world = transform_points(forward_kinematics(model, theta)[joints], local)
    return joints, local, world, segments


def moved(model, theta, joints, local, column, h):
    """World positions of attached points after moving ``column`` by ``h`` (pose as an increment)."""
    theta = theta.copy()
    if 3 <= column < 6:
        increment = np.zeros(3)
        increment[column - 3] = h
        theta[3:6] = compose_rotvec(increment, theta[3:6])
    else:
        theta[column] += h
    return transform_points(forward_kinematics(model, theta)[joints], local)


def central_difference_jacobian(model, theta, joints, local):
    J = np.empty((len(joints), 3, 26))
    for c in range(26):
        J[:, :, c] = (moved(model, theta, joints, local, c, STEP) - moved(model, theta, joints, local, c, -STEP)) / (
            2 * STEP
        )
    return J


def column_relative_error(J, J_ref):
    diff = np.linalg.norm(J - J_ref, axis=(0, 1))
    scale = np.linalg.norm(J_ref, axis=(0, 1))
    return np.where(scale > 0, diff / np.where(scale > 0, scale, 1.0), diff)


def poses(model, rng, n):
    zero = np.zeros(26)
    zero[2] = 0.5
    out = [zero]
    for _ in range(n):
        theta = np.empty(26)
        theta[0:3] = rng.normal(size=3) * 0.1 + [0, 0, 0.5]
        theta[3:6] = rng.normal(size=3)
        theta[6:] = rng.uniform(model.lower[6:], model.upper[6:])
        out.append(theta)
    return out


def test_point_jacobian_matches_central_differences(model):
    rng = np.random.default_rng(2024)
    worst = 0.0
    for theta in poses(model, rng, 100):
        joints, local, world, segments = attached_points(model, theta, rng)
        J = point_jacobian(model, theta, world, segments)
        J_fd = central_difference_jacobian(model, theta, joints, local)
        worst = max(worst, column_relative_error(J, J_fd).max())
    assert worst < 1e-6, worst


def test_left_and_scaled_models_too(model):
    rng = np.random.default_rng(7)
    for variant in (model.mirrored(), model.with_scale(0.8)):
        for theta in poses(variant, rng, 5):
            joints, local, world, segments = attached_points(variant, theta, rng)
            J = point_jacobian(variant, theta, world, segments)
            J_fd = central_difference_jacobian(variant, theta, joints, local)
            assert column_relative_error(J, J_fd).max() < 1e-6


def test_jacobian_sparsity_follows_the_chains(model):
    theta = np.zeros(26)
    theta[2] = 0.5
    world = np.array([[0.1, 0.02, 0.51]])
    s = model.segment_names.index("index_dp")
    J = point_jacobian(model, theta, world, [s])
    nonzero = np.flatnonzero(np.abs(J).sum(axis=(0, 1)) > 0)
    # translation, orientation and the four index DoFs (columns 10-13)
    assert list(nonzero) == [0, 1, 2, 3, 4, 5, 10, 11, 12, 13]
    palm = point_jacobian(model, theta, world, [0])
    assert np.all(palm[:, :, 6:] == 0)


@pytest.mark.parametrize("plane_weight", [0.0, 10.0])
def test_fused_normal_equations_equal_the_dense_product(model, plane_weight):
    rng = np.random.default_rng(99)
    theta = poses(model, rng, 1)[1]
    joints, local, world, segments = attached_points(model, theta, rng, per_segment=10)
    targets = world + rng.normal(size=world.shape) * 0.003
    weights = rng.random(len(joints))
    weights[::7] = 0.0
    normals_world = rng.normal(size=world.shape)
    normals_world /= np.linalg.norm(normals_world, axis=1, keepdims=True)
    frames = forward_kinematics(model, theta)
    local_normals = np.einsum("kji,kj->ki", frames[joints, :3, :3], normals_world)

    JtJ, Jtr, energy = normal_equations(model, theta, joints, local, targets, weights, local_normals, plane_weight)

    J = point_jacobian(model, theta, world, segments)
    r = targets - world
    Q = np.eye(3) + plane_weight * np.einsum("ki,kj->kij", normals_world, normals_world)
    JtJ_dense = np.einsum("k,kai,kab,kbj->ij", weights, J, Q, J)
    Jtr_dense = np.einsum("k,kai,kab,kb->i", weights, J, Q, r)
    energy_dense = 0.5 * np.einsum("k,ka,kab,kb->", weights, r, Q, r)
    np.testing.assert_allclose(JtJ, JtJ_dense, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Jtr, Jtr_dense, rtol=1e-12, atol=1e-17)
    assert energy == pytest.approx(energy_dense, rel=1e-12)
    state = kinematics(model, theta)
    assert attached_energy(state.frames, joints, local, targets, weights, local_normals, plane_weight) == pytest.approx(
        energy_dense, rel=1e-12
    )


def test_normal_equations_need_normals_for_the_plane_term(model):
    with pytest.raises(ValueError, match="plane_weight > 0 needs local_normals"):
        normal_equations(model, np.zeros(26), [0], np.zeros((1, 3)), np.zeros((1, 3)), plane_weight=1.0)
