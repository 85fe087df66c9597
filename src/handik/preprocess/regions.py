"""Depth-continuous regions of a depth image: their sizes, and pieces of one object joined again.

The segmentation splits the image into pieces wherever neighbouring depths jump; a curled hand
splits too (a finger in front of another is a few centimetres nearer). These kernels give each
piece's metric area and depth range in one pass, and join pieces that touch in the image
(within a few pixels) at nearly the same depth, so that one curled hand is one region again
while a hand in front of a body (10 cm and more behind it) stays apart.
"""

from __future__ import annotations

import numba
import numpy as np

# columns of region_stats' table
COUNT, AREA, NEAR, FAR, V0, V1, U0, U1 = range(8)
N_STATS = 8


@numba.njit(cache=True)
def region_stats(labels, n, depth, fx, fy):
    """Per label 0..n a row ``(pixels, metric area m^2, nearest depth, farthest depth, v0, v1,
    u0, u1)`` (the bounding box inclusive); label 0 (background) included."""
    stats = np.zeros((n + 1, N_STATS))
    stats[:, NEAR] = np.inf
    stats[:, V0] = stats[:, U0] = 1 << 30
    stats[:, V1] = stats[:, U1] = -1
    scale = 1.0 / (fx * fy)
    H, W = labels.shape
    for v in range(H):
        for u in range(W):
            k = labels[v, u]
            if k == 0:
                continue
            z = depth[v, u]
            s = stats[k]
            s[COUNT] += 1
            s[AREA] += z * z * scale
            s[NEAR] = min(s[NEAR], z)
            s[FAR] = max(s[FAR], z)
            s[V0] = min(s[V0], v)
            s[V1] = max(s[V1], v)
            s[U0] = min(s[U0], u)
            s[U1] = max(s[U1], u)
    return stats


@numba.njit(cache=True)
def _root(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]
        a = parent[a]
    return a


@numba.njit(cache=True)
def join_pieces(labels, n, depth, eligible, radius, join_m):
    """Group labels 1..n: two eligible labels join where a pixel of one lies within ``radius``
    pixels (in both directions) of a pixel of the other and their depths differ by less than
    ``join_m``. Returns ``group`` (n + 1,): the smallest label of each one's group (0 for 0)."""
    parent = np.arange(n + 1)
    H, W = labels.shape
    for v in range(H):
        for u in range(W):
            a = labels[v, u]
            if a == 0 or not eligible[a]:
                continue
            # only a piece's rim can be near another piece
            rim = False
            for dv in range(-1, 2):
                for du in range(-1, 2):
                    q, p = v + dv, u + du
                    if 0 <= q < H and 0 <= p < W and labels[q, p] != a:
                        rim = True
            if not rim:
                continue
            z = depth[v, u]
            for q in range(max(v - radius, 0), min(v + radius + 1, H)):
                for p in range(max(u - radius, 0), min(u + radius + 1, W)):
                    b = labels[q, p]
                    if b == 0 or b == a or not eligible[b] or abs(depth[q, p] - z) >= join_m:
                        continue
                    ra, rb = _root(parent, a), _root(parent, b)
                    if ra != rb:
                        parent[max(ra, rb)] = min(ra, rb)
    group = np.empty(n + 1, dtype=np.int64)
    for k in range(n + 1):
        group[k] = _root(parent, k)
    return group


def regions(labels: np.ndarray, n: int, depth: np.ndarray, fx: float, fy: float) -> np.ndarray:
    """:func:`region_stats` of labels (H, W) int 0..n over metric ``depth`` (H, W); (n + 1, 8)."""
    return region_stats(np.ascontiguousarray(labels), int(n), np.ascontiguousarray(depth, dtype=np.float64),
                        float(fx), float(fy))  # fmt: skip


