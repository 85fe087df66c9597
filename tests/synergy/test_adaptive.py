"""AdaptiveSynergy: the ring buffer, validity bounds, the learned basis, and its helpers."""

import numpy as np
import pytest

from handik.synergy.adaptive import AdaptiveSynergy, join_anchor, reexpress
from handik.synergy.benchmark import planted_stream, principal_angle, random_anchor
from handik.synergy.eigen import BACKENDS, complement_basis, covariance, top_eigenvectors


@pytest.fixture
def anchor():
    return random_anchor(3, seed=11)


@pytest.fixture
def mu():
    return np.random.default_rng(12).uniform(-0.3, 1.0, size=20)


def _postures(anchor, mu, n, seed=0, **kwargs):
    """Postures (n, 20) = mu + anchor-space part + planted residuals; returns (postures, residuals, dirs)."""
    residuals, directions = planted_stream(anchor, n, seed=seed, **kwargs)
    inside = np.random.default_rng(seed + 1).normal(size=(n, anchor.shape[1])) @ anchor.T
    return mu + inside + residuals, residuals, directions


def test_ring_buffer_is_fifo(anchor, mu):
    model = AdaptiveSynergy(anchor, mu, buffer_size=5)
    v = complement_basis(anchor)[:, 0]
    seen = []
    for k in range(12):
        s = (0.2 + 0.1 * k) * v  # distinct, all valid
        model.partial_fit(mu + s)
        seen.append(s)
        np.testing.assert_allclose(model.buffer_, np.array(seen[-5:]), atol=1e-14)
    assert model.n_samples_seen_ == 12 and model.n_rejected_ == 0


def test_validity_bounds_are_strict():
    """|s| <= s_min or >= s_max is rejected; an exact axis anchor makes |s| exact."""
    anchor = np.eye(20)[:, :3]
    model = AdaptiveSynergy(anchor, np.zeros(20), buffer_size=10, s_min=0.1, s_max=3.0)
    e = np.eye(20)[5]
    for amount in (0.1, 3.0, 0.05, 3.5, 0.0):
        model.partial_fit(amount * e)
    model.partial_fit(np.full(20, np.nan))
    assert model.n_rejected_ == 6 and len(model.buffer_) == 0
    model.partial_fit(np.array([0.1000001 * e, 2.9999999 * e, 5.0 * np.eye(20)[0]]))  # the last is in the anchor
    np.testing.assert_array_equal(model.buffer_, [0.1000001 * e, 2.9999999 * e])
    assert model.n_samples_seen_ == 9 and model.n_rejected_ == 7


@pytest.mark.parametrize("backend", BACKENDS)
def test_correctives_orthonormal_orthogonal_to_anchor_and_anchor_fixed(anchor, mu, backend):
    given = anchor.copy()
    model = AdaptiveSynergy(anchor, mu, buffer_size=60, backend=backend)
    postures, _, _ = _postures(anchor, mu, 150, seed=2)
    for start in range(0, 150, 30):
        model.partial_fit(postures[start : start + 30])
        C = model.correctives_
        assert model.n_active_ == (3 if len(model.buffer_) == 60 else 0)
        np.testing.assert_allclose(
            C.T @ C, np.diag([1.0] * model.n_active_ + [0.0] * (3 - model.n_active_)), atol=1e-12
        )
        assert np.abs(anchor.T @ C).max() < 1e-12
        np.testing.assert_array_equal(model.anchor_, given)
    assert model.n_active_ == 3 and model.n_updates_ > 50
    np.testing.assert_array_equal(anchor, given)
    assert not model.anchor_.flags.writeable


