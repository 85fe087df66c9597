"""How much of each part of the hand a frame saw, and whether the fit monitor trusts it.

Per *part* of the hand, :data:`handik.hand.layout.PARTS` (the palm and the five digits, not the 16 segments: a
user asks whether the index finger was seen, and a phalanx gets a handful of a frame's 256
points, too few for a share that means anything):

- ``points``: the share of the frame's target points the part explains (the nearest capsule
  of the fitted model is one of the part's, within ``explained_m``); the shares of a frame add
  up to at most 1 (the forearm stub and unexplained points take the rest);
- ``visible``: the share of the part's own silhouette (the part ray-cast alone) that the
  camera sees of the fitted hand (the nearest surface along the ray is the part's): low for a
  finger curled behind the palm or hidden by another;
- ``confirmed``: the share of the part's visible cells where the depth image agrees with the
  model (the monitor's free-space test: the camera did not see through it), on the core of
  the visible cells where it has one (the monitor's one-cell shrink, as its edge meets free
  space in a right fit of a hand of another size); NaN where the part is not visible;
- ``trusted``: visible (at least :data:`MIN_VISIBLE`) and confirmed (at least ``1 -
  max_free_space``, the monitor's threshold for the whole hand).

Per keypoint (:data:`handik.hand.layout.KEYPOINT_NAMES`): ``visible`` where the fitted model's
nearest surface at the keypoint's grid cell is no more than its part's largest radius (the
palm's with the forearm stub's; + :data:`KEYPOINT_SLACK_M`) in front of it (nothing else of the hand hides it), and
``trusted`` where it is visible and its part is trusted.

Everything is counted on the fit monitor's grid (:class:`handik.tracker.monitor.FitMonitor`).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba
import numpy as np

from handik.geometry.capsules import closest_points_blocked
from handik.hand.keypoints import keypoints_of_capsules
from handik.hand.kinematics import capsules, forward_kinematics
from handik.hand.layout import FINGERS, KEYPOINT_NAMES, PARTS
from handik.hand.model import HandModel
from handik.synthetic.render import _pixel_hit, capsule_box, in_front
from handik.tracker.monitor import UNJUDGED_SEGMENTS, FitMonitor, nearest_measured

# a part less visible than this is not trusted: its distal joints were not seen (a curled finger
# seen from the back of the hand shows 23-24% of itself, its knuckle)
MIN_VISIBLE = 0.3
KEYPOINT_SLACK_M = 0.005


@dataclass(frozen=True)
class Visibility:
    """Per part (:data:`PARTS`) and per keypoint, see the module docstring.

    Attributes
    ----------
    points, visible, confirmed : ndarray, shape (6,)
        Shares 0-1 (``confirmed`` NaN where the part is not visible).
    trusted : ndarray of bool, shape (6,)
    keypoints_visible, keypoints_trusted : ndarray of bool, shape (21,)
    """

    points: np.ndarray
    visible: np.ndarray
    confirmed: np.ndarray
    trusted: np.ndarray
    keypoints_visible: np.ndarray
    keypoints_trusted: np.ndarray

    @classmethod
    def none(cls) -> Visibility:
        """A frame without a fit: nothing seen, nothing trusted."""
        n, k = len(PARTS), len(KEYPOINT_NAMES)
        return cls(np.zeros(n), np.zeros(n), np.full(n, np.nan), np.zeros(n, bool), np.zeros(k, bool),
                   np.zeros(k, bool))  # fmt: skip

    def as_dict(self) -> dict:
        """``{part: {"points", "visible", "trusted"}}`` (JSON-ready; the UDP message's)."""
        return {p: {"points": float(self.points[i]), "visible": float(self.visible[i]),
                    "trusted": bool(self.trusted[i])} for i, p in enumerate(PARTS)}  # fmt: skip


@functools.cache
def segment_parts(segment_names: tuple[str, ...], segment_joints: tuple[int, ...], joint_names: tuple[str, ...]):
    """(S,) int64: the part (index into :data:`PARTS`) of each capsule, -1 for the unjudged ones
    (the forearm stub): a digit's capsules hang on its joints, the palm's on the wrist."""
    out = np.empty(len(segment_names), dtype=np.int64)
    for s, (name, joint) in enumerate(zip(segment_names, segment_joints, strict=True)):
        digit = joint_names[joint].split("_")[0]
        out[s] = -1 if name in UNJUDGED_SEGMENTS else PARTS.index(digit) if digit in FINGERS else 0
    return out


def _parts_of(model: HandModel) -> np.ndarray:
    return segment_parts(model.segment_names, tuple(int(j) for j in model.segment_joints), model.joint_names)


def keypoint_parts() -> np.ndarray:
    """(21,) int64: the part of each keypoint (the wrist's is the palm)."""
    return np.array([PARTS.index(n.split("_")[0]) if n != "wrist" else 0 for n in KEYPOINT_NAMES], dtype=np.int64)


KEYPOINT_PARTS = keypoint_parts()


def visibility(
    monitor: FitMonitor,
    model: HandModel,
    theta: np.ndarray,
    depth_m: np.ndarray,
    hand_mask: np.ndarray,
    points: np.ndarray,
    explained_m: float,
) -> Visibility:
    """The :class:`Visibility` of the fit ``theta`` (26,) of ``model`` to a frame: its metric
    ``depth_m`` (H, W), its hand pixels ``hand_mask`` (H, W) bool (the segmentation's) and its
    target points (k, 3) (m); a point within ``explained_m`` (m) of the model is explained."""
    parts = _parts_of(model)
    theta = np.asarray(theta, dtype=np.float64)
    frames = forward_kinematics(model, theta)
    starts, ends, radii = (np.ascontiguousarray(x, dtype=np.float64) for x in capsules(model, theta, frames))
    n = len(PARTS)
    share = _explained_shares(starts, ends, radii, parts, points, explained_m)
    g, cfg = monitor.grid, monitor.config
    rendered, nearest = monitor._depth, monitor._segment  # (rendered into the monitor's grid)
    counts = np.zeros((4, n), dtype=np.int64)
    _part_counts(starts, ends, radii, g.fx, g.fy, g.cx, g.cy, parts, rendered, nearest, monitor.on_grid(depth_m),
                 monitor.on_grid(hand_mask), cfg.free_space_m, cfg.behind_hand, cfg.seen_cells,
                 np.zeros(monitor._depth.shape, dtype=np.int64), counts)  # fmt: skip
    visible, confirmed, trusted = np.empty(n), np.empty(n), np.empty(n, dtype=np.bool_)
    _part_shares(counts, MIN_VISIBLE, 1.0 - cfg.max_free_space, visible, confirmed, trusted)
    kp = keypoints_of_capsules(model, frames, starts, ends, radii)
    kp_visible = np.empty(len(KEYPOINT_NAMES), dtype=np.bool_)
    _keypoints_visible(kp, KEYPOINT_PARTS, parts, radii, rendered, g.fx, g.fy, g.cx, g.cy, KEYPOINT_SLACK_M,
                       kp_visible)  # fmt: skip
    return Visibility(share, visible, confirmed, trusted, kp_visible, kp_visible & trusted[KEYPOINT_PARTS])


def part_point_shares(model: HandModel, theta: np.ndarray, points: np.ndarray, explained_m: float) -> np.ndarray:
    """:attr:`Visibility.points` alone: (6,) the share of the target ``points`` (k, 3) (m) each
    part of the fit ``theta`` (26,) explains (its capsule the nearest, within ``explained_m``)."""
    theta = np.asarray(theta, dtype=np.float64)
    starts, ends, radii = (np.ascontiguousarray(x, dtype=np.float64) for x in capsules(model, theta))
    return _explained_shares(starts, ends, radii, _parts_of(model), points, explained_m)


def _explained_shares(starts, ends, radii, parts, points, explained_m) -> np.ndarray:
    """(6,) the share of ``points`` (k, 3) whose nearest capsule (``starts``, ``ends`` (S, 3),
    ``radii`` (S,), m) is within ``explained_m`` and one of each part's (``parts`` (S,))."""
    n = len(PARTS)
    if not len(points):
        return np.zeros(n)
    k = len(points)
    segment, distance, surface = np.empty(k, dtype=np.int64), np.empty(k), np.empty((k, 3))
    # one thread, no parallel launch: this runs beside the segmentation of the next frame
    closest_points_blocked(np.ascontiguousarray(points, dtype=np.float64), starts, ends, radii, segment, surface,
                           distance, surface.copy(), surface, -2.0, 1)  # fmt: skip
    near = (np.abs(distance) <= explained_m) & (parts[segment] >= 0)
    return np.bincount(parts[segment[near]], minlength=n)[:n] / k


@numba.njit(cache=True, nogil=True)
def _part_shares(counts, min_visible, min_confirmed, visible, confirmed, trusted):
    """From :func:`_part_counts`' ``counts`` (4, n): each part's ``visible`` share (seen of its
    own cells, clipped to 0-1; 0 where it covers none), ``confirmed`` share of its core (NaN
    where it has no core or is not seen) and ``trusted`` (visible at least ``min_visible`` and
    confirmed at least ``min_confirmed``; a NaN share is not), into the (n,) outputs. Compiled:
    six parts, where NumPy's calls cost more than the arithmetic."""
    for p in range(counts.shape[1]):
        alone, seen, core, confirmed_core = counts[0, p], counts[1, p], counts[2, p], counts[3, p]
        visible[p] = min(max(seen / alone, 0.0), 1.0) if alone > 0 else 0.0
        confirmed[p] = confirmed_core / core if core > 0 and seen > 0 else np.nan
        trusted[p] = visible[p] >= min_visible and (seen > 0 and core > 0 and confirmed[p] >= min_confirmed)


@numba.njit(cache=True, nogil=True)
def _keypoints_visible(kp, kp_parts, parts, radii, rendered, fx, fy, cx, cy, slack, out):
    """``out`` (21,) bool: at each keypoint's (``kp`` (21, 3), m) grid cell (the grid camera
    ``fx, fy, cx, cy``) the rendered model (``rendered`` (h, w), m, 0 = none) is no more than
    its part's largest radius (``kp_parts`` (21,) and ``parts`` (S,) of the capsules'
    ``radii`` (S,); the unjudged forearm stub's counts as the palm's) + ``slack`` in front
    of it; a keypoint outside the grid (or behind the camera) is not visible."""
    reach = np.zeros(6)
    for s in range(parts.shape[0]):
        p = max(parts[s], 0)
        reach[p] = max(reach[p], radii[s])
    h, w = rendered.shape
    for k in range(kp.shape[0]):
        out[k] = False
        x, y, z = kp[k, 0], kp[k, 1], kp[k, 2]
        if not z > 0.0:
            continue
        u, v = np.rint(fx * x / z + cx), np.rint(fy * y / z + cy)
        if not (0 <= u < w and 0 <= v < h):
            continue
        front = rendered[int(v), int(u)]
        out[k] = front == 0.0 or front >= z - reach[kp_parts[k]] - slack


@numba.njit(cache=True, nogil=True)
def _part_counts(starts, ends, radii, fx, fy, cx, cy, parts, rendered, segments, observed, hand, free_space_m,
                 behind_hand, seen_cells, bits, counts):  # fmt: skip
    """Render the capsules into ``rendered`` (h, w) (m, 0 = none) and ``segments`` (h, w)
    (the nearest capsule, -1 = none), as :func:`handik.synthetic.render.render_depth_into`
    does (each capsule over its :func:`handik.synthetic.render.capsule_box`), and count per
    part on the grid: ``counts[0]`` the cells its capsules cover alone (each cell once),
    ``counts[1]`` the cells where it is
    the nearest surface, ``counts[2]`` those of them in the core (all 8 neighbours its too;
    where a part has no core, all of them count), ``counts[3]`` the core cells the depth image
    confirms (the monitor's free-space test passed, the nearest depth measured within
    ``seen_cells`` by :func:`handik.tracker.monitor.nearest_measured`). ``bits`` (h, w) int64
    zeros: scratch."""
    h, w = rendered.shape
    rendered[:] = 0.0
    segments[:] = -1
    for s in range(starts.shape[0]):
        p = parts[s]
        ax, ay, az = starts[s, 0], starts[s, 1], starts[s, 2]
        bx, by, bz = ends[s, 0], ends[s, 1], ends[s, 2]
        u0, u1, v0, v1 = capsule_box(starts, ends, radii, s, fx, fy, cx, cy, w, h)
        convex = in_front(az, bz, radii[s])
        for v in range(v0, v1 + 1):
            entered = False
            for u in range(u0, u1 + 1):
                t, _, _, dz = _pixel_hit(u, v, fx, fy, cx, cy, ax, ay, az, bx, by, bz, radii[s])
                if t <= 0.0:
                    if entered and convex:
                        break  # (past the capsule's image in this row: render.in_front)
                    continue
                entered = True
                z = t * dz
                if rendered[v, u] == 0.0 or z < rendered[v, u]:
                    rendered[v, u] = z
                    segments[v, u] = s
                if p >= 0 and not (bits[v, u] >> p) & 1:
                    bits[v, u] |= 1 << p
                    counts[0, p] += 1
    n = counts.shape[1]
    core_all = np.zeros(n, dtype=np.int64)
    core_ok = np.zeros(n, dtype=np.int64)
    edge_all = np.zeros(n, dtype=np.int64)
    edge_ok = np.zeros(n, dtype=np.int64)
    for v in range(h):
        for u in range(w):
            s = segments[v, u]
            if s < 0 or parts[s] < 0:
                continue
            p = parts[s]
            counts[1, p] += 1
            z = rendered[v, u]
            seen, near = observed[v, u], nearest_measured(observed, v, u, seen_cells)
            through = near <= 0.0 or near > z + free_space_m or (behind_hand and hand[v, u] and seen < z - free_space_m)
            inner = True
            for a in range(v - 1, v + 2):
                for b in range(u - 1, u + 2):
                    if 0 <= a < h and 0 <= b < w and (segments[a, b] < 0 or parts[segments[a, b]] != p):
                        inner = False
            if inner:
                core_all[p] += 1
                core_ok[p] += not through
            else:
                edge_all[p] += 1
                edge_ok[p] += not through
    for p in range(n):
        if core_all[p] > 0:
            counts[2, p], counts[3, p] = core_all[p], core_ok[p]
        else:
            counts[2, p], counts[3, p] = edge_all[p], edge_ok[p]
