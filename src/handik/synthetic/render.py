"""Synthetic depth images of the capsule hand, by ray casting, with a sensor noise model.

Every pixel's ray is intersected with every capsule whose screen-space bounding box covers the
pixel, and the nearest hit wins, so self-occlusion is real. Besides depth, the renderer gives
the segment id and the surface normal of each pixel (ground truth for tests and figures).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba
import numpy as np

from handik.hand.kinematics import capsules
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics


@numba.njit(cache=True, inline="always")
def _ray_capsule(dx, dy, dz, ax, ay, az, bx, by, bz, r):
    """Nearest positive ray parameter ``t`` (ray ``t * d`` from the origin, ``|d| = 1``), or -1.

    Body: the quadratic of the infinite cylinder, kept if the hit lies between the ends; caps:
    the sphere at the end the body test fell beyond (Quilez's capsule intersection).
    """
    bax, bay, baz = bx - ax, by - ay, bz - az
    oax, oay, oaz = -ax, -ay, -az
    baba = bax * bax + bay * bay + baz * baz
    bard = bax * dx + bay * dy + baz * dz
    baoa = bax * oax + bay * oay + baz * oaz
    rdoa = dx * oax + dy * oay + dz * oaz
    oaoa = oax * oax + oay * oay + oaz * oaz
    qa = baba - bard * bard
    qb = baba * rdoa - baoa * bard
    qc = baba * oaoa - baoa * baoa - r * r * baba
    h = qb * qb - qa * qc
    if h >= 0.0:
        if qa > 1e-30:
            t = (-qb - math.sqrt(h)) / qa
            y = baoa + t * bard
            if 0.0 < y < baba and t > 0.0:
                return t
        else:  # ray parallel to the axis: only the caps can be hit
            y = baoa
        # a cap: the sphere at the start if the body hit lay before it, else at the end
        if y <= 0.0:
            cx, cy, cz = oax, oay, oaz
        else:
            cx, cy, cz = -bx, -by, -bz
        sb = dx * cx + dy * cy + dz * cz
        sc = cx * cx + cy * cy + cz * cz - r * r
        sh = sb * sb - sc
        if sh > 0.0:
            t = -sb - math.sqrt(sh)
            if t > 0.0:
                return t
    return -1.0


@numba.njit(cache=True, inline="always")
def _pixel_hit(u, v, fx, fy, cx, cy, ax, ay, az, bx, by, bz, r):
    """``(t, dx, dy, dz)``: pixel ``(u, v)``'s unit ray from the camera and where it meets the
    capsule ``a``-``b`` of radius ``r`` (``t`` metres along it; -1 where it does not)."""
    rx = (u - cx) / fx
    ry = (v - cy) / fy
    inv = 1.0 / math.sqrt(rx * rx + ry * ry + 1.0)
    dx, dy, dz = rx * inv, ry * inv, inv
    return _ray_capsule(dx, dy, dz, ax, ay, az, bx, by, bz, r), dx, dy, dz


@numba.njit(cache=True, parallel=True)
def render_into(starts, ends, radii, boxes, fx, fy, cx, cy, depth, segment, normals):
    """Ray-cast capsules into ``depth`` (H, W) metres (0 = no hit), ``segment`` (H, W) int
    (-1 = none) and ``normals`` (H, W, 3); ``boxes`` (S, 4) are pixel bounds
    ``(u0, u1, v0, v1)`` inclusive, one per capsule (empty when ``u0 > u1``)."""
    H, W = depth.shape
    S = starts.shape[0]
    for v in numba.prange(H):
        for u in range(W):
            depth[v, u] = 0.0
            segment[v, u] = -1
        for s in range(S):
            if v < boxes[s, 2] or v > boxes[s, 3]:
                continue
            ax, ay, az = starts[s, 0], starts[s, 1], starts[s, 2]
            bx, by, bz = ends[s, 0], ends[s, 1], ends[s, 2]
            r = radii[s]
            for u in range(boxes[s, 0], boxes[s, 1] + 1):
                t, dx, dy, dz = _pixel_hit(u, v, fx, fy, cx, cy, ax, ay, az, bx, by, bz, r)
                if t <= 0.0:
                    continue
                z = t * dz
                if depth[v, u] == 0.0 or z < depth[v, u]:
                    depth[v, u] = z
                    segment[v, u] = s
                    # normal: from the closest axis point to the hit
                    px, py, pz = t * dx, t * dy, t * dz
                    ex, ey, ez = bx - ax, by - ay, bz - az
                    L2 = ex * ex + ey * ey + ez * ez
                    k = 0.0
                    if L2 > 0.0:
                        k = min(max(((px - ax) * ex + (py - ay) * ey + (pz - az) * ez) / L2, 0.0), 1.0)
                    normals[v, u, 0] = (px - ax - k * ex) / r
                    normals[v, u, 1] = (py - ay - k * ey) / r
                    normals[v, u, 2] = (pz - az - k * ez) / r


@numba.njit(cache=True, inline="always")
def in_front(az, bz, r):
    """Whether a capsule whose axis ends lie at depths ``az``, ``bz`` (m) with radius ``r`` lies
    wholly in front of the camera. Its image is then convex (the rays that meet a convex solid
    the camera is outside of form a convex cone), so the pixels of an image row that its rays
    hit are one run: a row's scan may stop at the first miss after a hit, with the same image."""
    return min(az, bz) - r > 1e-6


@numba.njit(cache=True, nogil=True)
def render_depth_into(starts, ends, radii, boxes, fx, fy, cx, cy, depth, segment):
    """:func:`render_into` without the normals, on one thread and without Python's lock: the fit
    monitor's coarse render (a few thousand rays, where a parallel launch costs more than it
    saves, beside the segmentation of the next frame on the other thread)."""
    H, W = depth.shape
    depth[:] = 0.0
    segment[:] = -1
    for s in range(starts.shape[0]):
        ax, ay, az = starts[s, 0], starts[s, 1], starts[s, 2]
        bx, by, bz = ends[s, 0], ends[s, 1], ends[s, 2]
        r = radii[s]
        convex = in_front(az, bz, r)
        for v in range(max(boxes[s, 2], 0), min(boxes[s, 3], H - 1) + 1):
            entered = False
            for u in range(max(boxes[s, 0], 0), min(boxes[s, 1], W - 1) + 1):
                t, _, _, dz = _pixel_hit(u, v, fx, fy, cx, cy, ax, ay, az, bx, by, bz, r)
                if t <= 0.0:
                    if entered and convex:
                        break  # (the row has left the capsule's image: see in_front)
                    continue
                entered = True
                z = t * dz
                if depth[v, u] == 0.0 or z < depth[v, u]:
                    depth[v, u] = z
                    segment[v, u] = s


@numba.njit(cache=True, nogil=True)
def capsule_box(starts, ends, radii, s, fx, fy, cx, cy, w, h):
    """The conservative pixel bounding box of capsule ``s`` of ``starts, ends`` (S, 3),
    ``radii`` (S,) on a ``w`` x ``h`` image with intrinsics ``fx, fy, cx, cy``:
    ``(u0, u1, v0, v1)``, inclusive and clipped (empty: ``u0 > u1``).

    ``x / z`` over an axis-aligned box in front of the camera is extreme at its corners, so the
    projections of the 8 corners of the capsule's box bound its image. A capsule reaching
    behind the camera gets the whole image; one entirely behind it, an empty box.
    """
    r = radii[s]
    lo = np.empty(3)
    hi = np.empty(3)
    for a in range(3):
        lo[a] = min(starts[s, a], ends[s, a]) - r
        hi[a] = max(starts[s, a], ends[s, a]) + r
    if hi[2] <= 1e-6:
        return 1, 0, 1, 0
    if lo[2] <= 1e-6:
        return 0, w - 1, 0, h - 1
    umin = vmin = np.inf
    umax = vmax = -np.inf
    for x in (lo[0], hi[0]):
        for y in (lo[1], hi[1]):
            for z in (lo[2], hi[2]):
                u, v = fx * x / z + cx, fy * y / z + cy
                umin, umax, vmin, vmax = min(umin, u), max(umax, u), min(vmin, v), max(vmax, v)
    u0 = min(max(int(np.floor(umin)), 0), w - 1)
    u1 = min(max(int(np.ceil(umax)), 0), w - 1)
    v0 = min(max(int(np.floor(vmin)), 0), h - 1)
    v1 = min(max(int(np.ceil(vmax)), 0), h - 1)
    return u0, u1, v0, v1


@numba.njit(cache=True, nogil=True)
def _capsule_boxes_into(starts, ends, radii, fx, fy, cx, cy, w, h, boxes):
    for s in range(len(radii)):
        u0, u1, v0, v1 = capsule_box(starts, ends, radii, s, fx, fy, cx, cy, w, h)
        boxes[s, 0], boxes[s, 1], boxes[s, 2], boxes[s, 3] = u0, u1, v0, v1


def capsule_boxes(camera: CameraIntrinsics, starts: np.ndarray, ends: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """:func:`capsule_box` of every capsule (S, 3), (S, 3), (S,): (S, 4) int64 ``(u0, u1, v0,
    v1)`` on ``camera``'s image (one compiled call: the monitor renders every fit it judges)."""
    starts, ends, radii = (np.ascontiguousarray(x, dtype=np.float64) for x in (starts, ends, radii))
    boxes = np.empty((len(radii), 4), dtype=np.int64)
    _capsule_boxes_into(starts, ends, radii, float(camera.fx), float(camera.fy), float(camera.cx), float(camera.cy),
                        int(camera.width), int(camera.height), boxes)  # fmt: skip
    return boxes


class DepthFrame(NamedTuple):
    """A rendered frame: ``depth_m`` (H, W) metres (0 = none), ``segment`` (H, W) int (-1 =
    none), ``normals`` (H, W, 3) camera-frame unit normals (undefined where segment is -1)."""

    depth_m: np.ndarray
    segment: np.ndarray
    normals: np.ndarray


def render_capsules(camera: CameraIntrinsics, starts: np.ndarray, ends: np.ndarray, radii: np.ndarray) -> DepthFrame:
    """Noiseless depth, segment ids and normals of capsules (S, 3), (S, 3), (S,) in the camera frame."""
    starts = np.ascontiguousarray(starts, dtype=np.float64)
    ends = np.ascontiguousarray(ends, dtype=np.float64)
    radii = np.ascontiguousarray(radii, dtype=np.float64)
    depth = np.empty((camera.height, camera.width))
    segment = np.empty((camera.height, camera.width), dtype=np.int16)
    normals = np.zeros((camera.height, camera.width, 3))
    boxes = capsule_boxes(camera, starts, ends, radii)
    render_into(starts, ends, radii, boxes, camera.fx, camera.fy, camera.cx, camera.cy, depth, segment, normals)
    return DepthFrame(depth, segment, normals)


def render_hand(model: HandModel, theta: np.ndarray, camera: CameraIntrinsics) -> DepthFrame:
    """Noiseless :class:`DepthFrame` of the hand at ``theta`` (26,)."""
    return render_capsules(camera, *capsules(model, theta))


@dataclass(frozen=True)
class SensorNoise:
    """A structured-light / time-of-flight style noise model (all effects optional).

    Attributes
    ----------
    axial_sigma_m_at_1m : float
        Standard deviation of the depth error at 1 m; it grows with the square of the depth,
        as for triangulating sensors (Khoshelham & Elberink, Sensors 2012: about 1.5 mm at 1 m
        for the Kinect; short-range RealSense cameras are of the same order).
    axial_sigma_floor_m : float
        Depth-independent part of the standard deviation (time-of-flight-like sensors).
    edge_dropout : float
        Probability that a pixel on a depth discontinuity (silhouette edge) has no measurement:
        the projector's pattern or the ToF pixel straddles two surfaces there.
    edge_jump_m : float
        Depth difference to a 4-neighbour that makes a pixel an edge pixel (a missing neighbour
        counts as a jump).
    grazing_deg : float
        Pixels whose surface is seen more obliquely than this (angle between the normal and
        the viewing ray) return nothing, as real sensors lose the reflected pattern there.
    dropout : float
        Probability of a missing measurement anywhere on the hand.
    quantise : bool
        Round to the camera's depth unit (the integer output of a real sensor).
    """

    axial_sigma_m_at_1m: float = 0.0015
    axial_sigma_floor_m: float = 0.0
    edge_dropout: float = 0.5
    edge_jump_m: float = 0.01
    grazing_deg: float = 80.0
    dropout: float = 0.01
    quantise: bool = True

    @classmethod
    def none(cls) -> SensorNoise:
        """No noise at all (exact depth, no missing pixels, no quantisation)."""
        return cls(0.0, 0.0, 0.0, 0.01, 90.0, 0.0, False)

    def apply(self, frame: DepthFrame, camera: CameraIntrinsics, rng: np.random.Generator) -> np.ndarray:
        """Noisy metric depth (H, W) of a noiseless frame (0 = no measurement)."""
        depth = frame.depth_m.copy()
        valid = depth > 0
        if self.grazing_deg < 90.0:
            rays = camera.rays()
            rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
            cos = -np.einsum("hwi,hwi->hw", rays, frame.normals)
            valid &= cos > math.cos(math.radians(self.grazing_deg))
        if self.edge_dropout > 0.0:
            edge = _edges(frame.depth_m, self.edge_jump_m) & valid
            valid &= ~(edge & (rng.random(depth.shape) < self.edge_dropout))
        if self.dropout > 0.0:
            valid &= rng.random(depth.shape) >= self.dropout
        sigma = self.axial_sigma_floor_m + self.axial_sigma_m_at_1m * depth**2
        if np.any(sigma > 0):
            depth = depth + rng.normal(size=depth.shape) * sigma
        depth[~valid] = 0.0
        if self.quantise:
            depth = camera.to_metres(camera.to_raw(depth))
        return depth


def _edges(depth: np.ndarray, jump_m: float) -> np.ndarray:
    """Pixels with a 4-neighbour (or a missing one) more than ``jump_m`` away in depth."""
    padded = np.pad(depth, 1, constant_values=0.0)
    centre = padded[1:-1, 1:-1]
    edge = np.zeros(depth.shape, dtype=bool)
    for dv, du in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        other = padded[1 + dv : 1 + dv + depth.shape[0], 1 + du : 1 + du + depth.shape[1]]
        edge |= (other == 0) | (np.abs(other - centre) > jump_m)
    return edge & (depth > 0)
