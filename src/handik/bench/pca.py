"""Speed and behaviour of the corrective-matrix backends (paper Table 1, and design studies).

:func:`bench_pca` times one corrective-matrix update (one new sample pushed + the new C) for
every backend and buffer size, as the median over many updates of a steady stream, all in one
run; ``handik bench pca`` prints it. The study functions measure, on synthetic residual
streams (planted directions outside the anchor plus noise), the choices the paper makes:
waiting for a full buffer, the centred covariance, and a full EVD per sample.
"""

from __future__ import annotations

import gc
import time
from dataclasses import dataclass

import numpy as np

from handik.hand.layout import N_POSTURE
from handik.synergy.adaptive import CorrectiveBasis
from handik.synergy.eigen import BACKENDS, complement_basis, top_eigenvectors

SIZES = (100, 500, 1000, 10000)
BATCH_BUDGET_S = 1.0  # time spent on the timed updates of one O(N) backend at one size, at most
MIN_UPDATES = 10


@dataclass(frozen=True)
class PCATiming:
    """Median time of one corrective-matrix update (microseconds) over ``updates`` updates."""

    backend: str
    n: int
    us_per_update: float
    updates: int


def planted_stream(anchor, n: int, sigmas=(0.4, 0.25, 0.15), noise: float = 0.02, offset=None, seed: int = 0):
    """Residual samples (n, 20) orthogonal to ``anchor`` (20, l), in radians: Gaussian amounts
    ``sigmas`` along orthonormal planted directions, isotropic ``noise`` per coordinate, plus a
    constant ``offset`` (20,) if given. Returns ``(samples, directions (20, len(sigmas)))``."""
    rng = np.random.default_rng(seed)
    B = complement_basis(np.asarray(anchor, dtype=np.float64))
    k = len(sigmas)
    directions = B @ np.linalg.qr(rng.normal(size=(B.shape[1], k)))[0] if k else np.zeros((N_POSTURE, 0))
    x = (rng.normal(size=(n, k)) * np.asarray(sigmas)) @ directions.T + noise * rng.normal(size=(n, N_POSTURE))
    if offset is not None:
        x += offset
    return np.ascontiguousarray(x - (x @ anchor) @ anchor.T), directions


def principal_angle(A: np.ndarray, B: np.ndarray) -> float:
    """Largest principal angle (radians) between the column spans of A and B (20, k)."""
    qa, _ = np.linalg.qr(A)
    qb, _ = np.linalg.qr(B)
    # the sine form stays accurate for tiny angles, where arccos of the cosines would not
    sine = np.linalg.norm(qb - qa @ (qa.T @ qb), 2)
    return float(np.arcsin(min(sine, 1.0)))


def random_anchor(l: int = 3, seed: int = 0) -> np.ndarray:
    """A random orthonormal anchor (20, l)."""
    return np.linalg.qr(np.random.default_rng(seed).normal(size=(N_POSTURE, l)))[0]


def _time_steps(basis: CorrectiveBasis, samples: np.ndarray) -> np.ndarray:
    """Nanoseconds of ``basis.step`` on each sample."""
    out = np.empty(len(samples), dtype=np.int64)
    step, clock = basis.step, time.perf_counter_ns
    for i, s in enumerate(samples):
        t0 = clock()
        step(s)
        out[i] = clock() - t0
    return out


