"""The PCA anchor model of paper section 4: mean posture, principal synergies, spectrum.

PCA runs on the 20 posture angles only; the pose passes through ``M = blockdiag(I_6, P)``
(eq. 3), so ``theta = M alpha + mu`` (eq. 4) with ``mu``'s pose part zero. The residual of a
posture outside the anchor space is ``s = (I - M M^T)(theta - mu)`` (eq. 6), whose pose part is
zero by construction.

Models are saved as ``.npz`` without pickle (``format``, ``version`` and the arrays); loading
refuses pickled or object arrays and anything that does not fit.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handik.hand.layout import N_POSE, N_POSTURE, POSTURE_NAMES

FORMAT_NAME = "handik-synergy-model"
FORMAT_VERSION = 1
_ORTHONORMAL_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class SynergyModel:
    """Mean posture and principal synergies (the anchor ``P``) of a posture database.

    Attributes
    ----------
    mean : ndarray, shape (20,)
        Mean posture ``mu`` (rad).
    basis : ndarray, shape (20, l)
        ``P``: orthonormal principal directions, by decreasing variance. The sign of each is
        fixed so that its largest-magnitude entry is positive.
    variances : ndarray, shape (20,)
        The full spectrum: variance along every principal direction (rad^2, decreasing;
        sample covariance with ``n - 1``).
    n_samples : int
        Number of postures fitted.
    source : str
        Where the postures came from (a file name or ``"default"``).
    """

    mean: np.ndarray
    basis: np.ndarray
    variances: np.ndarray
    n_samples: int = 0
    source: str = ""

    def __post_init__(self) -> None:
        for name in ("mean", "basis", "variances"):
            array = np.array(getattr(self, name), dtype=np.float64)
            array.setflags(write=False)
            object.__setattr__(self, name, array)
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
        V = Vt.T
        V = V * np.where(V[np.abs(V).argmax(axis=0), np.arange(N_POSTURE)] < 0, -1.0, 1.0)
        return cls(mean, V[:, :l], variances, len(X), source)

    def truncated(self, n_components: int) -> SynergyModel:
        """The same model with the first ``n_components`` (at most the current number) kept."""
        l = _check_components(n_components)
        if l > self.n_components:
            raise ValueError(f"this model has {self.n_components} components, cannot keep {l}")
        return SynergyModel(self.mean, self.basis[:, :l], self.variances, self.n_samples, self.source)

    # -- spectrum -----------------------------------------------------------------------------

    @property
    def n_components(self) -> int:
        """``l``, the number of columns of ``P``."""
        return self.basis.shape[1]

    @property
    def explained_variance_ratio(self) -> np.ndarray:
        """Fraction of the total posture variance along each principal direction, ``(20,)``."""
        total = self.variances.sum()
        return self.variances / total if total > 0 else np.zeros(N_POSTURE)

    @property
    def cumulative_variance_ratio(self) -> np.ndarray:
        """Fraction explained by the first 1, 2, ... 20 directions, ``(20,)``."""
        return np.cumsum(self.explained_variance_ratio)

    # -- maps ---------------------------------------------------------------------------------

    def project(self, postures: np.ndarray) -> np.ndarray:
        """Coefficients ``alpha = P^T (x - mu)``: ``(..., 20)`` -> ``(..., l)``."""
        return (_postures(postures) - self.mean) @ self.basis

    def reconstruct(self, coefficients: np.ndarray) -> np.ndarray:
        """Postures ``mu + P alpha``: ``(..., l)`` -> ``(..., 20)``."""
        alpha = np.asarray(coefficients, dtype=np.float64)
        if alpha.ndim == 0 or alpha.shape[-1] != self.n_components:
            raise ValueError(f"coefficients must have shape (..., {self.n_components}), got {alpha.shape}")
        return self.mean + alpha @ self.basis.T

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
        d = x[..., -N_POSTURE:] - self.mean
        s = d - (d @ self.basis) @ self.basis.T
        if x.shape[-1] == N_POSTURE:
            return s
        out = np.zeros_like(x)
        out[..., N_POSE:] = s
        return out

    def subspace_matrix(self) -> np.ndarray:
        """``M = blockdiag(I_6, P)`` of eq. (3), shape ``(26, 6 + l)``."""
        M = np.zeros((N_POSE + N_POSTURE, N_POSE + self.n_components))
        M[:N_POSE, :N_POSE] = np.eye(N_POSE)
        M[N_POSE:, N_POSE:] = self.basis
        return M

    def mean_theta(self) -> np.ndarray:
        """``mu`` of eq. (4) as a parameter vector ``(26,)``, pose part zero."""
        return np.concatenate([np.zeros(N_POSE), self.mean])

    # -- files --------------------------------------------------------------------------------

    def save(self, path: str | Path) -> None:
        """Write the model as ``.npz`` (no pickle) to exactly ``path``."""
        with open(path, "wb") as f:
            np.savez(
                f,
                format=np.array(FORMAT_NAME),
                version=np.array(FORMAT_VERSION),
                posture_names=np.array(POSTURE_NAMES),
                mean=self.mean,
                basis=self.basis,
                variances=self.variances,
                n_samples=np.array(self.n_samples, dtype=np.int64),
                source=np.array(self.source),
            )

    @classmethod
    def load(cls, path: str | Path) -> SynergyModel:
        """Read a model written by :meth:`save`; ``ValueError`` names the file and the problem."""
        path = Path(path)
        try:
            data = np.load(path, allow_pickle=False)
        except FileNotFoundError:
            raise
        except (ValueError, OSError, EOFError) as exc:  # pickled data, not a NumPy file, truncated
            if "pickle" in str(exc):
                raise ValueError(f"{path}: refusing pickled data (a synergy model is a plain .npz)") from exc
            raise ValueError(f"{path}: cannot load synergy model ({exc})") from exc
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError(f"{path}: not a synergy model (an .npz archive is expected)")
        try:
            with data:
                if str(data["format"]) != FORMAT_NAME:
                    raise ValueError(f"'format' must be {FORMAT_NAME!r}, got {str(data['format'])!r}")
                if int(data["version"]) != FORMAT_VERSION:
                    raise ValueError(f"unsupported version {int(data['version'])}")
                if tuple(str(n) for n in data["posture_names"]) != POSTURE_NAMES:
                    raise ValueError("posture names differ from this version's layout")
                return cls(
                    mean=data["mean"],
                    basis=data["basis"],
                    variances=data["variances"],
                    n_samples=int(data["n_samples"]),
                    source=str(data["source"]),
                )
        except (ValueError, KeyError, TypeError, OSError, EOFError) as exc:  # object arrays raise ValueError
            raise ValueError(f"{path}: cannot load synergy model ({exc})") from exc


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
    if model.mean.shape != (N_POSTURE,):
        raise ValueError(f"mean must have shape ({N_POSTURE},), got {model.mean.shape}")
    if model.basis.ndim != 2 or model.basis.shape[0] != N_POSTURE or not 1 <= model.basis.shape[1] <= N_POSTURE:
        raise ValueError(f"basis must have shape ({N_POSTURE}, l) with 1 <= l <= {N_POSTURE}, got {model.basis.shape}")
    if model.variances.shape != (N_POSTURE,):
        raise ValueError(f"variances must have shape ({N_POSTURE},), got {model.variances.shape}")
    if not all(np.all(np.isfinite(a)) for a in (model.mean, model.basis, model.variances)):
        raise ValueError("mean, basis and variances must be finite")
    gram = model.basis.T @ model.basis
    if not np.allclose(gram, np.eye(model.n_components), rtol=0.0, atol=_ORTHONORMAL_TOL):
        raise ValueError("basis columns must be orthonormal")
    if np.any(model.variances < 0) or np.any(np.diff(model.variances) > 0):
        raise ValueError("variances must be non-negative and non-increasing")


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
    for l in range(1, min(int(max_components), model.n_components) + 1):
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
    angles = np.degrees(principal_angles(model.basis[:, :k], ref.basis[:, :k]))
    return SpectrumComparison(model, errors, ref, angles, k)
