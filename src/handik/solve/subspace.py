"""Linear parameter subspaces ``theta = M alpha + mu`` (paper eqs. 3-5).

``M`` (26, m) passes the six pose parameters through (its first six columns are the identity
on them) and spans the posture angles with orthonormal columns: the full space (``M = I``),
a PCA space ``blockdiag(I_6, P)`` or an adaptive one ``[[I, 0, 0], [0, P, C]]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handik.hand.layout import N_PARAMS, N_POSE, subspace_basis


@dataclass(frozen=True, eq=False)
class Subspace:
    """``theta = basis @ alpha + mean``.

    Attributes
    ----------
    basis : ndarray, shape (26, m)
        First six columns: the identity on the pose; the rest: orthonormal posture directions
        (rows 0-5 zero).
    mean : ndarray, shape (26,)
        Posture mean (pose entries zero).
    """

    basis: np.ndarray
    mean: np.ndarray

    def __post_init__(self) -> None:
        M = np.array(self.basis, dtype=np.float64)
        mu = np.array(self.mean, dtype=np.float64)
        if M.ndim != 2 or M.shape[0] != N_PARAMS or not (N_POSE <= M.shape[1] <= N_PARAMS):
            raise ValueError(f"basis must have shape (26, m) with 6 <= m <= 26, got {M.shape}")
        if mu.shape != (N_PARAMS,):
            raise ValueError(f"mean must have shape (26,), got {mu.shape}")
        if not np.array_equal(M[:, :N_POSE], np.eye(N_PARAMS, N_POSE)) or np.any(M[:N_POSE, N_POSE:] != 0):
            raise ValueError("the first six columns of basis must pass the pose through (identity), no others")
        P = M[N_POSE:, N_POSE:]
        if not np.allclose(P.T @ P, np.eye(P.shape[1]), atol=1e-8):
            raise ValueError("the posture columns of basis must be orthonormal")
        if np.any(mu[:N_POSE] != 0):
            raise ValueError("mean must be zero on the six pose parameters")
        M.setflags(write=False)
        mu.setflags(write=False)
        object.__setattr__(self, "basis", M)
        object.__setattr__(self, "mean", mu)

    @classmethod
    def full(cls) -> Subspace:
        """The whole 26-parameter space."""
        return cls(np.eye(N_PARAMS), np.zeros(N_PARAMS))

    @classmethod
    def from_posture_basis(cls, posture_basis: np.ndarray, posture_mean: np.ndarray) -> Subspace:
        """``blockdiag(I_6, posture_basis)`` with posture basis (20, l) and mean (20,)."""
        mean = np.zeros(N_PARAMS)
        mean[N_POSE:] = posture_mean
        return cls(subspace_basis(posture_basis), mean)

    @property
    def dim(self) -> int:
        """Number of parameters ``m`` (6 + posture directions)."""
        return self.basis.shape[1]

    @property
    def is_full(self) -> bool:
        return self.dim == N_PARAMS and np.array_equal(self.basis, np.eye(N_PARAMS))

    def project(self, theta: np.ndarray) -> np.ndarray:
        """``theta`` (..., 26) moved to the nearest point of the subspace (pose kept)."""
        theta = np.asarray(theta, dtype=np.float64)
        return self.to_theta(self.coefficients(theta))

    def coefficients(self, theta: np.ndarray) -> np.ndarray:
        """``alpha`` (..., m) of the nearest subspace point: ``M^T (theta - mu)``."""
        return (np.asarray(theta, dtype=np.float64) - self.mean) @ self.basis

    def to_theta(self, alpha: np.ndarray) -> np.ndarray:
        """``M alpha + mu``; (..., m) -> (..., 26)."""
        return np.asarray(alpha, dtype=np.float64) @ self.basis.T + self.mean
