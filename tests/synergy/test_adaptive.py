"""AdaptiveSynergy: the ring buffer, validity bounds, the learned basis, and its helpers."""

import numpy as np
import pytest

from handik.bench.pca import planted_stream, principal_angle, random_anchor
from handik.synergy.adaptive import AdaptiveSynergy, join_anchor, reexpress
from handik.synergy.eigen import BACKENDS, complement_basis, covariance, top_eigenvectors
from handik.synergy.pca import SynergyModel


@pytest.fixture
def anchor():
    return random_anchor(3, seed=11)


@pytest.fixture
def mu():
    return np.random.default_rng(12).uniform(-0.3, 1.0, size=20)


def _model(anchor, mu, **settings) -> AdaptiveSynergy:
    """An AdaptiveSynergy on the anchor P (20, l) (columns) around mu (20,)."""
    return AdaptiveSynergy(SynergyModel(mu, anchor.T, np.zeros(anchor.shape[1]), 0.0), **settings)


def _postures(anchor, mu, n, seed=0, **kwargs):
    """Postures (n, 20) = mu + anchor-space part + planted residuals; returns (postures, residuals, dirs)."""
    residuals, directions = planted_stream(anchor, n, seed=seed, **kwargs)
    inside = np.random.default_rng(seed + 1).normal(size=(n, anchor.shape[1])) @ anchor.T
    return mu + inside + residuals, residuals, directions


def test_ring_buffer_is_fifo(anchor, mu):
    model = _model(anchor, mu, buffer_size=5)
    v = complement_basis(anchor)[:, 0]
    seen = []
    for k in range(12):
        s = (0.2 + 0.1 * k) * v  # distinct, all valid
        model.partial_fit(mu + s)
        seen.append(s)
        np.testing.assert_allclose(model.buffer_, np.array(seen[-5:]), atol=1e-14)
    assert model.n_samples_seen_ == 12 and model.n_rejected_ == 0


def test_validity_bounds_are_strict():
    """|s| <= s_min_rad or >= s_max_rad is rejected; an exact axis anchor makes |s| exact."""
    anchor = np.eye(20)[:, :3]
    model = _model(anchor, np.zeros(20), buffer_size=10, s_min_rad=0.1, s_max_rad=3.0)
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
    model = _model(anchor, mu, buffer_size=60, backend=backend)
    postures, _, _ = _postures(anchor, mu, 150, seed=2)
    for start in range(0, 150, 30):
        model.partial_fit(postures[start : start + 30])
        C = model.components_.T
        assert model.n_active_ == (3 if len(model.buffer_) == 60 else 0)
        np.testing.assert_allclose(
            C.T @ C, np.diag([1.0] * model.n_active_ + [0.0] * (3 - model.n_active_)), atol=1e-12
        )
        assert np.abs(anchor.T @ C).max() < 1e-12
        np.testing.assert_array_equal(model.anchor_.components_.T, given)
    assert model.n_active_ == 3 and model.n_updates_ > 50
    np.testing.assert_array_equal(anchor, given)
    assert not model.anchor_.components_.flags.writeable


