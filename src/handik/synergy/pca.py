"""The PCA anchor model of paper section 4: mean posture, principal synergies, spectrum.

PCA runs on the 20 posture angles only; the pose passes through ``M = blockdiag(I_6, P)``
(eq. 3), so ``theta = M alpha + mu`` (eq. 4) with ``mu``'s pose part zero. The residual of a
posture outside the anchor space is ``s = (I - M M^T)(theta - mu)`` (eq. 6), whose pose part is
zero by construction.

The attributes use scikit-learn's PCA vocabulary: ``mean_``, ``components_`` (one principal
direction per row, so the paper's ``P`` is ``components_.T``), ``explained_variance_``.

Models are saved as ``.npz`` without pickle (``format``, ``version`` and the arrays); loading
reads this version and the first (``basis``, ``variances``), and refuses pickled or object
arrays and anything that does not fit.
"""

from __future__ import annotations

import struct
import zipfile
import zlib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from handik.files import read_head
from handik.hand.layout import N_POSE, N_POSTURE, POSTURE_NAMES, subspace_basis
from handik.synergy.corpus import default_postures

FORMAT_NAME = "handik-synergy-model"
FORMAT_VERSION = 2  # 1: basis (20, l) and variances (20,) instead of components (l, 20) and explained_variance (l,)
_ORTHONORMAL_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class SynergyModel:
    """Mean posture and principal synergies (the anchor ``P``) of a posture database.

    Attributes
    ----------
    mean_ : ndarray, shape (20,)
        Mean posture ``mu`` (rad).
    components_ : ndarray, shape (l, 20)
        Orthonormal principal directions, one per row, by decreasing variance: ``P`` is
        ``components_.T``. A fitted model fixes each one's sign so that its largest-magnitude
        entry is positive. ``l = 0`` is a model of one posture (learning by demonstration
        starts so).
    explained_variance_ : ndarray, shape (l,)
        Variance along each direction (rad^2; sample covariance with ``n - 1``; non-increasing
        for a fitted model).
    total_variance_ : float
        Total posture variance of the database (rad^2, the sum over all 20 directions), what
        :attr:`explained_variance_ratio_` is a fraction of.
    n_samples_ : int
        Number of postures fitted.
    source : str
        Where the postures came from (a file name or ``"default"``).
    """

    mean_: np.ndarray
    components_: np.ndarray
    explained_variance_: np.ndarray
    total_variance_: float
    n_samples_: int = 0
    source: str = ""

    def __post_init__(self) -> None:
        for name in ("mean_", "components_", "explained_variance_"):
            array = np.array(getattr(self, name), dtype=np.float64)
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        object.__setattr__(self, "total_variance_", float(self.total_variance_))
        object.__setattr__(self, "n_samples_", int(self.n_samples_))
        _validate(self)

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def fit(cls, postures: np.ndarray, n_components: int | None = None, source: str = "") -> SynergyModel:
        """PCA of ``postures (n, 20)`` (rad, n >= 2), keeping ``n_components`` (default all 20)."""
        X = np.asarray(postures, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != N_POSTURE:
            raise ValueError(f"postures must have shape (n, {N_POSTURE}), got {X.shape}")
        if len(X) < 2:
            raise ValueError(f"PCA needs at least 2 postures, got {len(X)}")
        if not np.all(np.isfinite(X)):
            raise ValueError("postures contain NaN or infinite values")
        l = N_POSTURE if n_components is None else _check_components(n_components)
        mean = X.mean(axis=0)
        # SVD of the centred data is more accurate than an EVD of the covariance
        _, s, Vt = np.linalg.svd(X - mean, full_matrices=False)
        if len(s) < N_POSTURE:  # fewer postures than angles: complete the basis (zero variance)
            Vt = np.vstack([Vt, np.linalg.svd(Vt, full_matrices=True)[2][len(s) :]])
        variances = np.zeros(N_POSTURE)
        variances[: len(s)] = s**2 / (len(X) - 1)
        Vt = Vt * np.where(Vt[np.arange(N_POSTURE), np.abs(Vt).argmax(axis=1)] < 0, -1.0, 1.0)[:, None]
        return cls(mean, Vt[:l], variances[:l], float(variances.sum()), len(X), source)

    @classmethod
    def default(cls) -> SynergyModel:
        """PCA (all 20 components) of the default posture corpus that ships with the package
        (:func:`handik.synergy.corpus.default_postures`); computed once per process."""
        return _default_model()

    def truncated(self, n_components: int) -> SynergyModel:
        """The same model with the first ``n_components`` (at most the current number) kept."""
        l = _check_components(n_components)
        if l > self.n_components_:
            raise ValueError(f"this model has {self.n_components_} components, cannot keep {l}")
        return SynergyModel(self.mean_, self.components_[:l], self.explained_variance_[:l], self.total_variance_,
                            self.n_samples_, self.source)  # fmt: skip

    # -- spectrum -----------------------------------------------------------------------------

    @property
    def n_components_(self) -> int:
        """``l``, the number of principal directions kept."""
        return self.components_.shape[0]

    @property
    def explained_variance_ratio_(self) -> np.ndarray:
        """Fraction of the database's total posture variance along each direction, ``(l,)``."""
        total = self.total_variance_
        return self.explained_variance_ / total if total > 0 else np.zeros(self.n_components_)

    @property
    def cumulative_variance_ratio_(self) -> np.ndarray:
        """Fraction explained by the first 1, 2, ... l directions, ``(l,)``."""
        return np.cumsum(self.explained_variance_ratio_)

    # -- maps ---------------------------------------------------------------------------------

    def transform(self, postures: np.ndarray) -> np.ndarray:
        """Coefficients ``alpha = P^T (x - mu)``: ``(..., 20)`` -> ``(..., l)``."""
        return (_postures(postures) - self.mean_) @ self.components_.T

    def inverse_transform(self, coefficients: np.ndarray) -> np.ndarray:
        """Postures ``mu + P alpha``: ``(..., l)`` -> ``(..., 20)``."""
        alpha = np.asarray(coefficients, dtype=np.float64)
        if alpha.ndim == 0 or alpha.shape[-1] != self.n_components_:
            raise ValueError(f"coefficients must have shape (..., {self.n_components_}), got {alpha.shape}")
        return self.mean_ + alpha @ self.components_

    def residual(self, x: np.ndarray) -> np.ndarray:
        """The out-of-subspace residual of eq. (6): ``(I - M M^T)(theta - mu)``.

        Parameters
        ----------
        x : ndarray, shape (..., 20) or (..., 26)
            Posture angles, or full parameter vectors (their pose part is ignored).

        Returns
        -------
        ndarray, same shape as ``x``
            For ``(..., 26)`` input the pose part is zero, as in the paper.
        """
        x = np.asarray(x, dtype=np.float64)
        if x.ndim == 0 or x.shape[-1] not in (N_POSTURE, N_POSE + N_POSTURE):
            raise ValueError(f"x must have shape (..., 20) or (..., 26), got {x.shape}")
        d = x[..., -N_POSTURE:] - self.mean_
        s = d - (d @ self.components_.T) @ self.components_
        if x.shape[-1] == N_POSTURE:
            return s
        out = np.zeros_like(x)
        out[..., N_POSE:] = s
        return out

    def subspace_matrix(self) -> np.ndarray:
        """``M = blockdiag(I_6, P)`` of eq. (3), shape ``(26, 6 + l)``."""
        return subspace_basis(self.components_.T)

    def mean_theta(self) -> np.ndarray:
        """``mu`` of eq. (4) as a parameter vector ``(26,)``, pose part zero."""
        return np.concatenate([np.zeros(N_POSE), self.mean_])

    # -- files --------------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Write the model as ``.npz`` (no pickle) to exactly ``path``."""
        with open(path, "wb") as f:
            np.savez(
                f,
                format=np.array(FORMAT_NAME),
                version=np.array(FORMAT_VERSION),
                posture_names=np.array(POSTURE_NAMES),
                mean=self.mean_,
                components=self.components_,
                explained_variance=self.explained_variance_,
                total_variance=np.array(self.total_variance_),
                n_samples=np.array(self.n_samples_, dtype=np.int64),
                source=np.array(self.source),
            )

    @classmethod
    def load(cls, path: str | Path) -> SynergyModel:
        """Read a model written by :meth:`save` (this version or the first); ``ValueError``
        names the file and the problem."""
        path = Path(path)
        if not path.exists() and not path.is_symlink():
            raise FileNotFoundError(f"{path}: no such synergy model file")
        head = read_head(path, "synergy model", 8)
        if head.startswith(b"\x80"):  # pickle's protocol opcode
            raise ValueError(f"{path}: refusing pickled data (a synergy model is a plain .npz)")
        if not head.startswith(b"PK\x03\x04"):
            raise ValueError(f"{path}: not a synergy model (an .npz archive is expected)")
        try:
            data = np.load(path, allow_pickle=False)
        except _DAMAGED as exc:  # truncated, damaged inside
            raise ValueError(f"{path}: cannot load synergy model ({exc})") from exc
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError(f"{path}: not a synergy model (an .npz archive is expected)")
        try:
            with data:
                if str(data["format"]) != FORMAT_NAME:
                    raise ValueError(f"'format' must be {FORMAT_NAME!r}, got {str(data['format'])!r}")
                version = int(data["version"])
                if version not in (1, FORMAT_VERSION):
                    raise ValueError(f"unsupported version {version}")
                if tuple(str(n) for n in data["posture_names"]) != POSTURE_NAMES:
                    raise ValueError("posture names differ from this version's layout")
                if version == 1:  # basis (20, l) in columns and the full spectrum (20,)
                    variances = np.asarray(data["variances"], dtype=np.float64)
                    components = np.asarray(data["basis"], dtype=np.float64).T
                    explained, total = variances[: len(components)], float(variances.sum())
                else:
                    components, explained = data["components"], data["explained_variance"]
                    total = float(data["total_variance"])
                return cls(data["mean"], components, explained, total, int(data["n_samples"]), str(data["source"]))
        except (KeyError, TypeError, *_DAMAGED) as exc:  # object arrays: ValueError
            raise ValueError(f"{path}: cannot load synergy model ({exc})") from exc


# what reading a damaged .npz raises: a truncated or damaged archive (BadZipFile, EOFError,
# OSError), a damaged header claiming a zip version or method zipfile lacks (NotImplementedError),
# damaged compressed data (zlib.error), damaged structures inside (struct.error, ValueError), a
# damaged flag claiming the member is encrypted (zipfile's RuntimeError)
_DAMAGED = (ValueError, OSError, EOFError, zipfile.BadZipFile, NotImplementedError, RuntimeError, zlib.error,
            struct.error)  # fmt: skip


@lru_cache(maxsize=1)
def _default_model() -> SynergyModel:
    return SynergyModel.fit(default_postures(), source="default")


def _check_components(n_components) -> int:
    l = int(n_components)
    if not 1 <= l <= N_POSTURE:
        raise ValueError(f"n_components must be between 1 and {N_POSTURE}, got {n_components}")
    return l


def _postures(postures) -> np.ndarray:
    x = np.asarray(postures, dtype=np.float64)
    if x.ndim == 0 or x.shape[-1] != N_POSTURE:
        raise ValueError(f"postures must have shape (..., {N_POSTURE}), got {x.shape}")
    return x


def _validate(model: SynergyModel) -> None:
    l = model.components_.shape[0] if model.components_.ndim == 2 else -1
    if model.mean_.shape != (N_POSTURE,):
        raise ValueError(f"mean_ must have shape ({N_POSTURE},), got {model.mean_.shape}")
    if model.components_.ndim != 2 or model.components_.shape[1] != N_POSTURE or not 0 <= l <= N_POSTURE:
        raise ValueError(f"components_ must have shape (l, {N_POSTURE}) with l <= {N_POSTURE}, "
                         f"got {model.components_.shape}")  # fmt: skip
    if model.explained_variance_.shape != (l,):
        raise ValueError(f"explained_variance_ must have shape ({l},), got {model.explained_variance_.shape}")
    arrays = (model.mean_, model.components_, model.explained_variance_, np.array(model.total_variance_))
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise ValueError("mean_, components_, explained_variance_ and total_variance_ must be finite")
    gram = model.components_ @ model.components_.T
    if not np.allclose(gram, np.eye(l), rtol=0.0, atol=_ORTHONORMAL_TOL):
        raise ValueError("the rows of components_ must be orthonormal")
    if np.any(model.explained_variance_ < 0) or model.total_variance_ < 0:
        raise ValueError("explained_variance_ and total_variance_ must be non-negative")


# -- analysis -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class ReconstructionError:
    """Error of reconstructing postures from their first ``n_components`` coefficients (degrees)."""

    n_components: int
    mean_abs_deg: float  # mean |error| over every angle of every posture
    rms_deg: float
    max_abs_deg: float  # the worst angle of any posture


def reconstruction_errors(model: SynergyModel, postures: np.ndarray, max_components: int) -> list[ReconstructionError]:
    """Reconstruction errors of ``postures (n, 20)`` for ``l = 1 .. max_components``."""
    X = _postures(postures)
    out = []
    for l in range(1, min(int(max_components), model.n_components_) + 1):
        error = np.degrees(np.abs(model.truncated(l).residual(X)))
        out.append(ReconstructionError(l, float(error.mean()), float(np.sqrt((error**2).mean())), float(error.max())))
    return out


def principal_angles(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Principal angles (rad, increasing) between the column spaces of ``A (d, p)`` and ``B (d, q)``.

    Uses SciPy's sine/cosine formulation, accurate for small angles too.
    """
    from scipy.linalg import subspace_angles

    return np.sort(subspace_angles(np.asarray(A, dtype=np.float64), np.asarray(B, dtype=np.float64)))


@dataclass(frozen=True)
class SpectrumComparison:
    """A posture database's spectrum and reconstruction errors, beside a reference database's."""

    model: SynergyModel
    errors: list[ReconstructionError]
    reference: SynergyModel | None = None
    angles_deg: np.ndarray | None = None  # principal angles between the top-k subspaces
    k: int = 3


def compare_spectra(
    postures: np.ndarray,
    reference: np.ndarray | None = None,
    max_components: int = 6,
    k: int = 3,
    source: str = "",
    reference_source: str = "",
) -> SpectrumComparison:
    """Fit PCA to ``postures (n, 20)`` (and ``reference (m, 20)``); errors for ``l = 1 ..
    max_components`` and the principal angles between the two top-``k`` subspaces."""
    model = SynergyModel.fit(postures, source=source)
    errors = reconstruction_errors(model, postures, max_components)
    if reference is None:
        return SpectrumComparison(model, errors, k=k)
    ref = SynergyModel.fit(reference, source=reference_source)
    angles = np.degrees(principal_angles(model.components_[:k].T, ref.components_[:k].T))
    return SpectrumComparison(model, errors, ref, angles, k)
