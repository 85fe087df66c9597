"""The online adaptive PCA model (Schröder & Botsch 2014, section 5), apart from the IK.

The posture subspace is spanned by a fixed anchor ``P`` (20, l) and a corrective matrix ``C``
(20, d) learned online from the postures the tracker refines (eq. 5):

    theta = M_A alpha + mu,   M_A = [[I_6, 0, 0], [0, P, C]]  (26, 6 + l + d)

Each refined posture ``theta_hat[6:26]`` gives the anchor-space residual
``s = (I - P P^T)(posture - mu)`` (eq. 6). If ``s_min_rad < |s| < s_max_rad`` it enters a FIFO ring
buffer of N samples, and ``C`` becomes the top-d eigenvectors of the buffer's covariance
(eqs. 7-10; or of its second moment with ``centered=False``), orthogonal to ``P``.

Before adaptation (the paper waits for N valid samples) and wherever the buffer has fewer than
d directions of non-zero variance, the missing columns of ``C`` are exactly zero, so ``M_A``
keeps its shape (26, 6 + l + d) from the first frame; a damped solver leaves the coefficient
of a zero column at zero. ``n_active_`` counts the non-zero columns, which come first.

:class:`AdaptiveSynergy` is an online PCA of the residuals, named like scikit-learn's: its
``components_`` are the correctives (``C`` is ``components_.T``), ``explained_variance_`` their
eigenvalues and ``mean_`` the residuals' mean; the anchor is the
:class:`handik.synergy.pca.SynergyModel` it was given.
"""

from __future__ import annotations

import copy

import numpy as np

from handik.hand.layout import N_PARAMS, N_POSTURE, subspace_basis
from handik.synergy import eigen
from handik.synergy.eigen import BACKENDS
from handik.synergy.pca import SynergyModel


