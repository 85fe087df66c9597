"""Binary-image helpers of the segmentation, faster than their SciPy equivalents and equal to them.

- :func:`distance_transform` equals ``scipy.ndimage.distance_transform_edt`` (exact Euclidean
  distance to the nearest False pixel) bit for bit: the squared distances are integers, found
  by the two-pass lower-envelope algorithm of Felzenszwalb & Huttenlocher (2012) in a numba
  kernel, then square-rooted as SciPy does.
- :func:`fill_holes` equals ``scipy.ndimage.binary_fill_holes``: SciPy grows the background
  in from the border by repeated dilation; labelling the background once and keeping what
  touches the border is the same set, in one pass.
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.ndimage as ndi

_FAR = 1e20  # "infinite" squared distance; any real one (at most h^2 + w^2) is far smaller


@numba.njit(cache=True)
def _envelope_1d(f, n, d, v, z):
    """Squared-distance transform of the sampled function ``f`` (n,) into ``d`` (n,)."""
    k = 0
    v[0] = 0
    z[0] = -np.inf
    z[1] = np.inf
    for q in range(1, n):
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
    for q in range(n):
        while z[k + 1] < q:
            k += 1
        p = v[k]
        d[q] = (q - p) * (q - p) + f[p]


@numba.njit(cache=True)
def _squared_edt(mask):
    h, w = mask.shape
    n = max(h, w)
    f = np.empty(n)
    d = np.empty(n)
    v = np.empty(n, dtype=np.int64)
    z = np.empty(n + 1)
    out = np.empty((h, w))
    for u in range(w):  # columns
        for q in range(h):
            f[q] = _FAR if mask[q, u] else 0.0
        _envelope_1d(f, h, d, v, z)
        for q in range(h):
            out[q, u] = d[q]
    for r in range(h):  # rows
        for q in range(w):
            f[q] = out[r, q]
        _envelope_1d(f, w, d, v, z)
        for q in range(w):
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


def fill_holes(mask: np.ndarray) -> np.ndarray:
    """``mask`` (2-D bool) with every False region that does not touch the border set True
    (4-connected background, as ``scipy.ndimage.binary_fill_holes``)."""
    mask = np.asarray(mask, dtype=bool)
    labels, n = ndi.label(~mask)
    if n == 0:
        return mask.copy()
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    outside = np.zeros(n + 1, dtype=bool)
    outside[border] = True
    outside[0] = False
    return ~outside[labels]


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
def _dilate(mask, out):
    h, w = mask.shape
    out[:, :] = False
    for v in range(h):
        for u in range(w):
            if mask[v, u]:
                for qv in range(max(v - 1, 0), min(v + 2, h)):
                    for qu in range(max(u - 1, 0), min(u + 2, w)):
                        out[qv, qu] = True


def dilate(mask: np.ndarray, iterations: int = 1) -> np.ndarray:
    """Binary dilation by the full 3x3 square, ``iterations`` times
    (``scipy.ndimage.binary_dilation(mask, np.ones((3, 3)), iterations)``)."""
    out = np.ascontiguousarray(mask, dtype=np.bool_)
    for _ in range(iterations):
        grown = np.empty_like(out)
        _dilate(out, grown)
        out = grown
    return out
