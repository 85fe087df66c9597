"""Corrective-matrix backends against numpy.linalg.eigh, and the kernels against their NumPy
references."""

import numpy as np
import pytest

from handik.bench.pca import planted_stream, principal_angle, random_anchor
from handik.synergy.adaptive import CorrectiveBasis
from handik.synergy.eigen import (
    BACKENDS,
    _jacobi_eigh,
    _warm_into,
    batch_candidates,
    complement_basis,
    covariance,
    push_into,
    rank_one_update,
    top_eigenvectors,
    warm_iteration,
)

D = 3


@pytest.fixture
def anchor():
    return random_anchor(3, seed=7)


def _filled(anchor, backend, n=300, extra=100, centered=True, seed=0, **options):
    """A basis after n + extra samples of a planted stream (the buffer turned over)."""
    basis = CorrectiveBasis(anchor, D, n, backend, centered=centered, **options)
    samples, directions = planted_stream(anchor, n + extra, seed=seed)
    for s in samples:
        basis.step(s)
    return basis, directions


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("centered", [True, False])
def test_every_backend_matches_eigh_of_the_buffer(anchor, backend, centered):
    basis, _ = _filled(anchor, backend, centered=centered, em_iterations=50, warm_iterations=50)
    _, K = covariance(basis.buffer, centered)
    exact, eigenvalues = top_eigenvectors(K, anchor, D)
    assert basis.n_active == D
    assert principal_angle(basis.C, exact) < 1e-6
    np.testing.assert_allclose(basis.eigenvalues, eigenvalues, rtol=1e-9)
    assert np.abs(anchor.T @ basis.C).max() < 1e-12
    np.testing.assert_allclose(basis.C.T @ basis.C, np.eye(D), atol=1e-12)


def test_em_from_a_random_start_converges_to_eigh(anchor):
    X, _ = planted_stream(anchor, 500, seed=4)
    X = X - X.mean(axis=0)
    W = np.linalg.qr(complement_basis(anchor) @ np.random.default_rng(2).normal(size=(17, D)))[0]
    Z, lam, trace = batch_candidates(X, "em", W, anchor, em_iterations=30)
    exact, eigenvalues = top_eigenvectors(X.T @ X / len(X), anchor, D)
    assert principal_angle(Z, exact) < 1e-6
    np.testing.assert_allclose(lam, eigenvalues, rtol=1e-9)
    assert trace == pytest.approx(np.trace(X.T @ X) / len(X), rel=1e-12)


def test_warm_start_tracks_the_exact_subspace_over_a_long_stream(anchor):
    """The warm block follows the exact top-3 of the same covariance within a bound set by
    subspace-iteration theory: each update turns the exact subspace by delta_t and contracts
    the error by rho_t = lambda_4 / lambda_3, so at steady state the error is about
    rho delta / (1 - rho) (to first order). The measured maximum stays below the worst such
    value (at 0.43-0.78 of it over 6 seeds x N = 100, 250, 1000), and for this stream below
    1e-3 rad."""
    n, steps = 250, 5000
    basis = CorrectiveBasis(anchor, D, n, "warm")
    samples, _ = planted_stream(anchor, n + steps, seed=9)
    previous = None
    worst_angle, worst_bound = 0.0, 0.0
    for i, s in enumerate(samples):
        basis.step(s)
        if i < n:
            continue
        exact, lam = top_eigenvectors(basis.statistics()[1], anchor, D + 1)
        exact = exact[:, :D]
        if previous is not None:
            rho = lam[D] / lam[D - 1]
            worst_bound = max(worst_bound, rho * principal_angle(previous, exact) / (1.0 - rho))
        worst_angle = max(worst_angle, principal_angle(basis.C, exact))
        previous = exact
    print(f"warm start: largest angle {worst_angle:.3e} rad, first-order bound {worst_bound:.3e} rad")
    assert worst_angle < worst_bound
    assert worst_angle < 1e-3  # the bound here is 3e-4 rad; a broken iteration shows as degrees