def bench_pca(sizes=SIZES, repeats: int = 2000, backends=BACKENDS, n_correctives: int = 3, seed: int = 0,
              progress=None):  # fmt: skip
    """Table 1: the median update time of every backend at every buffer size.

    Each buffer is filled with a stream's samples first (and C computed once); then
    ``repeats`` updates are timed, fewer for an O(N) backend whose updates would take longer
    than :data:`BATCH_BUDGET_S` (at least :data:`MIN_UPDATES`). The sizes of one backend are
    timed in interleaved rounds, so a passing load on the machine hits them alike. Returns a
    list of :class:`PCATiming`, backend-major; ``progress(backend)`` before each backend.
    """
    anchor = random_anchor(3, seed)
    warmup, rounds = 3, 10
    results = []
    gc_was_enabled = gc.isenabled()
    gc.disable()  # a collection inside a timed update is noise, not cost
    try:
        for backend in backends:
            if progress is not None:
                progress(backend)
            bases, streams, counts, times = {}, {}, {}, {}
            for n in sizes:
                bases[n] = basis = CorrectiveBasis(anchor, n_correctives, n, backend)
                streams[n], _ = planted_stream(anchor, n + warmup + repeats, seed=seed)
                for s in streams[n][:n]:
                    basis.push(s)
                basis.update()
                first = _time_steps(basis, streams[n][n : n + warmup]).min() * 1e-9
                counts[n] = repeats
                if backend not in ("incremental", "warm"):
                    counts[n] = int(min(repeats, max(MIN_UPDATES, BATCH_BUDGET_S / first)))
                times[n] = []
            for r in range(rounds):
                for n in sizes:
                    lo, hi = n + warmup + r * counts[n] // rounds, n + warmup + (r + 1) * counts[n] // rounds
                    times[n].append(_time_steps(bases[n], streams[n][lo:hi]))
            for n in sizes:
                results.append(PCATiming(backend, n, float(np.median(np.concatenate(times[n]))) / 1e3, counts[n]))
    finally:
        if gc_was_enabled:
            gc.enable()
    return results


# --- design studies ---------------------------------------------------------------------------


def _angle_deg(C: np.ndarray, n_active: int, target: np.ndarray) -> float:
    """Largest principal angle (degrees) between span(target) (20, k) and the first k active
    columns of C; 90 when fewer than k columns are active."""
    k = target.shape[1]
    return 90.0 if n_active < k else float(np.degrees(principal_angle(C[:, :k], target)))


def study_fill(buffer_size: int = 250, n_samples: int = 1000, thresholds_deg=(10.0, 5.0, 3.0), seed: int = 1):
    """Adapting while the buffer fills vs. waiting for N valid samples (``incremental``).

    Returns ``{adapt_early: {"first_within": {threshold: valid samples until the planted
    subspace is first within threshold degrees}, "angle_deg": {samples: angle then}}}``.
    """
    anchor = random_anchor(3, seed)
    samples, directions = planted_stream(anchor, n_samples, seed=seed)
    checkpoints = (5, 10, 25, 50, 100, 250, 500, 1000)
    out = {}
    for early in (False, True):
        basis = CorrectiveBasis(anchor, 3, buffer_size, "incremental", adapt_early=early)
        first, angles = dict.fromkeys(thresholds_deg), {}
        for i, s in enumerate(samples, start=1):
            basis.step(s)
            angle = _angle_deg(basis.C, basis.n_active, directions)
            for threshold in thresholds_deg:
                if first[threshold] is None and angle < threshold:
                    first[threshold] = i
            if i in checkpoints:
                angles[i] = angle
        out[early] = {"first_within": first, "angle_deg": angles}
    return out