@pytest.mark.parametrize("backend", BACKENDS)
def test_fit_equals_chain_of_partial_fit_and_batch_pca(anchor, mu, backend):
    postures, _, _ = _postures(anchor, mu, 200, seed=3)
    fitted = AdaptiveSynergy(anchor, mu, buffer_size=80, backend=backend).fit(postures)
    chained = AdaptiveSynergy(anchor, mu, buffer_size=80, backend=backend)
    for p in postures:
        assert chained.partial_fit(p) is chained
    np.testing.assert_allclose(fitted.correctives_, chained.correctives_, atol=1e-12)
    np.testing.assert_allclose(fitted.buffer_, chained.buffer_, atol=1e-14)
    assert fitted.n_samples_seen_ == chained.n_samples_seen_ == 200
    assert fitted.n_rejected_ == chained.n_rejected_
    # batch PCA of the buffer, up to sign (warm: to its tracking accuracy)
    _, K = covariance(fitted.buffer_)
    exact, eigenvalues = top_eigenvectors(K, anchor, 3)
    cosines = np.abs(np.sum(fitted.correctives_ * exact, axis=0))
    np.testing.assert_allclose(cosines, 1.0, atol=1e-6 if backend in ("warm", "em") else 1e-12)
    np.testing.assert_allclose(fitted.explained_variance_, eigenvalues, rtol=1e-6)
    np.testing.assert_allclose(fitted.covariance_, K, atol=1e-13)
    np.testing.assert_allclose(fitted.mean_, fitted.buffer_.mean(axis=0), atol=1e-14)


def test_planted_direction_is_learned(anchor, mu):
    postures, _, directions = _postures(anchor, mu, 400, sigmas=(0.5,), noise=0.02, seed=4)
    model = AdaptiveSynergy(anchor, mu).fit(postures)
    assert model.n_active_ == 3
    assert principal_angle(model.correctives_[:, :1], directions) < 0.01


def test_waits_for_a_full_buffer_unless_told(anchor, mu):
    postures, residuals, _ = _postures(anchor, mu, 40, seed=5)
    norms = np.linalg.norm(residuals, axis=1)
    postures = postures[(norms > 0.1) & (norms < 3.0)][:20]
    waiting = AdaptiveSynergy(anchor, mu, buffer_size=20)
    early = AdaptiveSynergy(anchor, mu, buffer_size=20, adapt_before_full=True)
    for k, p in enumerate(postures, start=1):
        waiting.partial_fit(p)
        early.partial_fit(p)
        if k < 20:
            assert waiting.n_active_ == 0 and waiting.n_updates_ == 0 and not np.any(waiting.correctives_)
        assert early.n_active_ == min(k - 1, 3)  # k centred samples span k - 1 directions
        assert early.n_updates_ == k
    assert waiting.n_active_ == 3
    np.testing.assert_allclose(np.abs(np.sum(waiting.correctives_ * early.correctives_, axis=0)), 1.0, atol=1e-12)


def test_constant_offset_is_learned_only_by_the_second_moment(anchor, mu):
    offset = 0.5 * complement_basis(anchor)[:, 2]
    postures = np.tile(mu + offset, (30, 1))
    centred = AdaptiveSynergy(anchor, mu, buffer_size=30).fit(postures)
    uncentred = AdaptiveSynergy(anchor, mu, buffer_size=30, centered=False).fit(postures)
    assert centred.n_active_ == 0 and not np.any(centred.correctives_)
    assert uncentred.n_active_ == 1
    assert abs(uncentred.correctives_[:, 0] @ offset) == pytest.approx(0.5, rel=1e-12)
    assert not np.any(uncentred.correctives_[:, 1:])


