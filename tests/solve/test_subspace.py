import numpy as np
import pytest

from handik.bench.fit import perturbed_start
from handik.geometry.capsules import sample_capsule_surface
from handik.hand.kinematics import capsules
from handik.solve.ik import IKSolver
from handik.solve.subspace import Subspace


def random_subspace(model, rng, l):
    P, _ = np.linalg.qr(rng.normal(size=(20, l)))
    mu = 0.5 * (model.lower[6:] + model.upper[6:])
    return Subspace.from_posture_basis(P, mu)


def test_subspace_validation():
    with pytest.raises(ValueError, match=r"basis must have shape \(26, m\)"):
        Subspace(np.eye(20), np.zeros(26))
    M = np.eye(26)[:, :10]
    M[6, 3] = 1.0
    with pytest.raises(ValueError, match="pass the pose through"):
        Subspace(M, np.zeros(26))
    M = np.eye(26)[:, :10] * 1.0
    M[6:, 6:] *= 2.0
    with pytest.raises(ValueError, match="orthonormal"):
        Subspace(M, np.zeros(26))
    with pytest.raises(ValueError, match="zero on the six pose"):
        Subspace(np.eye(26), np.ones(26))


def test_projection_and_coefficients(model):
    rng = np.random.default_rng(0)
    space = random_subspace(model, rng, 3)
    alpha = rng.normal(size=9) * 0.2
    theta = space.to_theta(alpha)
    np.testing.assert_allclose(space.coefficients(theta), alpha, atol=1e-14)
    np.testing.assert_allclose(space.project(theta), theta, atol=1e-14)
    off = theta.copy()
    off[10] += 0.3
    projected = space.project(off)
    np.testing.assert_allclose(space.project(projected), projected, atol=1e-14)
    assert Subspace.full().is_full and Subspace.full().dim == 26


def test_subspace_ik_recovers_a_pose_inside_the_subspace(model):
    rng = np.random.default_rng(1)
    for _ in range(5):
        space = random_subspace(model, rng, 4)
        alpha = np.zeros(10)
        alpha[:6] = model.zero_pose()[:6]
        alpha[6:] = rng.normal(size=4) * 0.15
        truth = space.to_theta(alpha)
        truth_clipped = model.clip_to_limits(truth)
        targets, _, normals = sample_capsule_surface(*capsules(model, truth), 800, rng)
        start = perturbed_start(model, truth, rng, 10.0, 0.01)
        result = IKSolver(model).solve(targets, start, normals, subspace=space)
        # the fit stays in the subspace, and finds the pose unless the limit penalty moved it
        np.testing.assert_allclose(space.project(result.theta), result.theta, atol=1e-12)
        if np.allclose(truth, truth_clipped):
            assert result.mean_distance_m < 1e-5
            np.testing.assert_allclose(result.theta[6:], truth[6:], atol=np.deg2rad(0.1))


def test_subspace_limits_are_a_penalty(model):
    """A subspace whose mean lies beyond the limits: the fit is pulled back inside."""
    rng = np.random.default_rng(2)
    P = np.zeros((20, 1))
    P[5, 0] = 1.0  # index MCP flexion only
    mu = np.zeros(20)
    space = Subspace.from_posture_basis(P, mu)
    truth = model.zero_pose()
    truth[11] = model.upper[11] + 0.3  # over-flexed beyond the limit
    targets, _, normals = sample_capsule_surface(*capsules(model, truth), 600, rng)
    result = IKSolver(model).solve(targets, model.zero_pose(), normals, subspace=space)
    assert result.theta[11] < truth[11] - 0.2
    assert result.theta[11] == pytest.approx(model.upper[11], abs=0.1)


def test_carrying_an_estimate_into_a_new_basis(model):
    rng = np.random.default_rng(3)
    old = random_subspace(model, rng, 3)
    theta = old.to_theta(np.concatenate([model.zero_pose()[:6], [0.1, -0.2, 0.05]]))
    # a new basis that contains the old one plus a direction orthogonal to it
    extra = rng.normal(size=20)
    P_old = old.basis[6:, 6:]
    extra -= P_old @ (P_old.T @ extra)
    extra /= np.linalg.norm(extra)
    new = Subspace.from_posture_basis(np.column_stack([P_old, extra]), old.mean[6:])
    np.testing.assert_allclose(new.project(theta), theta, atol=1e-13)
