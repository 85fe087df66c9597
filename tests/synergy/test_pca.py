import itertools
import pickle
from pathlib import Path

import numpy as np
import pytest

from handik.hand.layout import POSTURE_NAMES
from handik.synergy.pca import (
    SynergyModel,
    compare_spectra,
    principal_angles,
    reconstruction_errors,
)
from handik.synergy.postures import load_postures

FINGERFIST = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "postures" / "fingerfist.txt"


def _correlated(n, rng):
    """Postures (n, 20) with a decaying, distinct spectrum (so eigenvectors are well defined)."""
    Q, _ = np.linalg.qr(rng.normal(size=(20, 20)))
    scales = 0.8 ** np.arange(20)
    return rng.normal(size=(n, 20)) * scales @ Q.T + rng.normal(size=20) * 0.3


def test_fit_agrees_with_eigh_of_the_covariance(rng):
    X = _correlated(500, rng)
    model = SynergyModel.fit(X)
    w, V = np.linalg.eigh(np.cov(X.T))
    w, V = w[::-1], V[:, ::-1]
    np.testing.assert_allclose(model.explained_variance_, w, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(np.abs(np.sum(model.components_.T * V, axis=0)), 1.0, rtol=0, atol=1e-10)
    np.testing.assert_allclose(model.components_ @ model.components_.T, np.eye(20), rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.mean_, X.mean(axis=0), rtol=0, atol=1e-14)
    largest = model.components_[np.arange(20), np.abs(model.components_).argmax(axis=1)]
    assert np.all(largest > 0)  # the documented sign convention
    np.testing.assert_allclose(model.explained_variance_ratio_.sum(), 1.0, rtol=1e-14)
    assert model.n_samples_ == 500 and model.n_components_ == 20


def test_literal_small_example_and_basis_completion():
    X = np.zeros((4, 20))
    X[:, 0] = [1.0, -1.0, 0.0, 0.0]
    X[:, 1] = [0.0, 0.0, 2.0, -2.0]
    model = SynergyModel.fit(X, n_components=2)
    np.testing.assert_allclose(model.explained_variance_, [8 / 3, 2 / 3], rtol=1e-14, atol=1e-15)
    assert model.total_variance_ == pytest.approx(10 / 3, rel=1e-14)
    np.testing.assert_allclose(model.components_[0], np.eye(20)[1], atol=1e-15)
    np.testing.assert_allclose(model.components_[1], np.eye(20)[0], atol=1e-15)
    full = SynergyModel.fit(X)  # 4 postures, still 20 orthonormal directions
    np.testing.assert_allclose(full.components_ @ full.components_.T, np.eye(20), rtol=0, atol=1e-12)
    np.testing.assert_allclose(full.explained_variance_[:3], [8 / 3, 2 / 3, 0.0], rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(model.explained_variance_ratio_, [0.8, 0.2], rtol=1e-14)
    np.testing.assert_allclose(full.cumulative_variance_ratio_[[0, 1, 19]], [0.8, 1.0, 1.0], rtol=1e-14)


def test_project_reconstruct_and_the_residual_of_eq_6(rng):
    X = _correlated(300, rng)
    model = SynergyModel.fit(X, n_components=4)
    x = X[:7]
    alpha = model.transform(x)
    assert alpha.shape == (7, 4)
    np.testing.assert_allclose(model.inverse_transform(alpha) + model.residual(x), x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.residual(x) @ model.components_.T, 0.0, atol=1e-12)
    inside = model.inverse_transform(rng.normal(size=(3, 4)))
    np.testing.assert_allclose(model.residual(inside), 0.0, atol=1e-12)
    # eq. (6) on full parameter vectors, literally: (I - M M^T)(theta - mu)
    theta = np.hstack([rng.normal(size=(7, 6)), x])
    M, mu = model.subspace_matrix(), model.mean_theta()
    expected = (theta - mu) @ (np.eye(26) - M @ M.T).T
    np.testing.assert_allclose(model.residual(theta), expected, rtol=0, atol=1e-12)
    assert np.all(model.residual(theta)[:, :6] == 0.0)


def test_batched_shapes_match_single_calls(rng):
    model = SynergyModel.fit(_correlated(100, rng), n_components=3)
    for shape in [(), (1,), (2, 3)]:
        x = rng.normal(size=shape + (20,))
        assert model.transform(x).shape == shape + (3,)
        assert model.inverse_transform(model.transform(x)).shape == shape + (20,)
        assert model.residual(x).shape == shape + (20,)
        flat = x.reshape(-1, 20)
        single = np.array([model.transform(v) for v in flat]).reshape(-1, 3)
        np.testing.assert_allclose(model.transform(x).reshape(-1, 3), single, rtol=0, atol=1e-14)


def test_subspace_matrix_is_blockdiag_of_identity_and_anchor(rng):
    model = SynergyModel.fit(_correlated(100, rng), n_components=3)
    M = model.subspace_matrix()
    assert M.shape == (26, 9)
    np.testing.assert_array_equal(M[:6, :6], np.eye(6))
    np.testing.assert_array_equal(M[6:, 6:], model.components_.T)
    assert np.all(M[:6, 6:] == 0) and np.all(M[6:, :6] == 0)
    np.testing.assert_allclose(M.T @ M, np.eye(9), rtol=0, atol=1e-12)
    mu = model.mean_theta()
    assert mu.shape == (26,) and np.all(mu[:6] == 0) and np.array_equal(mu[6:], model.mean_)


def test_truncated_and_bad_arguments(rng):
    X = _correlated(50, rng)
    model = SynergyModel.fit(X)
    three = model.truncated(3)
    np.testing.assert_array_equal(three.components_, model.components_[:3])
    np.testing.assert_array_equal(three.explained_variance_, model.explained_variance_[:3])
    assert three.total_variance_ == model.total_variance_
    with pytest.raises(ValueError, match="cannot keep 4"):
        three.truncated(4)
    with pytest.raises(ValueError, match="between 1 and 20, got 0"):
        SynergyModel.fit(X, n_components=0)
    with pytest.raises(ValueError, match=r"shape \(n, 20\), got \(50, 19\)"):
        SynergyModel.fit(X[:, :19])
    with pytest.raises(ValueError, match="at least 2 postures"):
        SynergyModel.fit(X[:1])
    bad = X.copy()
    bad[3, 4] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        SynergyModel.fit(bad)
    with pytest.raises(ValueError, match=r"coefficients must have shape \(\.\.\., 3\)"):
        three.inverse_transform(np.zeros(4))
    with pytest.raises(ValueError, match="orthonormal"):
        SynergyModel(np.zeros(20), np.ones((2, 20)), np.zeros(2), 1.0)
    with pytest.raises(ValueError, match=r"explained_variance_ must have shape \(2,\)"):
        SynergyModel(np.zeros(20), np.eye(20)[:2], np.zeros(20), 1.0)


def test_save_load_is_exact(tmp_path, rng):
    model = SynergyModel.fit(_correlated(200, rng), n_components=5, source="somewhere.txt")
    path = tmp_path / "model.npz"
    model.save(path)
    loaded = SynergyModel.load(path)
    for name in ("mean_", "components_", "explained_variance_", "total_variance_"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(model, name))
    assert (loaded.n_samples_, loaded.source, loaded.n_components_) == (200, "somewhere.txt", 5)
    with np.load(path, allow_pickle=False) as data:
        assert str(data["format"]) == "handik-synergy-model" and int(data["version"]) == 2


def test_loads_the_first_format_version(tmp_path, rng):
    """Version 1 stored the basis in columns (20, l) and the whole spectrum (20,)."""
    full = SynergyModel.fit(_correlated(200, rng))
    path = tmp_path / "v1.npz"
    np.savez(path, format=np.array("handik-synergy-model"), version=np.array(1), posture_names=np.array(POSTURE_NAMES),
             mean=full.mean_, basis=full.components_[:4].T, variances=full.explained_variance_,
             n_samples=np.array(200), source=np.array("old.txt"))  # fmt: skip
    loaded = SynergyModel.load(path)
    four = full.truncated(4)
    for name in ("mean_", "components_", "explained_variance_"):
        np.testing.assert_array_equal(getattr(loaded, name), getattr(four, name))
    assert loaded.total_variance_ == pytest.approx(full.total_variance_, rel=1e-15)
    assert (loaded.n_samples_, loaded.source) == (200, "old.txt")


def test_load_refuses_pickles_object_arrays_and_malformed_files(tmp_path, rng):
    model = SynergyModel.fit(_correlated(50, rng), n_components=2)
    pickled = tmp_path / "pickled.npz"
    pickled.write_bytes(pickle.dumps(model))
    with pytest.raises(ValueError, match=r"pickled\.npz: refusing pickled data"):
        SynergyModel.load(pickled)
    objects = tmp_path / "objects.npz"
    arrays = {"format": np.array("handik-synergy-model"), "version": np.array(1)}
    np.savez(objects, **arrays, posture_names=np.array([object()] * 20, dtype=object))
    with pytest.raises(ValueError, match=r"objects\.npz: cannot load synergy model .*[Oo]bject arrays"):
        SynergyModel.load(objects)
    good = tmp_path / "good.npz"
    model.save(good)
    with np.load(good) as data:
        contents = dict(data)
    for change, message in [
        ({"format": np.array("something-else")}, "'format' must be 'handik-synergy-model'"),
        ({"version": np.array(7)}, "unsupported version 7"),
        ({"components": contents["components"] * 2}, "the rows of components_ must be orthonormal"),
        ({"mean": np.zeros(19)}, r"mean_ must have shape \(20,\)"),
    ]:
        broken = tmp_path / "broken.npz"
        np.savez(broken, **{**contents, **change})
        with pytest.raises(ValueError, match=rf"broken\.npz: cannot load synergy model \({message}"):
            SynergyModel.load(broken)
    missing = tmp_path / "missing.npz"
    np.savez(missing, **{k: v for k, v in contents.items() if k != "explained_variance"})
    with pytest.raises(ValueError, match=r"missing\.npz: cannot load synergy model .*explained_variance"):
        SynergyModel.load(missing)
    plain = tmp_path / "plain.npy"
    np.save(plain, np.zeros(3))
    with pytest.raises(ValueError, match=r"plain\.npy: not a synergy model"):
        SynergyModel.load(plain)
    with pytest.raises(FileNotFoundError):
        SynergyModel.load(tmp_path / "absent.npz")


def test_principal_angles_literal():
    A = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
    c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    B = np.array([[1.0, 0.0], [0.0, c], [0.0, s]])
    np.testing.assert_allclose(np.degrees(principal_angles(A, B)), [0.0, 30.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(principal_angles(A, A @ np.array([[2.0, 1.0], [0.0, 3.0]])), 0.0, atol=1e-7)


def test_reconstruction_errors_shrink_to_zero(rng):
    X = _correlated(200, rng)
    model = SynergyModel.fit(X)
    errors = reconstruction_errors(model, X, 20)
    assert [e.n_components for e in errors] == list(range(1, 21))
    rms = [e.rms_deg for e in errors]
    assert all(a >= b for a, b in itertools.pairwise(rms))
    assert errors[-1].max_abs_deg < 1e-10
    # rms of the residual is sqrt(sum of the dropped variances * (n-1)/n / 20), in degrees
    dropped = model.explained_variance_[3:].sum() * (len(X) - 1) / len(X) / 20
    np.testing.assert_allclose(errors[2].rms_deg, np.degrees(np.sqrt(dropped)), rtol=1e-10)


@pytest.mark.skipif(not FINGERFIST.exists(), reason="../shared/data is not present")
def test_fingerfist_spectrum_and_the_default_corpus():
    data = load_postures(FINGERFIST)
    result = compare_spectra(data.postures, load_postures("default").postures, max_components=6)
    ratio = result.model.explained_variance_ratio_
    cumulative = result.model.cumulative_variance_ratio_
    print("\n  l   fingerfist %  cumulative %   default %  cumulative %")
    for i in range(6):
        print(
            f"{i + 1:3d} {100 * ratio[i]:13.2f} {100 * cumulative[i]:13.2f} "
            f"{100 * result.reference.explained_variance_ratio_[i]:11.2f} "
            f"{100 * result.reference.cumulative_variance_ratio_[i]:13.2f}"
        )
    print("principal angles, top-3 subspaces (deg):", np.round(result.angles_deg, 1))
    # the data README: about 71 % for the first component, about 94 % for five
    np.testing.assert_allclose(ratio[0], 0.71262, rtol=0, atol=5e-5)
    np.testing.assert_allclose(cumulative[4], 0.93685, rtol=0, atol=5e-5)
    # the flexion sign flip does not change the spectrum: compare with the raw file
    raw = np.loadtxt(FINGERFIST)[:, 6:]
    np.testing.assert_allclose(SynergyModel.fit(raw).explained_variance_, result.model.explained_variance_, rtol=1e-9)
    # the generated corpus is close in spectrum; its top-3 subspace shares about two directions
    np.testing.assert_allclose(result.reference.explained_variance_ratio_[0], 0.740, rtol=0, atol=0.01)
    np.testing.assert_allclose(result.angles_deg, [15.4, 39.4, 80.2], rtol=0, atol=1.5)
