"""Corrective-matrix backends of the online adaptive PCA (Schröder & Botsch 2014, section 5.1).

The state (:class:`handik.synergy.adaptive.CorrectiveBasis`) is a FIFO ring buffer ``S`` of N
residual samples ``s`` (20,), orthogonal to the anchor ``P``, and the corrective matrix ``C``
(20, d): the top-d eigenvectors of the buffer's covariance (eq. 7) or, with ``centered=False``,
of its second moment ``(1/N) sum s s^T``. ``backend`` picks how ``C`` follows each new sample:

- ``svd``: SVD of the (centred) N x 20 sample matrix, O(N).
- ``evd``: covariance by eq. 7, then ``eigh``, O(N).
- ``em``: Roweis' EM PCA, ``em_iterations`` steps from the previous C, O(N) each.
- ``incremental`` (the paper's): mean and covariance kept by the rank-one terms of eqs. 9-10
  (set by eq. 7 when the buffer first fills), then ``eigh`` of the 20 x 20 covariance: O(1).
- ``warm``: the same covariance, then ``warm_iterations`` steps of subspace iteration
  ``orth(K W)`` with a Rayleigh-Ritz rotation from the previous block ``W`` (d + ``warm_guard``
  columns; the last guard column is replaced by the new centred sample, so a direction that
  appears in the data enters the block at once). Seeded by one ``eigh``.

Every backend re-projects its vectors off ``P`` and orthonormalises them. A column whose
eigenvalue is not above ``RANK_ATOL + RANK_RTOL * trace(K)`` carries no variance and is
returned as zeros; active columns come first (eigenvalues descend); ``n_active`` counts them.
"""

from __future__ import annotations

import numba
import numpy as np

BACKENDS = ("svd", "evd", "em", "incremental", "warm")
RANK_ATOL = 1e-12  # rad^2: an eigenvalue at or below this is rounding noise, not variance
RANK_RTOL = 1e-10  # relative to trace(K), for the same test
ORTH_RTOL = 1e-8  # a vector that keeps less than this fraction of its norm is numerically dependent
REORTH = 0.5  # Gram-Schmidt projects twice when a vector keeps less than this fraction of its norm


# --- NumPy references (used by the tests and the batch backends) -----------------------------