class CorrectiveBasis:
    """Ring buffer of residual samples and the corrective matrix it defines; the state layer
    over :mod:`handik.synergy.eigen` (inputs trusted: :class:`AdaptiveSynergy` checks them).

    Parameters
    ----------
    anchor : ndarray, shape (20, l)
        Orthonormal anchor basis P; samples are assumed orthogonal to it.
    n_correctives, buffer_size : int
        d (``<= 20 - l``) columns of C; N samples kept.
    backend : one of :data:`handik.synergy.eigen.BACKENDS`
    centered : bool
        Covariance (eq. 7) or uncentred second moment.
    adapt_early : bool
        Recompute C while the buffer fills (otherwise C stays zero until N samples arrived).
    em_iterations, warm_iterations, warm_guard : int
        EM steps per update; subspace iterations per update; extra block columns of ``warm``.
    warm_inject : bool
        Replace the last guard column of ``warm`` by the new centred sample before iterating.
    """

    def __init__(self, anchor, n_correctives: int, buffer_size: int, backend: str = "incremental",
                 centered: bool = True, adapt_early: bool = False, em_iterations: int = 4,
                 warm_iterations: int = 1, warm_guard: int = 1, warm_inject: bool = True):  # fmt: skip
        self.anchor = np.array(anchor, dtype=np.float64)
        self.d, self.N, self.backend, self.centered = n_correctives, buffer_size, backend, centered
        self.adapt_early, self.em_iterations = adapt_early, em_iterations
        self._covariance = backend in ("incremental", "warm")  # kept by eqs. 9-10 (else: from the buffer)
        m, l = self.anchor.shape
        block = n_correctives + (max(0, min(warm_guard, m - l - n_correctives)) if backend == "warm" else 0)
        self._config = (buffer_size, m, l, n_correctives, block, centered, adapt_early,
                        warm_iterations if backend == "warm" else 0, warm_inject and block > n_correctives)  # fmt: skip
        self.reset()

    def reset(self) -> None:
        """Forget every sample (C back to zeros)."""
        self._ints = np.zeros(eigen.UPDATES + 1, dtype=np.int64)
        self._ints[: eigen.HEAD] = self._config
        self._state = np.zeros(eigen.state_size(*self._config[:5]))
        self._S, self._mean, self._K, P, self._W, self._ritz, self.C = eigen.state_views(self._state, self._ints)[:7]
        P[:] = self.anchor
        self._ring = self._ints[eigen.HEAD : eigen.ACTIVE]  # head (next write = oldest when full), count, seeded

    def __deepcopy__(self, memo) -> CorrectiveBasis:
        """An independent copy: its own state array with the views into it made anew (a plain
        deep copy would copy each view into an array of its own, cut off from the state the
        kernels update)."""
        new = copy.copy(self)
        new.anchor, new._ints, new._state = self.anchor.copy(), self._ints.copy(), self._state.copy()
        new._S, new._mean, new._K, _, new._W, new._ritz, new.C = eigen.state_views(new._state, new._ints)[:7]
        new._ring = new._ints[eigen.HEAD : eigen.ACTIVE]
        return new

    @property
    def count(self) -> int:
        return int(self._ints[eigen.COUNT])

    @property
    def n_active(self) -> int:
        """Non-zero columns of C, which come first."""
        return int(self._ints[eigen.ACTIVE])

    @property
    def n_updates(self) -> int:
        """Times C was recomputed."""
        return int(self._ints[eigen.UPDATES])

    @property
    def block(self) -> int:
        """Columns of the working block W: d, plus the guard columns of ``warm``."""
        return int(self._ints[eigen.B_])

    @property
    def buffer(self) -> np.ndarray:
        """The samples (count, 20), oldest first."""
        head, count = self._ints[eigen.HEAD], self._ints[eigen.COUNT]
        if count < self.N:
            return self._S[:count].copy()
        return np.concatenate([self._S[head:], self._S[:head]])

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues (d,) of the columns of C (rad^2), zero where inactive."""
        return np.where(np.arange(self.d) < self.n_active, self._ritz[: self.d], 0.0)

    def statistics(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean (20,) and covariance or second moment (20, 20) of the buffer: the incrementally
        kept ones for ``incremental`` and ``warm``, eq. 7 on the buffer otherwise."""
        if self._covariance:
            return self._mean.copy(), self._K.copy()
        if self.count == 0:
            return np.zeros_like(self._mean), np.zeros_like(self._K)
        return eigen.covariance(self._S[: self.count], self.centered)

    def step(self, s: np.ndarray) -> None:
        """Push one sample ``s`` (20,) (C-contiguous float64, trusted) and recompute C."""
        if self._covariance:
            eigen.step_covariance(self._state, self._ints, s, True)
        else:
            eigen.push_into(self._S, self._ring, self._mean, self._K, s, self.centered, False)
            self._batch_update()

    def push(self, s: np.ndarray) -> None:
        """Push one sample without recomputing C (to fill a buffer; then :meth:`update`)."""
        eigen.push_into(self._S, self._ring, self._mean, self._K, s, self.centered, self._covariance)

    def update(self) -> None:
        """Recompute C from the current buffer (what :meth:`step` does after its push)."""
        if self._covariance:
            last = self._S[(self._ints[eigen.HEAD] - 1) % self.N]  # the warm block's injected sample
            eigen.step_covariance(self._state, self._ints, np.ascontiguousarray(last), False)
        else:
            self._batch_update()

    def _batch_update(self) -> None:
        if self.count == 0 or not (self.adapt_early or self.count == self.N):
            return
        X = self._S[: self.count]
        X = X - X.mean(axis=0) if self.centered else X
        Z, lam, trace = eigen.batch_candidates(X, self.backend, self._W, self.anchor, self.em_iterations)
        self._ints[eigen.ACTIVE] = eigen.finish_into(
            Z, lam, self.anchor, self._W, self._ritz, self.C, trace, np.empty(len(Z))
        )
        self._ints[eigen.UPDATES] += 1