@pytest.mark.parametrize("backend", BACKENDS)
def test_fit_equals_chain_of_partial_fit_and_batch_pca(anchor, mu, backend):
    postures, _, _ = _postures(anchor, mu, 200, seed=3)
    fitted = _model(anchor, mu, buffer_size=80, backend=backend).fit(postures)
    chained = _model(anchor, mu, buffer_size=80, backend=backend)
    for p in postures:
        assert chained.partial_fit(p) is chained
    np.testing.assert_allclose(fitted.components_.T, chained.components_.T, atol=1e-12)
    np.testing.assert_allclose(fitted.buffer_, chained.buffer_, atol=1e-14)
    assert fitted.n_samples_seen_ == chained.n_samples_seen_ == 200
    assert fitted.n_rejected_ == chained.n_rejected_
    # batch PCA of the buffer, up to sign (warm: to its tracking accuracy)
    _, K = covariance(fitted.buffer_)
    exact, eigenvalues = top_eigenvectors(K, anchor, 3)
    cosines = np.abs(np.sum(fitted.components_.T * exact, axis=0))
    np.testing.assert_allclose(cosines, 1.0, atol=1e-6 if backend in ("warm", "em") else 1e-12)
    np.testing.assert_allclose(fitted.explained_variance_, eigenvalues, rtol=1e-6)
    np.testing.assert_allclose(fitted.covariance_, K, atol=1e-13)
    np.testing.assert_allclose(fitted.mean_, fitted.buffer_.mean(axis=0), atol=1e-14)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_deep_copy_learns_on_as_the_original_and_apart_from_it(anchor, mu, backend):
    """``copy.deepcopy`` (how a handedness check's second tracker starts from what was learned):
    the copy fed the same samples as the original ends bit for bit where it does, and learning
    in one leaves the other as it was."""
    import copy

    postures, _, _ = _postures(anchor, mu, 160, seed=4)
    original = _model(anchor, mu, buffer_size=60, backend=backend).fit(postures[:100])
    copied = copy.deepcopy(original)
    np.testing.assert_array_equal(copied.components_, original.components_)
    before = original.components_
    copied.partial_fit(postures[100:130])
    np.testing.assert_array_equal(original.components_, before)
    assert copied.n_samples_seen_ == 130 and original.n_samples_seen_ == 100
    original.partial_fit(postures[100:130])
    np.testing.assert_array_equal(copied.components_, original.components_)
    np.testing.assert_array_equal(copied.buffer_, original.buffer_)
    assert not np.array_equal(copied.components_, before)  # (it did learn)


def test_planted_direction_is_learned(anchor, mu):
    postures, _, directions = _postures(anchor, mu, 400, sigmas=(0.5,), noise=0.02, seed=4)
    model = _model(anchor, mu).fit(postures)
    assert model.n_active_ == 3
    assert principal_angle(model.components_.T[:, :1], directions) < 0.01


def test_waits_for_a_full_buffer_unless_told(anchor, mu):
    postures, residuals, _ = _postures(anchor, mu, 40, seed=5)
    norms = np.linalg.norm(residuals, axis=1)
    postures = postures[(norms > 0.1) & (norms < 3.0)][:20]
    waiting = _model(anchor, mu, buffer_size=20)
    early = _model(anchor, mu, buffer_size=20, adapt_before_full=True)
    for k, p in enumerate(postures, start=1):
        waiting.partial_fit(p)
        early.partial_fit(p)
        if k < 20:
            assert waiting.n_active_ == 0 and waiting.n_updates_ == 0 and not np.any(waiting.components_.T)
        assert early.n_active_ == min(k - 1, 3)  # k centred samples span k - 1 directions
        assert early.n_updates_ == k
    assert waiting.n_active_ == 3
    np.testing.assert_allclose(np.abs(np.sum(waiting.components_.T * early.components_.T, axis=0)), 1.0, atol=1e-12)


def test_constant_offset_is_learned_only_by_the_second_moment(anchor, mu):
    offset = 0.5 * complement_basis(anchor)[:, 2]
    postures = np.tile(mu + offset, (30, 1))
    centred = _model(anchor, mu, buffer_size=30).fit(postures)
    uncentred = _model(anchor, mu, buffer_size=30, centered=False).fit(postures)
    assert centred.n_active_ == 0 and not np.any(centred.components_.T)
    assert uncentred.n_active_ == 1
    assert abs(uncentred.components_.T[:, 0] @ offset) == pytest.approx(0.5, rel=1e-12)
    assert not np.any(uncentred.components_.T[:, 1:])


