"""Large flat surfaces in a depth image's objects: a table, a wall, a floor that the hand touches.

A hand resting on a table, or brushing a wall, is one depth-continuous object with it. Seen at a
grazing angle a table top is also narrow in the image, so the segmentation's width test (no disc
wider than a hand) does not see it. A plane does: :func:`find_surface` fits one to an object's
points by RANSAC and calls it a surface when its inliers spread farther than a hand in both
directions of the plane: principal standard deviations of at least 12 and 4.5 cm (a strip
42 x 16 cm; a flat open hand's are about 5.5 and 3 cm, a straight arm and hand in one plane
about 15 and 3 cm). At a grazing angle the jump test splits a table into strips in depth,
each a separate object: so the spreads asked for are a strip's, not a whole table's. And the
points must lie close to the plane (median within a third of the tolerance): a band across a
curved surface (a torso, 17 cm in radius, is within 1.2 cm of a plane over 18 cm) spreads
evenly over the whole tolerance. Where the points' places on the image's pixel grid are given,
the inliers measured are those of the largest connected patch of the plane (across gaps of a
grid cell: real surfaces have dropouts): a flat hand held in
front of a body it is joined to (by the arm) is a plane that crosses the body in bands far from
the hand, which together spread like a surface but are no one surface. The
segmentation then takes the surface's pixels out of the object and looks for the hand in what is
left.
"""

from __future__ import annotations

import numpy as np
import scipy.ndimage as ndi

_GAP_CELLS = 1  # inlier cells this many empty cells apart join one patch (see _largest_patch)


def find_surface(
    points: np.ndarray,
    tolerance_m: float = 0.012,
    min_spread_m: float = 0.045,
    min_length_m: float = 0.12,
    iterations: int = 64,
    seed: int = 0,
    cells: np.ndarray | None = None,
) -> tuple[np.ndarray, float] | None:
    """The dominant plane of ``points`` (n, 3) (m) if it is a large surface, else None.

    Returns ``(normal (3,), offset)`` with ``points @ normal - offset`` the signed distance (m)
    to the plane. RANSAC over ``iterations`` planes through three of the points (seeded); the
    plane with the most points within ``tolerance_m`` is refitted to those by least squares;
    it is a surface if its inliers' principal standard deviations are ``min_length_m`` and
    ``min_spread_m`` or more. ``cells`` (n, 2) int: each point's ``(row, column)`` on a grid of
    the image (points sampled on every s-th pixel: pixel // s); then only the inliers of the
    largest 8-connected patch of the grid count.
    """
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 3:
        return None
    rng = np.random.default_rng(seed)
    picks = rng.integers(0, len(points), size=(iterations, 3))
    a, b, c = points[picks[:, 0]], points[picks[:, 1]], points[picks[:, 2]]
    normals = np.cross(b - a, c - a)
    length = np.linalg.norm(normals, axis=1)
    ok = length > 1e-9
    if not ok.any():
        return None
    normals, a = normals[ok] / length[ok, None], a[ok]
    offsets = np.einsum("ij,ij->i", normals, a)
    counts = (np.abs(points @ normals.T - offsets) <= tolerance_m).sum(axis=0)  # (planes,)
    best = int(np.argmax(counts))
    on_plane = np.abs(points @ normals[best] - offsets[best]) <= tolerance_m
    if cells is not None:
        on_plane &= _largest_patch(np.asarray(cells), on_plane)
    inliers = points[on_plane]
    if len(inliers) < 3:
        return None
    centre = inliers.mean(axis=0)
    variances, axes = np.linalg.eigh(np.cov((inliers - centre).T))  # ascending
    if np.sqrt(max(variances[1], 0.0)) < min_spread_m or np.sqrt(variances[2]) < min_length_m:
        return None
    normal = axes[:, 0]
    offset = float(normal @ centre)
    # flat, not a band across a curved surface (a torso): a plane's points lie close to it
    # (sensor noise), a secant's spread evenly over the whole tolerance
    if np.median(np.abs(inliers @ normal - offset)) > tolerance_m / 3.0:
        return None
    return normal, offset


def _largest_patch(cells: np.ndarray, inside: np.ndarray) -> np.ndarray:
    """(n,) bool: the points ``inside`` (n,) bool whose grid ``cells`` (n, 2) lie in the largest
    patch of the inside points' cells (8-connected across gaps of up to ``_GAP_CELLS`` cells)."""
    if not inside.any():
        return inside
    rows, cols = cells[:, 0] - cells[:, 0].min(), cells[:, 1] - cells[:, 1].min()
    grid = np.zeros((rows.max() + 1, cols.max() + 1), dtype=bool)
    grid[rows[inside], cols[inside]] = True
    # (cells a gap of up to two apart are one patch: a real surface has dropouts and noise)
    labels, _ = ndi.label(ndi.binary_dilation(grid, iterations=_GAP_CELLS), structure=np.ones((3, 3), dtype=bool))
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    return inside & (labels[rows, cols] == int(np.argmax(sizes)))