class AdaptiveSynergy:
    """Online adaptive PCA synergy model, shaped like a scikit-learn online estimator.

    Parameters
    ----------
    anchor : SynergyModel
        The anchor: its ``components_`` (l, 20) are ``P^T`` (fixed), its ``mean_`` (20,) the
        posture mean ``mu`` (radians). ``l = 0`` learns from scratch (section 5.3).
    n_correctives : int
        d, corrective directions (``1 <= d <= 20 - l``; the paper: 3).
    buffer_size : int
        N, valid residual samples kept (the paper: 250, about 10 s at 25 fps).
    s_min_rad, s_max_rad : float
        Validity bounds on ``|s|`` (radians): a sample is kept iff ``s_min_rad < |s| < s_max_rad``.
    backend : str
        One of ``svd, evd, em, incremental, warm`` (see :mod:`handik.synergy.eigen`).
    centered : bool
        Covariance of the buffer (the paper) or its uncentred second moment, which also learns
        a constant out-of-anchor offset (zero covariance, so invisible to the centred form).
    adapt_before_full : bool
        Recompute C from the samples so far while the buffer fills (the paper waits for N).
    em_iterations, warm_iterations, warm_guard : int
        Backend options: EM steps per update (the paper: 3-4); subspace iterations per update
        and extra (guard) block columns of ``warm``.

    The learned state (attributes ending in ``_``) is created on first use; ``reset()`` clears
    it, and validates the parameters, naming the expected shapes.
    """

    def __init__(self, anchor: SynergyModel, n_correctives: int = 3, buffer_size: int = 250, s_min_rad: float = 0.1,
                 s_max_rad: float = 3.0, backend: str = "incremental", centered: bool = True,
                 adapt_before_full: bool = False, *, em_iterations: int = 4, warm_iterations: int = 1,
                 warm_guard: int = 1):  # fmt: skip
        self.anchor = anchor
        self.n_correctives = n_correctives
        self.buffer_size = buffer_size
        self.s_min_rad = s_min_rad
        self.s_max_rad = s_max_rad
        self.backend = backend
        self.centered = centered
        self.adapt_before_full = adapt_before_full
        self.em_iterations = em_iterations
        self.warm_iterations = warm_iterations
        self.warm_guard = warm_guard

    _PARAMS = ("anchor", "n_correctives", "buffer_size", "s_min_rad", "s_max_rad", "backend", "centered",
               "adapt_before_full", "em_iterations", "warm_iterations", "warm_guard")  # fmt: skip

    def get_params(self) -> dict:
        """The constructor's parameters, by name."""
        return {name: getattr(self, name) for name in self._PARAMS}

    # --- state ------------------------------------------------------------------------------

    def reset(self) -> AdaptiveSynergy:
        """Validate the parameters and forget every sample (C back to zeros); returns self."""
        if not isinstance(self.anchor, SynergyModel):
            raise ValueError(f"anchor must be a SynergyModel, got {type(self.anchor).__name__}")
        P = np.ascontiguousarray(self.anchor.components_.T)  # (20, l), orthonormal: SynergyModel checks
        mu = self.anchor.mean_
        if not 1 <= self.n_correctives <= N_POSTURE - P.shape[1]:
            raise ValueError(f"n_correctives must be in [1, 20 - l] = [1, {N_POSTURE - P.shape[1]}]")
        if self.buffer_size < 1:
            raise ValueError(f"buffer_size must be at least 1, got {self.buffer_size}")
        if not 0.0 <= self.s_min_rad < self.s_max_rad:
            raise ValueError(f"need 0 <= s_min_rad < s_max_rad, got {self.s_min_rad}, {self.s_max_rad}")
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if min(self.em_iterations, self.warm_iterations) < 1 or self.warm_guard < 0:
            raise ValueError("need em_iterations >= 1, warm_iterations >= 1 and warm_guard >= 0")
        P.flags.writeable = False  # the anchor never changes
        self._P, self._mu = P, mu
        self._basis = CorrectiveBasis(P.copy(), int(self.n_correctives), int(self.buffer_size), self.backend,
                                      bool(self.centered), bool(self.adapt_before_full), self.em_iterations,
                                      self.warm_iterations, self.warm_guard)  # fmt: skip
        self._seen = self._rejected = 0
        return self

    def _state(self) -> CorrectiveBasis:
        if "_basis" not in self.__dict__:
            self.reset()
        return self._basis

    @property
    def frozen(self) -> bool:
        """Whether :meth:`partial_fit` ignores its input (see :meth:`freeze`)."""
        return self.__dict__.get("_frozen", False)

    def freeze(self, frozen: bool = True) -> AdaptiveSynergy:
        """Stop (or, with ``False``, resume) learning: C, the buffer and the counts stay as they
        are; returns self."""
        self._frozen = bool(frozen)
        return self

    # --- learning ---------------------------------------------------------------------------

    def residual(self, posture: np.ndarray) -> np.ndarray:
        """Anchor-space residuals ``(I - P P^T)(posture - mu)`` (eq. 6) of postures
        ``theta[6:26]`` (20,) or (n, 20), radians; same shape."""
        self._state()
        X = np.asarray(posture, dtype=np.float64)
        if X.shape[-1:] != (N_POSTURE,) or X.ndim > 2:
            raise ValueError(f"posture must have shape (20,) or (n, 20) (theta[6:26], radians), got {X.shape}")
        X = X - self._mu
        return X - (X @ self._P) @ self._P.T

    def partial_fit(self, posture: np.ndarray) -> AdaptiveSynergy:
        """Learn from refined postures ``theta_hat[6:26]``, shape (20,) or (n, 20) in order
        (radians): each residual inside the validity bounds is pushed and C recomputed.
        Non-finite postures are rejected like outliers. Returns self."""
        basis = self._state()
        R = np.atleast_2d(self.residual(posture))
        if self.frozen:
            return self
        norm = np.linalg.norm(R, axis=1)
        valid = (norm > self.s_min_rad) & (norm < self.s_max_rad)  # NaN compares False: rejected
        self._seen += R.shape[0]
        self._rejected += R.shape[0] - int(np.count_nonzero(valid))
        for s in R[valid]:
            basis.step(np.ascontiguousarray(s))
        return self

    def fit(self, postures: np.ndarray) -> AdaptiveSynergy:
        """``reset()`` then ``partial_fit(postures)`` with postures (n, 20); returns self."""
        if self.frozen:
            raise RuntimeError("fit() on a frozen AdaptiveSynergy: call freeze(False) first")
        return self.reset().partial_fit(postures)

    # --- learned state ----------------------------------------------------------------------

    @property
    def anchor_(self) -> SynergyModel:
        """The anchor model as given (validated)."""
        self._state()
        return self.anchor

    @property
    def posture_mean_(self) -> np.ndarray:
        """The posture mean mu (20,), radians, read-only (the anchor's ``mean_``)."""
        self._state()
        return self._mu

    @property
    def n_samples_seen_(self) -> int:
        """Postures given to :meth:`partial_fit` while not frozen."""
        self._state()
        return self._seen

    @property
    def n_rejected_(self) -> int:
        """Of those, the ones outside the validity bounds (or not finite)."""
        self._state()
        return self._rejected

    @property
    def components_(self) -> np.ndarray:
        """The correctives C^T, shape (d, 20): orthonormal active rows first, zero rows after
        them (all zero before adaptation)."""
        return self._state().C.T.copy()

    @property
    def n_active_(self) -> int:
        """Non-zero columns of C (eigenvalue above :data:`handik.synergy.eigen.RANK_ATOL` + a
        relative term); 0 before adaptation."""
        return self._state().n_active

    @property
    def n_updates_(self) -> int:
        """How many times C was recomputed (compare across calls to see whether C changed)."""
        return self._state().n_updates

    @property
    def explained_variance_(self) -> np.ndarray:
        """Eigenvalues of the columns of C, shape (d,), rad^2 (zero where inactive)."""
        return self._state().eigenvalues

    @property
    def buffer_(self) -> np.ndarray:
        """The valid residual samples kept, oldest first, shape (count, 20), radians."""
        return self._state().buffer

    @property
    def mean_(self) -> np.ndarray:
        """Mean of the buffered residuals, shape (20,)."""
        return self._state().statistics()[0]

    @property
    def covariance_(self) -> np.ndarray:
        """Covariance (eq. 7) or, with ``centered=False``, second moment of the buffer, (20, 20)."""
        return self._state().statistics()[1]

    def posture_basis(self) -> np.ndarray:
        """``[P, C]``, shape (20, l + d): the posture block of ``M_A``."""
        self._state()
        return np.hstack([self._P, self._basis.C])

    def subspace_matrix(self) -> np.ndarray:
        """``M_A = [[I_6, 0, 0], [0, P, C]]`` (eq. 5), shape (26, 6 + l + d)."""
        return subspace_basis(self.posture_basis())

    def reexpress(self, alpha_old: np.ndarray, M_old: np.ndarray) -> np.ndarray:
        """Carry a subspace estimate ``alpha_old`` (..., k) of ``M_old`` (26, k) into the current
        ``M_A``: ``M_A^T (M_old alpha_old)``, shape (..., 6 + l + d). The posture columns of
        ``M_A`` are orthonormal or zero, so this is the least-squares fit; the part of the old
        posture outside the new span is dropped."""
        return reexpress(alpha_old, M_old, self.subspace_matrix())

    def expanded(self, **overrides) -> AdaptiveSynergy:
        """Learning by demonstration (section 5.3): a fresh model whose anchor spans
        ``join_anchor(P, C)``, same parameters unless overridden. The new directions' variance
        is that of the buffered residuals along them."""
        self._state()
        P = join_anchor(self._P, self._basis.C)
        new = P[:, self._P.shape[1] :]
        spread = np.var(self.buffer_ @ new, axis=0) if len(self.buffer_) else np.zeros(new.shape[1])
        anchor = SynergyModel(self._mu, P.T, np.concatenate([self.anchor.explained_variance_, spread]),
                              self.anchor.total_variance_, self.anchor.n_samples_, self.anchor.source)  # fmt: skip
        return AdaptiveSynergy(**(self.get_params() | {"anchor": anchor} | overrides))


