"""Binary-image operations of the segmentation: numba kernels equal to SciPy's, and both sets.

:data:`NUMBA` (the fast path) and :data:`SCIPY` (the specification, SciPy's operations on the
whole image) are the two :class:`Morphology` sets that :func:`handik.preprocess.segment.segment_hand`
runs on.

- :func:`distance_transform` equals ``scipy.ndimage.distance_transform_edt`` (exact Euclidean
  distance to the nearest False pixel) bit for bit: the squared distances are integers, found
  by the two-pass lower-envelope algorithm of Felzenszwalb & Huttenlocher (2012) in a numba
  kernel, then square-rooted as SciPy does.
- :func:`fill_holes` equals ``scipy.ndimage.binary_fill_holes``: SciPy grows the background
  in from the border by repeated dilation; one flood fill from the border's background pixels
  reaches the same set.
- :func:`label` equals ``scipy.ndimage.label`` with the 3x3 structure (8-connected), the
  numbering included: union-find over the raster scan, then the components numbered in the
  order of their first pixel.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numba
import numpy as np
import scipy.ndimage as ndi

_FAR = 1e20  # "infinite" squared distance; any real one (at most h^2 + w^2) is far smaller


@numba.njit(cache=True, nogil=True)
def _envelope_1d(f, a, b, d, v, z):
    """Squared-distance transform of the sampled function ``f`` over its indices ``a..b - 1``
    into ``d`` (the same indices); ``v`` and ``z`` are work arrays of at least ``b - a`` and
    ``b - a + 1`` elements."""
    k = 0
    v[0] = a
    z[0] = -np.inf
    z[1] = np.inf
    for q in range(a + 1, b):
        while True:
            p = v[k]
            s = ((f[q] + q * q) - (f[p] + p * p)) / (2.0 * q - 2.0 * p)
            if s <= z[k] and k > 0:
                k -= 1
                continue
            if s <= z[k]:  # k == 0: the new parabola replaces the first
                v[0] = q
                z[1] = np.inf
                break
            k += 1
            v[k] = q
            z[k] = s
            z[k + 1] = np.inf
            break
    k = 0
    for q in range(a, b):
        while z[k + 1] < q:
            k += 1
        p = v[k]
        d[q] = (q - p) * (q - p) + f[p]


@numba.njit(cache=True, nogil=True)
def _squared_edt(mask):
    h, w = mask.shape
    out = np.zeros((h, w))
    # the column pass of a binary image needs no envelope: each pixel's squared distance to the
    # nearest False pixel of its column, from a sweep down and one up (row by row, so the
    # memory is read in order); integers, so the same values as the envelope gives
    far = h + w  # farther than any real distance: "no False pixel in this column"
    g = np.empty((h, w), dtype=np.int64)
    for u in range(w):
        g[0, u] = far if mask[0, u] else 0
    for r in range(1, h):
        for u in range(w):
            g[r, u] = min(g[r - 1, u] + 1, far) if mask[r, u] else 0
    for r in range(h - 2, -1, -1):
        for u in range(w):
            if g[r + 1, u] + 1 < g[r, u]:
                g[r, u] = g[r + 1, u] + 1
    f = np.empty(w)
    d = np.empty(w)
    v = np.empty(w, dtype=np.int64)
    z = np.empty(w + 1)
    for r in range(h):  # rows: the lower envelope of the column distances' parabolas
        # only between the row's first and last True pixel, and one False pixel either side:
        # beyond that every pixel is False (distance 0), and for a pixel within, the False one
        # beside the span is nearer than any beyond it (exact: the envelope's minimum is)
        first, last = -1, -1
        for q in range(w):
            if mask[r, q]:
                if first < 0:
                    first = q
                last = q
        if first < 0:
            continue  # (a row of False pixels: 0)
        a, b = max(first - 1, 0), min(last + 2, w)
        for q in range(a, b):
            f[q] = _FAR if g[r, q] >= far else float(g[r, q] * g[r, q])
        _envelope_1d(f, a, b, d, v, z)
        for q in range(a, b):
            out[r, q] = d[q]
    return out


def distance_transform(mask: np.ndarray) -> np.ndarray:
    """Euclidean distance (pixels, float64, shape of ``mask``) from each True pixel of a 2-D
    boolean ``mask`` to the nearest False pixel (0 on False pixels). ``mask`` must contain a
    False pixel."""
    mask = np.ascontiguousarray(mask, dtype=np.bool_)
    if mask.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {mask.shape}")
    if mask.all():
        raise ValueError("mask has no False pixel to measure the distance to")
    return np.sqrt(_squared_edt(mask))


@numba.njit(cache=True)
def _outside(mask, seen, stack):
    """Mark in ``seen`` the False pixels of ``mask`` 4-connected to the border (a flood fill
    from every border pixel, with ``stack`` (h * w,) as its work list)."""
    h, w = mask.shape
    top = 0
    for v in range(h):
        for u in range(w):
            if (v == 0 or v == h - 1 or u == 0 or u == w - 1) and not mask[v, u] and not seen[v, u]:
                seen[v, u] = True
                stack[top] = v * w + u
                top += 1
    while top > 0:
        top -= 1
        v, u = divmod(stack[top], w)
        for dv, du in ((-1, 0), (1, 0), (0, -1), (0, 1)):
            a, b = v + dv, u + du
            if 0 <= a < h and 0 <= b < w and not mask[a, b] and not seen[a, b]:
                seen[a, b] = True
                stack[top] = a * w + b
                top += 1


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """``mask`` (2-D bool) with every False region that does not touch the border set True
    (4-connected background, as ``scipy.ndimage.binary_fill_holes``)."""
    mask = np.ascontiguousarray(mask, dtype=np.bool_)
    if mask.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {mask.shape}")
    seen = np.zeros(mask.shape, dtype=np.bool_)
    _outside(mask, seen, np.empty(mask.size, dtype=np.int64))
    return ~seen


@numba.njit(cache=True)
def _find(parent, a):
    while parent[a] != a:
        parent[a] = parent[parent[a]]  # path halving
        a = parent[a]
    return a


@numba.njit(cache=True)
def _label8(mask, labels, parent):
    h, w = mask.shape
    n = 0
    for v in range(h):  # provisional labels, merged through the already-labelled neighbours
        for u in range(w):
            if not mask[v, u]:
                labels[v, u] = 0
                continue
            best = 0
            for dv, du in ((-1, -1), (-1, 0), (-1, 1), (0, -1)):
                a, b = v + dv, u + du
                if 0 <= a and 0 <= b < w and labels[a, b] > 0:
                    root = _find(parent, labels[a, b])
                    if best == 0:
                        best = root
                    elif root != best:
                        lo, hi = min(root, best), max(root, best)
                        parent[hi] = lo
                        best = lo
            if best == 0:
                n += 1
                parent[n] = n
                best = n
            labels[v, u] = best
    # final labels 1.. in the raster order of each component's first pixel, as SciPy numbers them
    final = np.zeros(n + 1, dtype=np.int32)
    count = 0
    for v in range(h):
        for u in range(w):
            if labels[v, u] > 0:
                root = _find(parent, labels[v, u])
                if final[root] == 0:
                    count += 1
                    final[root] = count
                labels[v, u] = final[root]
    return count


def label(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """8-connected components of a 2-D boolean ``mask``: ``(labels (H, W) int32, count)``, 0
    off the mask and 1..count in the raster order of each component's first pixel (the same as
    ``scipy.ndimage.label(mask, structure=np.ones((3, 3)))``)."""
    mask = np.ascontiguousarray(mask, dtype=np.bool_)
    if mask.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {mask.shape}")
    labels = np.empty(mask.shape, dtype=np.int32)
    # at most one provisional label per True pixel (index 0 unused)
    parent = np.empty(mask.size + 1, dtype=np.int32)
    count = _label8(mask, labels, parent)
    return labels, count


@numba.njit(cache=True)
def _far_side_of_jumps(depth, jump_m, far):
    h, w = depth.shape
    for v in range(h):
        for u in range(w):
            a = depth[v, u]
            if a <= 0.0:
                continue
            if u + 1 < w:
                b = depth[v, u + 1]
                if b > 0.0 and abs(b - a) > jump_m:
                    if b > a:
                        far[v, u + 1] = True
                    else:
                        far[v, u] = True
            if v + 1 < h:
                b = depth[v + 1, u]
                if b > 0.0 and abs(b - a) > jump_m:
                    if b > a:
                        far[v + 1, u] = True
                    else:
                        far[v, u] = True


def far_side_of_jumps(depth: np.ndarray, jump_m: float) -> np.ndarray:
    """Pixels (H, W) bool on the far side of a depth jump: of every pair of 4-neighbours that
    are both measured (> 0) and differ by more than ``jump_m``, the farther one."""
    depth = np.ascontiguousarray(depth, dtype=np.float64)
    far = np.zeros(depth.shape, dtype=np.bool_)
    _far_side_of_jumps(depth, float(jump_m), far)
    return far


def far_side_of_jumps_reference(depth: np.ndarray, jump_m: float) -> np.ndarray:
    """Plain NumPy :func:`far_side_of_jumps` (the reference path)."""
    far = np.zeros(depth.shape, dtype=bool)
    measured = depth > 0  # a missing neighbour is no jump
    jump = (np.abs(np.diff(depth, axis=1)) > jump_m) & measured[:, 1:] & measured[:, :-1]
    right_far = depth[:, 1:] > depth[:, :-1]
    far[:, 1:] |= jump & right_far
    far[:, :-1] |= jump & ~right_far
    jump = (np.abs(np.diff(depth, axis=0)) > jump_m) & measured[1:, :] & measured[:-1, :]
    down_far = depth[1:, :] > depth[:-1, :]
    far[1:, :] |= jump & down_far
    far[:-1, :] |= jump & ~down_far
    return far


@numba.njit(cache=True)
def _excess(depth, v, u, dv, du, s, jump_m):
    """How much farther (m) pixel (v, u) is than the mean of its two neighbours ``s`` pixels away
    along (dv, du); 0 where one is unmeasured, outside the image, or across a jump."""
    h, w = depth.shape
    a, b = v - s * dv, u - s * du
    c, e = v + s * dv, u + s * du
    if v < 0 or u < 0 or v >= h or u >= w or a < 0 or b < 0 or c >= h or e >= w:
        return 0.0
    z, z0, z1 = depth[v, u], depth[a, b], depth[c, e]
    if z <= 0.0 or z0 <= 0.0 or z1 <= 0.0 or abs(z - z0) > jump_m or abs(z - z1) > jump_m:
        return 0.0
    return z - 0.5 * (z0 + z1)


@numba.njit(cache=True)
def _creases(depth, step_m, min_m, fx, jump_m, out):
    h, w = depth.shape
    for v in range(h):
        for u in range(w):
            z = depth[v, u]
            if z <= 0.0:
                continue
            s = max(1, int(step_m * fx / z + 0.5))
            for dv, du in ((0, 1), (1, 0)):
                x = _excess(depth, v, u, dv, du, s, jump_m)
                # the deepest pixel across the valley: one line, not a band
                if (
                    x > min_m
                    and x >= _excess(depth, v - dv, u - du, dv, du, s, jump_m)
                    and x > _excess(depth, v + dv, u + du, dv, du, s, jump_m)
                ):
                    out[v, u] = True


def creases(depth: np.ndarray, step_m: float, min_m: float, fx: float, jump_m: float) -> np.ndarray:
    """Pixels (H, W) bool at the bottom of a valley of ``depth`` (H, W) metres (0: unmeasured):
    where, along a row or a column, a pixel lies more than ``min_m`` farther than the mean of
    its two neighbours ``step_m`` away (metric; ``step_m fx / z`` pixels at its depth ``z``, at
    least 1), and at least as far as the pixels beside it in that direction do (one line
    along the valley's bottom), its neighbours measured and within ``jump_m`` (the step rounded half up). A crease where
    two surfaces meet at an angle: an object in the hand touching it, fingers side by side; a
    smooth surface has none (its sides bulge towards the camera)."""
    depth = np.ascontiguousarray(depth, dtype=np.float64)
    out = np.zeros(depth.shape, dtype=np.bool_)
    _creases(depth, float(step_m), float(min_m), float(fx), float(jump_m), out)
    return out


def creases_reference(depth: np.ndarray, step_m: float, min_m: float, fx: float, jump_m: float) -> np.ndarray:
    """Plain NumPy :func:`creases` (the reference path)."""
    depth = np.asarray(depth, dtype=np.float64)
    h, w = depth.shape
    v, u = np.nonzero(depth > 0)
    s = np.maximum(1, (step_m * fx / depth[v, u] + 0.5).astype(np.int64))
    padded = np.pad(depth, 1)  # (excesses one pixel beyond the image: 0)
    out = np.zeros((h, w), dtype=bool)

    def excess(vv, uu, dv, du):
        inside = (vv >= 0) & (vv < h) & (uu >= 0) & (uu < w)
        a, b, c, e = vv - s * dv, uu - s * du, vv + s * dv, uu + s * du
        ok = inside & (a >= 0) & (b >= 0) & (c < h) & (e < w)
        z = padded[np.clip(vv, -1, h) + 1, np.clip(uu, -1, w) + 1]
        z0 = depth[np.clip(a, 0, h - 1), np.clip(b, 0, w - 1)]
        z1 = depth[np.clip(c, 0, h - 1), np.clip(e, 0, w - 1)]
        ok &= (z > 0) & (z0 > 0) & (z1 > 0) & (np.abs(z - z0) <= jump_m) & (np.abs(z - z1) <= jump_m)
        return np.where(ok, z - 0.5 * (z0 + z1), 0.0)

    for dv, du in ((0, 1), (1, 0)):
        x = excess(v, u, dv, du)
        keep = (x > min_m) & (x >= excess(v - dv, u - du, dv, du)) & (x > excess(v + dv, u + du, dv, du))
        out[v[keep], u[keep]] = True
    return out


@numba.njit(cache=True)
def _erode(mask, out):
    h, w = mask.shape
    for v in range(h):
        for u in range(w):
            keep = mask[v, u] and 0 < v < h - 1 and 0 < u < w - 1
            if keep:
                for dv in range(-1, 2):
                    for du in range(-1, 2):
                        if not mask[v + dv, u + du]:
                            keep = False
            out[v, u] = keep


def erode(mask: np.ndarray) -> np.ndarray:
    """Binary erosion by the full 3x3 square, outside the image counting as False
    (``scipy.ndimage.binary_erosion(mask, np.ones((3, 3)))``)."""
    mask = np.ascontiguousarray(mask, dtype=np.bool_)
    out = np.empty_like(mask)
    _erode(mask, out)
    return out


@numba.njit(cache=True)
def _dilate(mask, radius, out):
    # the (2 r + 1)-square is the product of a row and a column segment: dilate the rows, then
    # the columns of that, each pixel looking at 2 r + 1 neighbours instead of (2 r + 1)^2
    h, w = mask.shape
    rows = np.zeros((h, w), dtype=np.bool_)
    for v in range(h):
        last = -w - radius - 1  # the last True pixel of this row so far
        for u in range(w + radius):
            if u < w and mask[v, u]:
                last = u
            if u - radius >= 0:
                rows[v, u - radius] = u - last <= 2 * radius
    out[:, :] = False
    for v in range(h):
        for q in range(max(v - radius, 0), min(v + radius + 1, h)):
            for u in range(w):
                if rows[q, u]:
                    out[v, u] = True


def dilate(mask: np.ndarray, iterations: int = 1) -> np.ndarray:
    """Binary dilation of a 2-D mask by the full 3x3 square, ``iterations`` >= 1 times
    (``scipy.ndimage.binary_dilation(mask, np.ones((3, 3)), iterations)``): one dilation by the
    square of side ``2 iterations + 1``, the same set, since the image is a rectangle.
    (``iterations`` < 1 returns a copy; SciPy would dilate until nothing changes.)"""
    mask = np.ascontiguousarray(mask, dtype=np.bool_)
    if mask.ndim != 2:
        raise ValueError(f"mask must be 2-D, got shape {mask.shape}")
    if iterations < 1:
        return mask.copy()
    out = np.empty_like(mask)
    _dilate(mask, int(iterations), out)
    return out


# -- the specification: SciPy's operations, on the whole image ----------------------------------

_SQUARE = np.ones((3, 3), dtype=bool)  # 8-connectivity


def erode_reference(mask: np.ndarray) -> np.ndarray:
    """SciPy's binary erosion by the 3x3 square (what :func:`erode` equals)."""
    return ndi.binary_erosion(mask, structure=_SQUARE)


def dilate_reference(mask: np.ndarray, iterations: int = 1) -> np.ndarray:
    """SciPy's binary dilation by the 3x3 square, ``iterations`` times (what :func:`dilate` equals)."""
    return ndi.binary_dilation(mask, structure=_SQUARE, iterations=iterations)


def label_reference(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """SciPy's 8-connected labelling (what :func:`label` equals, numbering included)."""
    return ndi.label(mask, structure=_SQUARE)


def band_window(band: np.ndarray) -> tuple[int, int, int, int]:
    """``(v0, v1, u0, u1)``: the bounding box of ``band`` (H, W) bool with a margin of two
    pixels, clipped to the image. Every step of the segmentation after the depth band is local
    (3x3 neighbourhoods, components of the band), so it gives the same result there as on the
    whole image, several times faster when the hand covers a small part of it."""
    rows, cols = np.nonzero(band.any(axis=1))[0], np.nonzero(band.any(axis=0))[0]
    return (int(max(rows[0] - 2, 0)), int(min(rows[-1] + 3, band.shape[0])), int(max(cols[0] - 2, 0)),
            int(min(cols[-1] + 3, band.shape[1])))  # fmt: skip


def whole_image(band: np.ndarray) -> tuple[int, int, int, int]:
    """``(0, H, 0, W)``: no window (the specification works on the whole image)."""
    return 0, band.shape[0], 0, band.shape[1]


class Morphology(NamedTuple):
    """The binary-image operations the segmentation runs on, and the window it runs them in;
    :data:`NUMBA` and :data:`SCIPY` give the same masks, pixel for pixel (tested)."""

    name: str
    window: Callable[[np.ndarray], tuple[int, int, int, int]]
    far_side_of_jumps: Callable[[np.ndarray, float], np.ndarray]
    erode: Callable[[np.ndarray], np.ndarray]
    dilate: Callable[..., np.ndarray]
    label: Callable[[np.ndarray], tuple[np.ndarray, int]]
    fill_holes: Callable[[np.ndarray], np.ndarray]
    distance_transform: Callable[[np.ndarray], np.ndarray]
    creases: Callable[..., np.ndarray]


NUMBA = Morphology("numba", band_window, far_side_of_jumps, erode, dilate, label, fill_holes, distance_transform,
                   creases)  # fmt: skip
SCIPY = Morphology("scipy", whole_image, far_side_of_jumps_reference, erode_reference, dilate_reference,
                   label_reference, ndi.binary_fill_holes, ndi.distance_transform_edt, creases_reference)  # fmt: skip