def test_subspace_matrix_and_reexpress(anchor, mu):
    model = AdaptiveSynergy(anchor, mu, buffer_size=50)
    M0 = model.subspace_matrix()
    assert M0.shape == (26, 12)
    np.testing.assert_array_equal(M0[:6, :6], np.eye(6))
    np.testing.assert_array_equal(M0[6:, 6:9], anchor)
    assert not np.any(M0[6:, 9:]) and not np.any(M0[:6, 6:]) and not np.any(M0[6:, :6])
    postures, _, _ = _postures(anchor, mu, 120, seed=6)
    model.partial_fit(postures[:60])
    M_old, C_old = model.subspace_matrix(), model.correctives_
    alpha_old = np.random.default_rng(7).normal(size=(4, 12))
    model.partial_fit(postures[60:])
    M_new = model.subspace_matrix()
    alpha_new = model.reexpress(alpha_old, M_old)
    assert alpha_new.shape == (4, 12)
    # least squares: the new estimate is the projection of the old one onto the new subspace
    old = alpha_old @ M_old.T
    np.testing.assert_allclose(alpha_new @ M_new.T, old @ M_new @ M_new.T, atol=1e-12)
    np.testing.assert_allclose(alpha_new[:, :9], alpha_old[:, :9], atol=1e-12)  # pose and anchor part kept
    assert principal_angle(C_old, model.correctives_) > 1e-6  # C did change
    np.testing.assert_allclose(reexpress(alpha_old[0], M_old, M_old), alpha_old[0], atol=1e-12)


def test_join_anchor_and_expanded_model(anchor, mu):
    postures, _, _ = _postures(anchor, mu, 300, seed=8)
    model = AdaptiveSynergy(anchor, mu, n_correctives=2).fit(postures)
    P2 = join_anchor(model.anchor_, model.correctives_)
    assert P2.shape == (20, 5)
    np.testing.assert_array_equal(P2[:, :3], anchor)
    np.testing.assert_allclose(P2.T @ P2, np.eye(5), atol=1e-12)
    assert principal_angle(P2[:, 3:], model.correctives_) < 1e-12
    assert join_anchor(anchor, np.zeros((20, 2))).shape == (20, 3)  # zero columns are dropped
    bigger = model.expanded(n_correctives=1)
    assert bigger.n_correctives == 1 and bigger.subspace_matrix().shape == (26, 12)
    np.testing.assert_allclose(bigger.anchor_, P2, atol=0)


def test_freeze_and_reset(anchor, mu):
    postures, _, _ = _postures(anchor, mu, 300, seed=9)
    model = AdaptiveSynergy(anchor, mu).fit(postures)
    C, seen = model.correctives_, model.n_samples_seen_
    model.freeze().partial_fit(postures[:50])
    np.testing.assert_array_equal(model.correctives_, C)
    assert model.frozen and model.n_samples_seen_ == seen
    with pytest.raises(RuntimeError, match="frozen"):
        model.fit(postures)
    model.freeze(False).reset()
    assert model.n_samples_seen_ == 0 and len(model.buffer_) == 0 and not np.any(model.correctives_)


def test_validation_names_the_expected_shapes(anchor, mu):
    with pytest.raises(ValueError, match=r"anchor must be a finite \(20, l\) matrix, got shape \(19, 3\)"):
        AdaptiveSynergy(anchor[:19], mu).reset()
    with pytest.raises(ValueError, match="orthonormal"):
        AdaptiveSynergy(2.0 * anchor, mu).partial_fit(mu)
    with pytest.raises(ValueError, match=r"mean must be a finite posture of shape \(20,\)"):
        AdaptiveSynergy(anchor, mu[:5]).reset()
    with pytest.raises(ValueError, match=r"n_correctives must be in \[1, 20 - l\] = \[1, 17\]"):
        AdaptiveSynergy(anchor, mu, n_correctives=18).reset()
    with pytest.raises(ValueError, match="backend must be one of svd, evd, em, incremental, warm"):
        AdaptiveSynergy(anchor, mu, backend="qr").reset()
    with pytest.raises(ValueError, match="warm_iterations >= 1"):
        AdaptiveSynergy(anchor, mu, backend="warm", warm_iterations=0).reset()
    with pytest.raises(ValueError, match=r"posture must have shape \(20,\) or \(n, 20\)"):
        AdaptiveSynergy(anchor, mu).partial_fit(np.zeros(26))
    with pytest.raises(ValueError, match=r"need M_old \(26, k\)"):
        reexpress(np.zeros(5), np.zeros((26, 4)), np.zeros((26, 4)))