def test_subspace_matrix_and_reexpress(anchor, mu):
    model = _model(anchor, mu, buffer_size=50)
    M0 = model.subspace_matrix()
    assert M0.shape == (26, 12)
    np.testing.assert_array_equal(M0[:6, :6], np.eye(6))
    np.testing.assert_array_equal(M0[6:, 6:9], anchor)
    assert not np.any(M0[6:, 9:]) and not np.any(M0[:6, 6:]) and not np.any(M0[6:, :6])
    postures, _, _ = _postures(anchor, mu, 120, seed=6)
    model.partial_fit(postures[:60])
    M_old, C_old = model.subspace_matrix(), model.components_.T
    alpha_old = np.random.default_rng(7).normal(size=(4, 12))
    model.partial_fit(postures[60:])
    M_new = model.subspace_matrix()
    alpha_new = model.reexpress(alpha_old, M_old)
    assert alpha_new.shape == (4, 12)
    # least squares: the new estimate is the projection of the old one onto the new subspace
    old = alpha_old @ M_old.T
    np.testing.assert_allclose(alpha_new @ M_new.T, old @ M_new @ M_new.T, atol=1e-12)
    np.testing.assert_allclose(alpha_new[:, :9], alpha_old[:, :9], atol=1e-12)  # pose and anchor part kept
    assert principal_angle(C_old, model.components_.T) > 1e-6  # C did change
    np.testing.assert_allclose(reexpress(alpha_old[0], M_old, M_old), alpha_old[0], atol=1e-12)


def test_join_anchor_and_expanded_model(anchor, mu):
    postures, _, _ = _postures(anchor, mu, 300, seed=8)
    model = _model(anchor, mu, n_correctives=2).fit(postures)
    P2 = join_anchor(model.anchor_.components_.T, model.components_.T)
    assert P2.shape == (20, 5)
    np.testing.assert_array_equal(P2[:, :3], anchor)
    np.testing.assert_allclose(P2.T @ P2, np.eye(5), atol=1e-12)
    assert principal_angle(P2[:, 3:], model.components_.T) < 1e-12
    assert join_anchor(anchor, np.zeros((20, 2))).shape == (20, 3)  # zero columns are dropped
    bigger = model.expanded(n_correctives=1)
    assert bigger.n_correctives == 1 and bigger.subspace_matrix().shape == (26, 12)
    np.testing.assert_allclose(bigger.anchor_.components_.T, P2, atol=0)
    # the new directions carry the variance of the buffered residuals along them
    spread = np.var(model.buffer_ @ P2[:, 3:], axis=0)
    np.testing.assert_allclose(bigger.anchor_.explained_variance_[3:], spread, rtol=1e-12)


def test_freeze_and_reset(anchor, mu):
    postures, _, _ = _postures(anchor, mu, 300, seed=9)
    model = _model(anchor, mu).fit(postures)
    C, seen = model.components_.T, model.n_samples_seen_
    model.freeze().partial_fit(postures[:50])
    np.testing.assert_array_equal(model.components_.T, C)
    assert model.frozen and model.n_samples_seen_ == seen
    with pytest.raises(RuntimeError, match="frozen"):
        model.fit(postures)
    model.freeze(False).reset()
    assert model.n_samples_seen_ == 0 and len(model.buffer_) == 0 and not np.any(model.components_.T)


def test_validation_names_the_expected_shapes(anchor, mu):
    with pytest.raises(ValueError, match="anchor must be a SynergyModel, got ndarray"):
        AdaptiveSynergy(anchor).reset()
    with pytest.raises(ValueError, match="orthonormal"):
        _model(2.0 * anchor, mu)
    with pytest.raises(ValueError, match=r"mean_ must have shape \(20,\)"):
        _model(anchor, mu[:5])
    with pytest.raises(ValueError, match=r"n_correctives must be in \[1, 20 - l\] = \[1, 17\]"):
        _model(anchor, mu, n_correctives=18).reset()
    with pytest.raises(ValueError, match="backend must be one of svd, evd, em, incremental, warm"):
        _model(anchor, mu, backend="qr").reset()
    with pytest.raises(ValueError, match="warm_iterations >= 1"):
        _model(anchor, mu, backend="warm", warm_iterations=0).reset()
    with pytest.raises(ValueError, match=r"posture must have shape \(20,\) or \(n, 20\)"):
        _model(anchor, mu).partial_fit(np.zeros(26))
    with pytest.raises(ValueError, match=r"need M_old \(26, k\)"):
        reexpress(np.zeros(5), np.zeros((26, 4)), np.zeros((26, 4)))
