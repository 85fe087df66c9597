"""The silhouette term: model points that the camera would see outside the hand pulled back in.

The paper's energy matches data to model only (each target point to its closest model point), so
nothing keeps a finger from lying where the camera saw empty space: a hidden or too-long finger
costs nothing. The silhouette term of the strongest model-based trackers (Tagliasacchi et al.
2015; Tkach et al. 2016) adds the other direction: points sampled on the model (on each capsule's
axis, and each fingertip's far end) are projected into the image, and each that falls outside
the sensor's hand mask is pulled towards the nearest mask pixel.

Here the pull is a 3D correspondence like the data term's: the model point's target is the
nearest mask pixel back-projected at the model point's own depth, so the term enters the same
normal equations (point to point, no plane term), with weight ``weight / n`` for each of the
``n`` samples outside (the data term's weights sum to one). The nearest mask pixel comes from a
distance transform of the mask on a grid of every ``step``-th pixel around the hand
(:class:`SilhouetteMap`, built once per frame); projections beyond the map are clamped to its
edge.

Units: metres, pixels; the camera frame of :mod:`handik.hand.kinematics`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.ndimage as ndi
from numba.extending import overload

from handik.hand.model import HandModel

UNPULLED_SEGMENTS = ("forearm",)  # the segmentation keeps only a few cm of the forearm
TIP_SUFFIX = "_dp"  # a digit's last segment: its far end is a sample too


@dataclass(frozen=True)
class SilhouetteMap:
    """The sensor's hand mask for the silhouette term, on a grid of every ``step``-th pixel.

    ``inside`` (h, w) bool: grid cell ``(a, b)`` (pixel ``(v0 + a step, u0 + b step)``) is hand;
    ``nearest_v, nearest_u`` (h, w) float: the image pixel ``(v, u)`` of the nearest hand cell;
    ``intrinsics`` ``(fx, fy, cx, cy)`` (pixels) of the image; ``depth`` (h, w) float or None:
    the nearest depth measured at or beside each cell (m, 0 where none), for the free-space term
    (:mod:`handik.solve.free_space`).
    """

    inside: np.ndarray
    nearest_v: np.ndarray
    nearest_u: np.ndarray
    v0: int
    u0: int
    step: int
    intrinsics: tuple[float, float, float, float]
    depth: np.ndarray | None = None

    @classmethod
    def from_mask(
        cls, mask: np.ndarray, intrinsics, step: int = 1, margin_px: int = 60, grow_px: int = 2,
        depth_m: np.ndarray | None = None,
    ) -> SilhouetteMap | None:  # fmt: skip
        """The map of a hand ``mask`` (H, W) bool: its cells on the grid of every ``step``-th
        pixel within its bounding box widened by ``margin_px``, the mask grown by ``grow_px``
        first (sensor noise and the rim the segmentation erodes); with ``depth_m`` (H, W) m the
        nearest depth of the mask as given (not where it was only grown) within one cell of each
        cell (zero where none). None for an empty mask."""
        mask = np.asarray(mask, dtype=bool)
        if not mask.any():
            return None
        step = max(int(step), 1)
        measured = mask  # (the depth is evidence only where the mask was measured, not where it was grown)
        grow_px = max(int(grow_px), 0)
        H, W = mask.shape
        rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
        # the grown mask's bounding box, and the map's window around it
        r0, r1 = max(rows[0] - grow_px, 0), min(rows[-1] + grow_px + 1, H)
        c0, c1 = max(cols[0] - grow_px, 0), min(cols[-1] + grow_px + 1, W)
        v0, v1 = max(r0 - margin_px, 0), min(r1 + margin_px, H)
        u0, u1 = max(c0 - margin_px, 0), min(c1 + margin_px, W)
        if grow_px > 0:
            # grown within the grown mask's box only (the same pixels as growing the whole
            # image; a third of the silhouette map's time at 320x240 went into the rest of it)
            grown = np.zeros_like(mask)
            grown[r0:r1, c0:c1] = ndi.binary_dilation(mask[r0:r1, c0:c1], iterations=grow_px)
            mask = grown
        v0, u0 = v0 - v0 % step, u0 - u0 % step  # (cells on the image's grid)
        inside = np.ascontiguousarray(mask[v0:v1:step, u0:u1:step])
        # the nearest hand cell of every cell (the indices of the nearest zero of ~inside)
        _, (a, b) = ndi.distance_transform_edt(~inside, return_indices=True)
        fx, fy, cx, cy = (float(x) for x in intrinsics)
        depth = None
        if depth_m is not None:
            # the nearest depth measured within a cell of each cell: a model point whose pixel
            # lies at an edge (a fingertip's) is judged by the surface beside it, not by what
            # the camera saw past the edge
            cells = np.s_[v0:v1:step, u0:u1:step]
            depth = np.where(measured[cells], np.asarray(depth_m, dtype=np.float64)[cells], np.inf)
            depth = ndi.minimum_filter(depth, size=3, mode="constant", cval=np.inf)
            depth[~np.isfinite(depth)] = 0.0
        return cls(inside, (v0 + a * step).astype(np.float64), (u0 + b * step).astype(np.float64), int(v0), int(u0),
                   step, (fx, fy, cx, cy), depth)  # fmt: skip

    @classmethod
    def around_hand(
        cls, depth_m: np.ndarray, hand: np.ndarray, intrinsics, step: int = 1, reach_m: float = 0.2,
        behind_m: float = 0.03,
    ) -> SilhouetteMap | None:  # fmt: skip
        """Where the camera saw something as near as the segmented ``hand`` (H, W) bool in
        ``depth_m`` (H, W) m: every measured pixel within ``reach_m`` (at the hand's nearest
        depth) of the hand and no farther than its farthest pixel and ``behind_m``, not only the
        hand's own pixels. The segmentation leaves out fingertips it cut (with the forearm, or
        across a depth gap) and whatever hides the hand; only where the camera saw through the
        model is it surely wrong. Grown by one cell, on the grid of every ``step``-th pixel.
        None for an empty ``hand``."""
        hand = np.asarray(hand, dtype=bool)
        if not hand.any():
            return None
        z = depth_m[hand]
        margin = int(np.ceil(reach_m * float(intrinsics[0]) / max(float(z.min()), 0.1)))
        rows, cols = np.flatnonzero(hand.any(axis=1)), np.flatnonzero(hand.any(axis=0))  # (the box, not every pixel)
        window = np.s_[max(rows[0] - margin, 0) : rows[-1] + margin + 1,
                       max(cols[0] - margin, 0) : cols[-1] + margin + 1]  # fmt: skip
        near = np.zeros(hand.shape, dtype=bool)
        d = depth_m[window]
        near[window] = (d > 0) & (d <= float(z.max()) + behind_m)
        return cls.from_mask(near, intrinsics, step, margin_px=0, grow_px=step, depth_m=depth_m)

    def arrays(self) -> tuple:
        """``(inside, nearest_v, nearest_u, grid (v0, u0, step, fx, fy, cx, cy))`` as the loop takes them."""
        return self.inside, self.nearest_v, self.nearest_u, np.array([self.v0, self.u0, self.step, *self.intrinsics])

    def depth_grid(self) -> np.ndarray:
        """``depth`` (h, w) as the loop takes it (all zero where the map has none: no free space)."""
        return np.zeros(self.inside.shape) if self.depth is None else self.depth


# a map with no cell: the loop's arguments where there is no silhouette term (one signature)
NO_MAP = (np.zeros((1, 1), dtype=np.bool_), np.zeros((1, 1)), np.zeros((1, 1)), np.zeros(7))
NO_DEPTH = np.zeros((1, 1))


def model_samples(model: HandModel) -> tuple[np.ndarray, np.ndarray]:
    """The model points the silhouette term projects: ``(joints (n,) int, local (n, 3))``, each
    in its joint's frame (m). Three points on each capsule's axis (its ends and middle; not
    the forearm stub's) and each fingertip's far end (the last segment's end moved out by its
    radius along its axis)."""
    joints, local = [], []
    for s, name in enumerate(model.segment_names):
        if name in UNPULLED_SEGMENTS:
            continue
        start, end = model.segment_starts[s], model.segment_ends[s]
        for t in (0.0, 0.5, 1.0):
            joints.append(model.segment_joints[s])
            local.append(start + t * (end - start))
        if name.endswith(TIP_SUFFIX):
            axis = end - start
            joints.append(model.segment_joints[s])
            local.append(end + model.segment_radii[s] * axis / max(float(np.linalg.norm(axis)), 1e-12))
    return np.array(joints, dtype=np.int64), np.array(local, dtype=np.float64).reshape(-1, 3)


def model_sample_radii(model: HandModel) -> np.ndarray:
    """The radius (m), shape (n,), of the capsule under each of :func:`model_samples`' points on
    a capsule's axis, and 0 for each fingertip's far end (a point on the surface): how far in
    front of a sample the model's surface lies, seen along its axis's normal."""
    radii = []
    for s, name in enumerate(model.segment_names):
        if name in UNPULLED_SEGMENTS:
            continue
        radii += [float(model.segment_radii[s])] * 3 + ([0.0] if name.endswith(TIP_SUFFIX) else [])
    return np.array(radii, dtype=np.float64)


def sample_point(frames, sample_joints, sample_local, i):
    """Model sample ``i`` in the camera frame: ``(x, y, z)`` (m) of ``sample_local[i]`` (3,)
    in the frame ``frames[sample_joints[i]]`` (4, 4)."""
    F = frames[sample_joints[i]]
    lx, ly, lz = sample_local[i, 0], sample_local[i, 1], sample_local[i, 2]
    return (F[0, 0] * lx + F[0, 1] * ly + F[0, 2] * lz + F[0, 3], F[1, 0] * lx + F[1, 1] * ly + F[1, 2] * lz + F[1, 3],
            F[2, 0] * lx + F[2, 1] * ly + F[2, 2] * lz + F[2, 3])  # fmt: skip


def silhouette_targets(frames, sample_joints, sample_local, inside, nearest_v, nearest_u, grid, weight, targets,
                       weights):  # fmt: skip
    """The term's correspondences at the joint ``frames`` (J, 4, 4) (camera from joint): for
    sample ``i`` (``sample_joints`` (n,), ``sample_local`` (n, 3)) whose projection's grid cell
    is not ``inside``, ``targets[i]`` (3,) is the nearest hand pixel back-projected at the
    sample's depth and ``weights[i] = weight / n``; else ``weights[i] = 0`` (and the target the
    sample itself). Returns the number of samples outside. Plain Python that numba compiles
    (the compiled loop gets it compiled, see below)."""
    n = sample_joints.shape[0]
    v0, u0, step, fx, fy, cx, cy = grid[0], grid[1], grid[2], grid[3], grid[4], grid[5], grid[6]
    h, w = inside.shape
    outside = 0
    for i in range(n):
        px, py, pz = sample_point(frames, sample_joints, sample_local, i)
        targets[i, 0], targets[i, 1], targets[i, 2] = px, py, pz
        weights[i] = 0.0
        if pz <= 1e-6 or step <= 0.0:
            continue
        u = fx * px / pz + cx
        v = fy * py / pz + cy
        a_cell = min(max(int(np.floor((v - v0) / step + 0.5)), 0), h - 1)
        b_cell = min(max(int(np.floor((u - u0) / step + 0.5)), 0), w - 1)
        if inside[a_cell, b_cell] and abs(v - (v0 + a_cell * step)) <= step and abs(u - (u0 + b_cell * step)) <= step:
            continue  # (a projection beyond the map's edge is outside, wherever it is clamped)
        targets[i, 0] = (nearest_u[a_cell, b_cell] - cx) / fx * pz
        targets[i, 1] = (nearest_v[a_cell, b_cell] - cy) / fy * pz
        weights[i] = weight / n
        outside += 1
    return outside


@overload(sample_point, jit_options={"cache": True})
def _sample_point_compiled(frames, sample_joints, sample_local, i):
    return sample_point


@overload(silhouette_targets, jit_options={"cache": True})
def _silhouette_targets_compiled(frames, sample_joints, sample_local, inside, nearest_v, nearest_u, grid, weight,
                                 targets, weights):  # fmt: skip
    return silhouette_targets