def covariance(samples: np.ndarray, centered: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Mean (20,) and covariance (eq. 7) or second moment (20, 20) of ``samples`` (n, 20)."""
    mean = samples.mean(axis=0)
    x = samples - mean if centered else samples
    return mean, x.T @ x / samples.shape[0]


def rank_one_update(mean, K, s_in, s_out, n: int, centered: bool = True):
    """Eqs. 9 and 10: ``(mean', K')`` after ``s_in`` (20,) replaced ``s_out`` in a buffer of ``n``."""
    new_mean = mean + (s_in - s_out) / n
    K = K + (np.outer(s_in, s_in) - np.outer(s_out, s_out)) / n
    if centered:
        K = K + np.outer(mean, mean) - np.outer(new_mean, new_mean)
    return new_mean, K


def complement_basis(anchor: np.ndarray) -> np.ndarray:
    """Orthonormal basis (20, 20 - l) of the orthogonal complement of ``anchor`` (20, l)."""
    q, _ = np.linalg.qr(anchor, mode="complete")
    return q[:, anchor.shape[1] :]


def top_eigenvectors(K: np.ndarray, anchor: np.ndarray, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Reference: top-d eigenvectors (20, d) and eigenvalues (d,) of ``K`` restricted to the
    complement of ``anchor`` (20, l), by ``eigh`` of ``B^T K B``."""
    B = complement_basis(anchor)
    w, V = np.linalg.eigh(B.T @ K @ B)
    order = np.argsort(w)[::-1][:d]
    return B @ V[:, order], w[order]


def warm_iteration(K, anchor, W, iterations: int = 1, inject=None):
    """Reference of the ``warm`` step: ``(W', ritz values)``, W (20, b) -> (20, b), (b,)."""
    W = W.copy()
    if inject is not None:
        W[:, -1] = inject
    for _ in range(iterations):
        Z = K @ W
        Z -= anchor @ (anchor.T @ Z)
        Z, _ = np.linalg.qr(Z)
        w, V = np.linalg.eigh(Z.T @ K @ Z)
        order = np.argsort(w)[::-1]
        W, lam = Z @ V[:, order], w[order]
    return W, lam


# --- numba kernels ----------------------------------------------------------------------------


@numba.njit(cache=True)
def _batch_stats(S, n, mean, K, centered):
    """Eq. 7 over the first ``n`` rows of ``S``, into ``mean`` and ``K``."""
    mean[:] = S[:n].sum(axis=0) / n
    X = S[:n] - mean if centered else S[:n].copy()
    K[:] = X.T @ X / n


@numba.njit(cache=True)
def push_into(S, ring, mean, K, s, centered, stats):
    """Push ``s`` (20,) into the ring buffer ``S`` (N, 20); ``ring`` = int64 [head, count, seeded].

    With ``stats``: while filling, Welford updates of ``mean`` (20,) and ``K`` (20, 20), reset by
    eq. 7 when the buffer fills; when full, eqs. 9 and 10 (constant time).
    """
    N, m = S.shape
    head, count = ring[0], ring[1]
    if count == N and stats:
        inv = 1.0 / N
        c = 1.0 if centered else 0.0
        for i in range(m):
            di = (s[i] - S[head, i]) * inv  # eq. 9: mean' = mean + delta
            for j in range(m):
                dj = (s[j] - S[head, j]) * inv
                # eq. 10, with m m^T - m' m'^T written as -(m delta^T + delta m^T + delta delta^T):
                # the same terms, without cancelling two large outer products when the mean is large
                K[i, j] += (s[i] * s[j] - S[head, i] * S[head, j]) * inv - c * (mean[i] * dj + di * mean[j] + di * dj)
        for i in range(m):
            mean[i] += (s[i] - S[head, i]) * inv
    S[head] = s
    ring[0] = (head + 1) % N
    if count < N:
        n = count + 1
        ring[1] = n
        if stats and n == N:
            _batch_stats(S, N, mean, K, centered)  # the paper's initialisation, once
        elif stats:
            delta = s - mean
            for i in range(m):
                for j in range(m):
                    if centered:  # Welford: K_n = (n-1)/n K_(n-1) + (n-1)/n^2 delta delta^T
                        K[i, j] = (K[i, j] + delta[i] * delta[j] / n) * (n - 1) / n
                    else:
                        K[i, j] += (s[i] * s[j] - K[i, j]) / n
            mean += delta / n


@numba.njit(cache=True)
def _project_out(v, P, Z, j):
    """v -= its components along the columns of P and the first j columns of Z."""
    m = v.shape[0]
    for k in range(P.shape[1]):
        dot = 0.0
        for i in range(m):
            dot += P[i, k] * v[i]
        for i in range(m):
            v[i] -= dot * P[i, k]
    for k in range(j):
        dot = 0.0
        for i in range(m):
            dot += Z[i, k] * v[i]
        for i in range(m):
            v[i] -= dot * Z[i, k]


@numba.njit(cache=True)
def _orthonormalize(Z, P, v):
    """Project the columns of Z (20, b) off span(P) and orthonormalise them in place (Gram-
    Schmidt, with a second pass where a column lost more than ``1 - REORTH`` of its norm: twice
    is enough); a dependent column is replaced by the coordinate axis that keeps the most norm,
    so the block stays a full orthonormal basis. ``v`` (20,) is workspace."""
    m, b = Z.shape
    for j in range(b):
        norm0 = np.sqrt(_dot(Z[:, j], Z[:, j]))
        v[:] = Z[:, j]
        _project_out(v, P, Z, j)
        nv = np.sqrt(_dot(v, v))
        if nv < REORTH * norm0:  # cancellation: a second pass restores orthogonality
            _project_out(v, P, Z, j)
            nv = np.sqrt(_dot(v, v))
        if not (nv > ORTH_RTOL * norm0 and nv > 0.0):  # dependent: the axis that keeps the most norm
            v[:] = 0.0
            v[np.argmin((P**2).sum(axis=1) + (Z[:, :j] ** 2).sum(axis=1))] = 1.0
            _project_out(v, P, Z, j)
            _project_out(v, P, Z, j)
            nv = np.sqrt(_dot(v, v))
        for i in range(m):
            Z[i, j] = v[i] / nv


@numba.njit(cache=True, inline="always")
def _dot(x, y):
    acc = 0.0
    for i in range(x.shape[0]):
        acc += x[i] * y[i]
    return acc


@numba.njit(cache=True)
def finish_into(Z, lam, P, W, ritz, C, trace, v, orthonormalize=True):
    """Orthonormalise candidates Z (20, b) (eigenvalues ``lam`` (b,), descending) off P (unless
    they already are), flip signs to agree with the previous block W, store W and ``ritz``;
    write the first d columns into C (zeros where inactive). Returns the number of active
    columns."""
    if orthonormalize:
        _orthonormalize(Z, P, v)
    for k in range(Z.shape[1]):
        sign = -1.0 if _dot(Z[:, k], W[:, k]) < 0.0 else 1.0  # signs kept: C changes smoothly
        W[:, k] = sign * Z[:, k]
        ritz[k] = lam[k]
    active = 0
    for k in range(C.shape[1]):
        on = lam[k] > RANK_ATOL + RANK_RTOL * trace
        active += on
        C[:, k] = W[:, k] * on
    return active


@numba.njit(cache=True)
def _evd_into(K, P, W, ritz, C, Z, lam, v):
    """``eigh`` of K (20, 20); its top b = W.shape[1] eigenvectors finished into W and C.
    ``Z`` (20, b), ``lam`` (b,), ``v`` (20,) are workspace."""
    w, V = np.linalg.eigh(K)
    m, b = W.shape
    for k in range(b):
        Z[:, k] = V[:, m - 1 - k]
        lam[k] = w[m - 1 - k]
    return finish_into(Z, lam, P, W, ritz, C, np.trace(K), v)


@numba.njit(cache=True)
def _jacobi_eigh(H, V):
    """Cyclic Jacobi on the symmetric H (b, b): H becomes diagonal (the eigenvalues), V (b, b)
    the eigenvectors. For the tiny Rayleigh-Ritz matrices this beats a LAPACK call."""
    b = H.shape[0]
    V[:] = 0.0
    for i in range(b):
        V[i, i] = 1.0
    for _sweep in range(30):
        off = 0.0
        total = 0.0
        for p in range(b):
            total += H[p, p] * H[p, p]
            for q in range(p + 1, b):
                off += H[p, q] * H[p, q]
        if off <= 1e-32 * (total + 2.0 * off):
            return
        for p in range(b - 1):
            for q in range(p + 1, b):
                if H[p, q] == 0.0:
                    continue
                theta = (H[q, q] - H[p, p]) / (2.0 * H[p, q])
                t = (1.0 if theta >= 0.0 else -1.0) / (abs(theta) + np.sqrt(theta * theta + 1.0))
                c = 1.0 / np.sqrt(t * t + 1.0)
                s = t * c
                for k in range(b):  # H <- J^T H J, V <- V J
                    hp, hq = H[k, p], H[k, q]
                    H[k, p], H[k, q] = c * hp - s * hq, s * hp + c * hq
                for k in range(b):
                    hp, hq = H[p, k], H[q, k]
                    H[p, k], H[q, k] = c * hp - s * hq, s * hp + c * hq
                    vp, vq = V[k, p], V[k, q]
                    V[k, p], V[k, q] = c * vp - s * vq, s * vp + c * vq


@numba.njit(cache=True)
def _matmul_into(A, X, out):
    """out (m, b) = A (m, m) @ X (m, b), plain loops (no BLAS call overhead at this size)."""
    m, b = X.shape
    for i in range(m):
        for k in range(b):
            acc = 0.0
            for r in range(m):
                acc += A[i, r] * X[r, k]
            out[i, k] = acc


@numba.njit(cache=True)
def _warm_into(K, P, W, ritz, C, s, mean, centered, iterations, inject, X, Z, KZ, H, V, lam, v):
    """``iterations`` warm-started subspace iterations with Rayleigh-Ritz (see module doc) on
    the block W (20, b). ``X, Z, KZ`` (20, b), ``H, V`` (b, b), ``lam`` (b,), ``v`` (20,) are
    workspace."""
    m, b = W.shape
    X[:] = W
    if inject:
        for i in range(m):
            X[i, b - 1] = s[i] - mean[i] if centered else s[i]
    for _ in range(iterations):
        _matmul_into(K, X, Z)
        _orthonormalize(Z, P, v)
        _matmul_into(K, Z, KZ)
        for p in range(b):
            for q in range(p, b):
                H[p, q] = H[q, p] = 0.5 * (_dot(Z[:, p], KZ[:, q]) + _dot(Z[:, q], KZ[:, p]))
        _jacobi_eigh(H, V)
        for k in range(b):  # descending Ritz values; selection sort, b is tiny
            best = k
            for j in range(k + 1, b):
                if H[j, j] > H[best, best]:
                    best = j
            if best != k:
                H[k, k], H[best, best] = H[best, best], H[k, k]
                for r in range(b):
                    V[r, k], V[r, best] = V[r, best], V[r, k]
            lam[k] = H[k, k]
        for i in range(m):
            for k in range(b):
                acc = 0.0
                for r in range(b):
                    acc += Z[i, r] * V[r, k]
                X[i, k] = acc
    trace = 0.0
    for i in range(m):
        trace += K[i, i]
    # Z is orthonormal and orthogonal to P, V orthogonal: X = Z V already is, to rounding
    return finish_into(X, lam, P, W, ritz, C, trace, v, iterations == 0)


# The fused kernel's integer array: configuration, then the running state. ``ints[HEAD:ACTIVE]``
# is the ``ring`` of :func:`push_into`.
N_, M_, L_, D_, B_, CENTERED, EARLY, ITERATIONS, INJECT, HEAD, COUNT, SEEDED, ACTIVE, UPDATES = range(14)


def state_size(N: int, m: int, l: int, d: int, b: int) -> int:
    """Length of the flat float64 state of :func:`state_views`."""
    return N * m + m + m * m + m * l + m * b + b + m * d + 3 * m * b + 2 * b * b + b + m


@numba.njit(cache=True)
def state_views(state, ints):
    """Views into the flat ``state``: ``S (N, m), mean (m,), K (m, m), P (m, l), W (m, b),
    ritz (b,), C (m, d)``, then the workspace ``X, Z, KZ (m, b), H, V (b, b), lam (b,), v (m,)``.
    One array keeps the fused kernel's call to three arguments (dispatch costs per argument)."""
    N, m, l, d, b = ints[N_], ints[M_], ints[L_], ints[D_], ints[B_]
    S, o = _take(state, 0, N, m)
    mean, o = _take(state, o, 1, m)
    K, o = _take(state, o, m, m)
    P, o = _take(state, o, m, l)
    W, o = _take(state, o, m, b)
    ritz, o = _take(state, o, 1, b)
    C, o = _take(state, o, m, d)
    X, o = _take(state, o, m, b)
    Z, o = _take(state, o, m, b)
    KZ, o = _take(state, o, m, b)
    H, o = _take(state, o, b, b)
    V, o = _take(state, o, b, b)
    lam, o = _take(state, o, 1, b)
    v, o = _take(state, o, 1, m)
    return S, mean[0], K, P, W, ritz[0], C, X, Z, KZ, H, V, lam[0], v[0]


@numba.njit(cache=True, inline="always")
def _take(state, o, rows, cols):
    return state[o : o + rows * cols].reshape((rows, cols)), o + rows * cols


@numba.njit(cache=True)
def step_covariance(state, ints, s, push):
    """One ``incremental`` (``ints[ITERATIONS] == 0``) or ``warm`` update, fused: push ``s`` (20,)
    (if ``push``; eqs. 9-10), then ``eigh`` or the warm iteration (``eigh`` the first time);
    ``ints[ACTIVE]`` becomes the number of active columns and ``ints[UPDATES]`` counts the
    updates. Returns False while not adapting yet (C untouched)."""
    S, mean, K, P, W, ritz, C, X, Z, KZ, H, V, lam, v = state_views(state, ints)
    ring = ints[HEAD:ACTIVE]
    if push:
        push_into(S, ring, mean, K, s, ints[CENTERED] != 0, True)
    if ints[COUNT] == 0 or not (ints[EARLY] != 0 or ints[COUNT] == ints[N_]):
        return False
    if ints[ITERATIONS] == 0 or ints[SEEDED] == 0:
        ints[SEEDED] = 1
        ints[ACTIVE] = _evd_into(K, P, W, ritz, C, Z, lam, v)
    else:
        ints[ACTIVE] = _warm_into(K, P, W, ritz, C, s, mean, ints[CENTERED] != 0, ints[ITERATIONS],
                                  ints[INJECT] != 0, X, Z, KZ, H, V, lam, v)  # fmt: skip
    ints[UPDATES] += 1
    return True


def batch_candidates(samples, backend, W, anchor, em_iterations=4):
    """The O(N) backends on the whole buffer ``samples`` (n, 20) (already centred, or not):
    ``(Z (20, b), eigenvalues (b,), trace)`` with ``b = W.shape[1]``, ready for
    :func:`finish_into`. ``em`` starts from the block ``W`` (20, b); where the data is rank-
    deficient it falls back to ``evd``, as it does when ``W`` is still zero."""
    n, b = samples.shape[0], W.shape[1]
    em = _em(samples, W, anchor, em_iterations) if backend == "em" and np.any(W) else None
    if em is not None:
        Z, lam, trace = em
    elif backend == "svd":
        _, sigma, Vt = np.linalg.svd(samples, full_matrices=False)
        Z, lam, trace = Vt[:b].T, sigma[:b] ** 2 / n, np.sum(sigma**2) / n
    else:
        w, V = np.linalg.eigh(samples.T @ samples / n)
        Z, lam, trace = V[:, ::-1][:, :b], w[::-1][:b], np.sum(w)
    Z = np.hstack([Z, np.zeros((Z.shape[0], b - Z.shape[1]))])  # fewer samples than columns: pad
    return Z, np.concatenate([lam, np.zeros(b - lam.shape[0])]), float(trace)


def _em(X, W, anchor, iterations):
    """Roweis EM PCA on X (n, 20) from the orthonormal block W (20, d), then orthonormalisation
    and a Rayleigh-Ritz rotation so the columns are eigenvector estimates; None where the data
    is rank-deficient (a singular E- or M-step)."""
    C = W
    try:
        for _ in range(iterations):
            Y = X @ np.linalg.solve(C.T @ C, C.T).T  # E-step Y^T = ((C^T C)^-1 C^T S)^T, (n, d)
            C = np.ascontiguousarray(np.linalg.solve(Y.T @ Y, Y.T @ X).T)  # M-step S Y^T (Y Y^T)^-1, (20, d)
    except np.linalg.LinAlgError:
        return None
    if not np.all(np.isfinite(C)):
        return None
    Q, _ = np.linalg.qr(C - anchor @ (anchor.T @ C))
    XQ = X @ Q
    w, V = np.linalg.eigh(XQ.T @ XQ / X.shape[0])
    return Q @ V[:, ::-1], w[::-1], np.einsum("ij,ij->", X, X) / X.shape[0]