def test_incremental_covariance_equals_batch_after_100000_pushes(anchor):
    rng = np.random.default_rng(5)
    pushes, n = 100_000, 250
    samples = rng.normal(size=(pushes, 20)) * rng.uniform(0.05, 0.5, size=20) + rng.normal(size=20) * 0.3
    for centered in (True, False):
        basis = CorrectiveBasis(anchor, D, n, "incremental", centered=centered)
        for s in samples:
            basis.push(s)
        mean, K = basis.statistics()
        mean_ref, K_ref = covariance(samples[-n:], centered)
        assert np.linalg.norm(K - K_ref) / np.linalg.norm(K_ref) < 1e-10
        assert np.linalg.norm(mean - mean_ref) / np.linalg.norm(mean_ref) < 1e-10


@pytest.mark.parametrize("centered", [True, False])
def test_push_kernel_is_eqs_9_and_10(centered):
    rng = np.random.default_rng(6)
    n = 7
    S = np.zeros((n, 20))
    ring = np.zeros(3, dtype=np.int64)
    mean, K = np.zeros(20), np.zeros((20, 20))
    samples = rng.normal(size=(3 * n, 20))
    for i, s in enumerate(samples):
        prev_mean, prev_K, out = mean.copy(), K.copy(), S[ring[0]].copy()
        push_into(S, ring, mean, K, s, centered, True)
        if i < n:  # filling: Welford, then eq. 7 once full
            ref_mean, ref_K = covariance(samples[: i + 1], centered)
        else:
            ref_mean, ref_K = rank_one_update(prev_mean, prev_K, s, out, n, centered)
        np.testing.assert_allclose(mean, ref_mean, rtol=0, atol=1e-14)
        np.testing.assert_allclose(K, ref_K, rtol=0, atol=1e-14)
    assert ring[1] == n and ring[0] == len(samples) % n


def test_warm_kernel_equals_numpy_reference(anchor):
    X, _ = planted_stream(anchor, 400, seed=8)
    K = X.T @ X / len(X)
    rng = np.random.default_rng(3)
    W = np.linalg.qr(complement_basis(anchor) @ rng.normal(size=(17, D + 1)))[0]
    s, mean = X[-1].copy(), np.zeros(20)
    for iterations in (1, 2):
        ref, ref_lam = warm_iteration(K, anchor, W, iterations, inject=s)
        Wk, ritz, C = W.copy(), np.zeros(D + 1), np.zeros((20, D))
        b = D + 1
        work = (np.empty((20, b)), np.empty((20, b)), np.empty((20, b)), np.empty((b, b)), np.empty((b, b)))
        active = _warm_into(K, anchor, Wk, ritz, C, s, mean, False, iterations, True, *work, np.empty(b), np.empty(20))
        assert active == D
        np.testing.assert_allclose(ritz, ref_lam, rtol=1e-12)
        np.testing.assert_allclose(np.abs(np.sum(Wk * ref, axis=0)), 1.0, atol=1e-12)  # same columns up to sign


@pytest.mark.parametrize("b", [1, 2, 4, 6])
def test_jacobi_equals_eigh(b):
    A = np.random.default_rng(b).normal(size=(b, b))
    H = A @ A.T
    ref = np.linalg.eigvalsh(H)
    V = np.empty((b, b))
    Hd = H.copy()
    _jacobi_eigh(Hd, V)
    np.testing.assert_allclose(np.sort(np.diag(Hd)), ref, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(V @ np.diag(np.diag(Hd)) @ V.T, H, atol=1e-12)
    np.testing.assert_allclose(V.T @ V, np.eye(b), atol=1e-14)


def test_principal_angle_is_accurate_for_tiny_angles():
    A = np.eye(20)[:, :2]
    B = A.copy()
    B[5, 1] = 1e-9  # rotate the second column by 1e-9 rad
    assert principal_angle(A, B) == pytest.approx(1e-9, rel=1e-6)
    assert principal_angle(A, A) == 0.0


def test_degenerate_data_gives_zero_columns(anchor):
    """Fewer directions of variance than d: the missing columns are exactly zero."""
    for backend in BACKENDS:
        basis = CorrectiveBasis(anchor, D, 10, backend)
        v = complement_basis(anchor)[:, 0]
        for a in np.linspace(-1.0, 1.0, 10):  # one direction only
            basis.step(np.ascontiguousarray(a * v))
        assert basis.n_active == 1
        assert abs(abs(basis.C[:, 0] @ v) - 1.0) < 1e-12
        assert np.all(basis.C[:, 1:] == 0.0)
        np.testing.assert_allclose(basis._W.T @ basis._W, np.eye(basis.block), atol=1e-12)  # block stays full