def groups(labels: np.ndarray, n: int, depth: np.ndarray, eligible: np.ndarray, radius: int, join_m: float):
    """:func:`join_pieces`: the group (n + 1,) of every label (eligible (n + 1,) bool)."""
    return join_pieces(np.ascontiguousarray(labels), int(n), np.ascontiguousarray(depth, dtype=np.float64),
                       np.ascontiguousarray(eligible, dtype=np.bool_), int(radius), float(join_m))  # fmt: skip


@numba.njit(cache=True)
def _beyond_all(points, centres, radii, out):
    """Every point against every ball (the specification of :func:`_beyond`)."""
    for i in range(points.shape[0]):
        best = np.inf
        for j in range(centres.shape[0]):
            dx = points[i, 0] - centres[j, 0]
            dy = points[i, 1] - centres[j, 1]
            dz = points[i, 2] - centres[j, 2]
            d = np.sqrt(dx * dx + dy * dy + dz * dz) - radii[j]
            if d < best:
                best = d
        out[i] = best


@numba.njit(cache=True)
def _beyond(points, centres, radii, out):
    """:func:`_beyond_all` with a square root only where a ball can be the nearest so far:
    one whose squared distance is more than ``(best + r + 1e-9)^2`` is farther than the best
    by more than any rounding, so it cannot change it. The values are the same, bit for bit."""
    for i in range(points.shape[0]):
        best = np.inf
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        for j in range(centres.shape[0]):
            dx = px - centres[j, 0]
            dy = py - centres[j, 1]
            dz = pz - centres[j, 2]
            d2 = dx * dx + dy * dy + dz * dz
            reach = best + radii[j] + 1e-9
            if reach >= 0.0 and d2 > reach * reach:
                continue
            d = np.sqrt(d2) - radii[j]
            if d < best:
                best = d
        out[i] = best


# (no NaN and no sign of zero to keep: the loop's minimum may then be vectorised; no
# reassociation and no fused multiply-add, so each squared distance is rounded as written)
@numba.njit(cache=True, fastmath={"nnan", "nsz"})
def _nearest(points, cx, cy, cz, out):
    """The distance (m) of each of ``points`` (n, 3), finite, to the nearest of the centres
    ``cx, cy, cz`` (m,): the square root of the least squared distance (the same value as the
    least distance: the root is monotonic and correctly rounded)."""
    for i in range(points.shape[0]):
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        best = np.inf
        for j in range(cx.shape[0]):
            dx = px - cx[j]
            dy = py - cy[j]
            dz = pz - cz[j]
            best = min(best, dx * dx + dy * dy + dz * dz)
        out[i] = np.sqrt(best)


def distance_beyond(points: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """How far (m) each of ``points`` (n, 3), finite, lies beyond the nearest of the balls
    ``centres`` (m, 3) with ``radii`` (m,) (negative inside one; +inf without balls). The
    balls of radius 0 (points) by their least squared distance, the others by
    :func:`_beyond`: the same values as :func:`distance_beyond_reference`, bit for bit."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    centres = np.asarray(centres, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    out = np.full(len(points), np.inf)
    at_points = radii == 0.0
    if at_points.any():
        c = centres[at_points]
        _nearest(points, np.ascontiguousarray(c[:, 0]), np.ascontiguousarray(c[:, 1]), np.ascontiguousarray(c[:, 2]),
                 out)  # fmt: skip
    if not at_points.all():
        balls = np.empty(len(points))
        _beyond(points, np.ascontiguousarray(centres[~at_points]), np.ascontiguousarray(radii[~at_points]), balls)
        np.minimum(out, balls, out=out)
    return out


def distance_beyond_reference(points: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """:func:`distance_beyond` by every point against every ball."""
    out = np.empty(len(points))
    _beyond_all(np.ascontiguousarray(points, dtype=np.float64), np.ascontiguousarray(centres, dtype=np.float64),
                np.ascontiguousarray(radii, dtype=np.float64), out)  # fmt: skip
    return out