def study_centering(buffer_size: int = 250, offset_rad: float = 0.3, seed: int = 2):
    """Centred covariance vs. uncentred second moment, on three streams: the planted stream
    (zero mean), a constant offset of ``offset_rad`` outside the anchor (plus 1e-3 rad noise),
    and the planted stream plus that offset.

    For each stream and each ``centered``, after one buffer: ``energy``, the fraction of the
    residuals' energy ``sum |s|^2`` inside span(C), which is what the IK can reach, since the
    model ``theta = M_A alpha + mu`` has no term for the residuals' mean; ``offset``, the
    fraction of the offset's length inside span(C); ``variation``, the fraction of the planted
    variance inside span(C); and ``n_active``.
    """
    anchor = random_anchor(3, seed)
    o = complement_basis(anchor)[:, 0] * offset_rad
    streams = {
        "planted": planted_stream(anchor, buffer_size, seed=seed),
        "constant offset": planted_stream(anchor, buffer_size, sigmas=(), noise=1e-3, offset=o, seed=seed),
        "planted + offset": planted_stream(anchor, buffer_size, offset=o, seed=seed),
    }
    sigmas = np.array([0.4, 0.25, 0.15])
    out = {}
    for name, (samples, directions) in streams.items():
        for centered in (True, False):
            basis = CorrectiveBasis(anchor, 3, buffer_size, "evd", centered=centered)
            for s in samples:
                basis.step(s)
            C = basis.C
            planted = np.sum((C.T @ directions) ** 2 * sigmas[: directions.shape[1]] ** 2, axis=0)
            out[name, centered] = {
                "energy": float(np.sum((samples @ C) ** 2) / np.sum(samples**2)),
                "offset": float(np.linalg.norm(C.T @ o) / offset_rad) if "offset" in name else float("nan"),
                "variation": float(planted.sum() / np.sum(sigmas**2)) if directions.shape[1] else float("nan"),
                "n_active": basis.n_active,
            }
    return out


def study_warm(buffer_size: int = 250, n_samples: int = 20000, seed: int = 3, variants=None):
    """Warm-started subspace iteration vs. a full EVD per sample, on a drifting planted stream
    whose directions switch to new ones halfway (so the old C is orthogonal to the new data).

    For each variant ``(warm_iterations, warm_guard, warm_inject)`` and the ``incremental``
    backend (exact EVD): the angle (degrees) between C and the exact top-3 eigenvectors of
    the same incrementally kept covariance after every update (median, 99th percentile and
    maximum over the stream after the first fill, excluding 2N updates after the switch), the
    maximum in those 2N updates (the exact top-3 is ill-conditioned while the old and new
    eigenvalues cross), the smallest fraction ``trace(C^T K C) / (lambda_1 + lambda_2 +
    lambda_3)`` of the optimal captured variance over the whole stream, and the median update
    time (microseconds).
    """
    variants = variants or [(1, 0, False), (1, 1, False), (1, 1, True), (2, 1, True), (1, 2, True)]
    anchor = random_anchor(3, seed)
    half = n_samples // 2
    a, _ = planted_stream(anchor, half, seed=seed)
    b, _ = planted_stream(anchor, n_samples - half, seed=seed + 100)
    drift = np.linspace(0.0, 1.0, n_samples)[:, None]
    samples = np.ascontiguousarray(np.vstack([a, b]) * (1.0 + 0.5 * np.sin(6.0 * drift)))
    out = {}
    for variant in [None, *variants]:
        if variant is None:
            basis = CorrectiveBasis(anchor, 3, buffer_size, "incremental")
        else:
            it, guard, inject = variant
            basis = CorrectiveBasis(anchor, 3, buffer_size, "warm", warm_iterations=it, warm_guard=guard,
                                    warm_inject=inject)  # fmt: skip
        angles = np.full(n_samples, np.nan)
        captured = np.full(n_samples, np.nan)
        times = np.empty(n_samples)
        for i, s in enumerate(samples):
            t0 = time.perf_counter_ns()
            basis.step(s)
            times[i] = time.perf_counter_ns() - t0
            if i >= buffer_size - 1:
                K = basis.statistics()[1]
                exact, lam = top_eigenvectors(K, anchor, 3)
                angles[i] = np.degrees(principal_angle(basis.C, exact))
                captured[i] = np.trace(basis.C.T @ K @ basis.C) / np.sum(lam)
        steady = np.r_[angles[buffer_size:half], angles[half + 2 * buffer_size :]]
        out[variant or "evd"] = {
            "median_deg": float(np.median(steady)),
            "p99_deg": float(np.percentile(steady, 99)),
            "max_deg": float(np.max(steady)),
            "switch_max_deg": float(np.max(angles[half : half + 2 * buffer_size])),
            "min_captured": float(np.nanmin(captured)),
            "us_per_update": float(np.median(times[buffer_size:])) / 1e3,
        }
    return out