def reexpress(alpha_old: np.ndarray, M_old: np.ndarray, M_new: np.ndarray) -> np.ndarray:
    """``M_new^T (M_old alpha)`` for alpha (..., k), M_old (26, k), M_new (26, k') with
    orthonormal-or-zero columns: the old estimate's coefficients in the new subspace."""
    alpha_old, M_old = np.asarray(alpha_old, dtype=np.float64), np.asarray(M_old, dtype=np.float64)
    if M_old.ndim != 2 or M_old.shape[0] != N_PARAMS or alpha_old.shape[-1:] != M_old.shape[1:]:
        raise ValueError(f"need M_old (26, k) and alpha_old (..., k), got {M_old.shape} and {alpha_old.shape}")
    return (alpha_old @ M_old.T) @ M_new


def join_anchor(anchor: np.ndarray, correctives: np.ndarray, tol: float = 1e-8) -> np.ndarray:
    """``P' = orth([P, C])`` for section 5.3: P (20, l) kept as it is, then the columns of C
    (20, d) made orthonormal to P and to each other; zero or dependent columns (norm left
    below ``tol``) are dropped. Returns (20, l + r), r <= d."""
    P = np.asarray(anchor, dtype=np.float64)
    cols = [P[:, k] for k in range(P.shape[1])]
    for c in np.asarray(correctives, dtype=np.float64).T:
        v = c.copy()
        for _ in range(2):  # twice is enough
            for q in cols:
                v -= (q @ v) * q
        if np.linalg.norm(v) > tol * max(np.linalg.norm(c), 1e-300) and np.linalg.norm(v) > 0:
            cols.append(v / np.linalg.norm(v))
    return np.stack(cols, axis=1) if cols else np.zeros((P.shape[0], 0))
