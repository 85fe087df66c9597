"""The fit monitor: evidence from the model's side that a fit is wrong.

The data-to-model distance (the constraint error) cannot see a wrong pose that explains the
points it was given: a hand turned 40 degrees about its long axis, or with its back where the
palm was, lies close to the palm's points. The model's side can: render the fitted hand (the
ray caster of :mod:`handik.synthetic.render`) on a coarse grid of the image's pixels and
compare it with what the camera measured there.

- **free space**: the share of the model's pixels where the camera saw through the model: it
  measured nothing there, or something more than ``free_space_m`` behind the model's surface.
  (Something in front of the model is an occluder, no evidence.)
- **unexplained**: the share of the segmented hand's pixels the model does not cover (its
  silhouette grown by one grid cell).
- **overlap**: the intersection over union of the two silhouettes (reported, not judged).
- **inside the held object**: where the segmentation found an object held in the hand (a
  sphere or a cylinder fitted to its surface, :mod:`handik.preprocess.held`), how deep the
  model's capsules reach into its solid. A finger hidden behind the object leaves no trace in
  the image, but a hand that holds an object does not pass through it: a finger fitted
  straight through the object where the real one curls round it is wrong.

A fit passes when both shares are at most ``max_free_space`` and ``max_unexplained`` and the
model reaches at most ``max_inside_m`` into a held object; the
thresholds are calibrated on synthetic sequences with ground truth (``benchmarks/monitor.py``,
``docs/recovery.md``). The grid has a cell every ``width / 160`` pixels (2 at 320x240, 4 at
640x480): about 19 200 rays whatever the camera, a fraction of a millisecond.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numba
import numpy as np

from handik.hand.kinematics import capsules
from handik.hand.model import HandModel
from handik.preprocess.held import Primitive
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import capsule_boxes, render_depth_into

# The forearm stub is not judged for free space: the segmentation cuts the forearm away, and its
# direction relative to the palm (the wrist's flexion) is not modelled, so it lies anywhere
# beside the real forearm (on the SR305 frames, where the camera saw the wall behind: a quarter
# of the model). It still explains the hand pixels it covers (the wrist the segmentation keeps).
UNJUDGED_SEGMENTS = ("forearm",)


@dataclass(frozen=True)
class MonitorConfig:
    """Settings of :class:`FitMonitor` (shares are fractions 0-1, lengths metres).

    ``grid_px``: a cell every this many pixels (0: ``max(1, round(width / 160))``).
    ``edge_cells``: the model's silhouette is shrunk by this many cells before the free space
    is counted (its edge is where a right fit of a hand of another size meets free space).
    ``behind_hand``: also count model cells where the segmented hand's own surface lies more
    than ``free_space_m`` in front of the model (the model sunk into the hand; another object
    in front is an occluder, no evidence).
    ``search_free_space``: a fit that passes with more than this share in free space is
    doubtful: the tracker searches for a better one (it keeps its own if none scores lower).
    ``seen_cells``: a model cell is seen through only where no cell within this many cells of
    it measured a surface up to ``free_space_m`` behind the model (0, the default: its own
    pixel alone). A missing pixel is weak evidence of empty space: sensors lose pixels at
    silhouette edges and at grazing angles (a curled finger seen from the side), and with one
    pixel per cell a right fit of the ``natural`` scenario's curled hands had 12-15 % of its
    model "in free space", every one of those cells a dropout beside measured surface. With 1
    the thresholds are 0.025 / 0.015 (``MonitorConfig.nearest_measured_defaults``,
    docs/recovery.md); not the default yet: fewer searches then, and the re-acquisition
    benchmark fell from 19 to 15 of 20 cases.
    ``max_inside_m``: a fit whose capsules reach more than this into the held object fails (0:
    not judged). A right fit's fingers lie on the object's surface, but the fitted primitive
    is only near the real one (a mug, a short fat cylinder, fitted as a ball 1.2 cm too large
    puts a right fit 10-20 mm inside it). 20 mm is the smallest of 5-30 mm that adds at most
    2 % false alarms on the grasp scenes (``python benchmarks/monitor.py``, docs/recovery.md;
    15 mm until the mug's handle was left out of the hand: the handle's false alarms from free
    space hid most of the ones from inside the object).
    """

    max_free_space: float = 0.12
    search_free_space: float = 0.08
    max_unexplained: float = 0.2
    free_space_m: float = 0.02
    grid_px: int = 0
    edge_cells: int = 1
    behind_hand: bool = True
    seen_cells: int = 0
    max_inside_m: float = 0.02

    @classmethod
    def nearest_measured_defaults(cls) -> MonitorConfig:
        """``seen_cells = 1`` with its thresholds, calibrated as the default's were
        (``python benchmarks/monitor.py --seen 1``: free space > 0.025; held out: recall 95.9 %,
        false alarms 0.7 %), the search from 0.015."""
        return cls(max_free_space=0.025, search_free_space=0.015, seen_cells=1)


@dataclass(frozen=True)
class FitCheck:
    """The monitor's verdict on one fit: the shares in free space and unexplained, the
    silhouettes' ``overlap`` (IoU), the model's and the hand's pixels on the grid, ``passed``
    and, where it did not, ``reason``; ``doubtful``: failed, or passed close to the threshold
    (worth a search); ``inside_m``: how deep (m) the model reaches into the object held in
    the hand (0 where it does not, or none was found)."""

    free_space: float
    unexplained: float
    overlap: float
    model_cells: int
    hand_cells: int
    passed: bool
    reason: str = ""
    doubtful: bool = False
    inside_m: float = 0.0
    inside_share: float = 0.0

    @property
    def score(self) -> float:
        """Lower is better: the two shares added (how hypotheses of one frame are compared) and
        ``inside_share``, the depth inside a held object as a share (``MonitorConfig``'s
        ``max_inside_m`` counts as much as ``max_free_space`` of the model in free space)."""
        return self.free_space + self.unexplained + self.inside_share


class FitMonitor:
    """Checks fits against the depth image they were fitted to, for one camera."""

    def __init__(self, camera: CameraIntrinsics, config: MonitorConfig | None = None) -> None:
        self.config = cfg = config or MonitorConfig()
        self.camera = camera
        step = cfg.grid_px or max(1, round(camera.width / 160))
        self.step, self.offset = step, step // 2
        # the grid's camera: cell (i, j) is pixel (i * step + offset, j * step + offset) exactly
        self.grid = camera.grid(step, self.offset)
        shape = (self.grid.height, self.grid.width)
        self._depth = np.zeros(shape)
        self._segment = np.full(shape, -1, dtype=np.int64)

    def on_grid(self, image: np.ndarray) -> np.ndarray:
        """An image (H, W) of the camera sampled at the grid's cells (h, w)."""
        return image[self.offset :: self.step, self.offset :: self.step]

    def render(self, model: HandModel, theta: np.ndarray) -> np.ndarray:
        """The model's depth (h, w) on the grid (m; 0 where it is not); the capsule seen at each
        cell (-1 where none) stays in ``self._segment`` for :meth:`check`."""
        self._render(_posed(model, theta))
        return self._depth.copy()

    def _render(self, posed) -> None:
        """:meth:`render` of the posed capsules ``(starts, ends, radii)`` (:func:`_posed`) into
        ``self._depth`` and ``self._segment``, without the copy."""
        starts, ends, radii = posed
        g = self.grid
        render_depth_into(starts, ends, radii, capsule_boxes(g, starts, ends, radii), g.fx, g.fy, g.cx, g.cy,
                          self._depth, self._segment)  # fmt: skip

    def check(
        self, model: HandModel, theta: np.ndarray, depth_m: np.ndarray, hand_mask: np.ndarray,
        held: Primitive | None = None,
    ) -> FitCheck:  # fmt: skip
        """The verdict on the fit ``theta`` (26,) of ``model`` to the metric ``depth_m`` (H, W)
        (0 where nothing was measured) whose hand pixels are ``hand_mask`` (H, W) bool; ``held``:
        the object held in the hand (:attr:`handik.preprocess.segment.Segmentation.held_object`)."""
        cfg = self.config
        posed = _posed(model, theta)  # (rendered, and measured against the held object)
        inside = inside_held(model, theta, held, posed=posed) if held is not None and cfg.max_inside_m > 0 else 0.0
        self._render(posed)
        judged = _judged(model.segment_names)
        counts = _judge(self._depth, self._segment, judged, self.on_grid(depth_m), self.on_grid(hand_mask),
                        cfg.edge_cells, cfg.free_space_m, cfg.behind_hand, cfg.seen_cells)  # fmt: skip
        n_model, n_hand, n_core, n_seen_through, n_unexplained, n_both, n_union = counts
        free = n_seen_through / n_core if n_core else 1.0
        unexplained = n_unexplained / max(n_hand, 1)
        overlap = n_both / n_union if n_union else 0.0
        reasons = []
        if free > cfg.max_free_space:
            reasons.append(f"{free:.0%} of the model in free space")
        if unexplained > cfg.max_unexplained:
            reasons.append(f"{unexplained:.0%} of the hand unexplained")
        if cfg.max_inside_m > 0 and inside > cfg.max_inside_m:
            reasons.append(f"the model {inside * 1e3:.0f} mm inside the held {held.kind}")
        doubtful = bool(reasons) or free > cfg.search_free_space
        share = cfg.max_free_space * inside / cfg.max_inside_m if cfg.max_inside_m > 0 else 0.0
        return FitCheck(free, unexplained, overlap, n_model, n_hand, not reasons, "; ".join(reasons), doubtful,
                        inside, share)  # fmt: skip


def _posed(model: HandModel, theta: np.ndarray):
    """The capsules ``(starts (S, 3), ends (S, 3), radii (S,))`` of the hand at ``theta`` (26,),
    contiguous float64 (camera frame, m)."""
    posed = capsules(model, np.asarray(theta, dtype=np.float64))
    return tuple(np.ascontiguousarray(x, dtype=np.float64) for x in posed)


def inside_held(model: HandModel, theta: np.ndarray, held: Primitive, samples: int = 9, posed=None) -> float:
    """How deep (m) the hand at ``theta`` (26,) reaches into the solid of the ``held`` object
    (flat-ended, :meth:`~handik.preprocess.held.Primitive.flat_distance`): the largest overlap of
    a judged capsule (the forearm stub is not) with it, over ``samples`` spheres along each
    capsule's axis; 0 where none overlaps. ``posed``: the hand's capsules at ``theta``
    (:func:`_posed`), where the caller has them."""
    starts, ends, radii = posed if posed is not None else _posed(model, theta)
    judged = _judged(model.segment_names)
    t = np.linspace(0.0, 1.0, samples)[None, :, None]
    centres = starts[judged, None, :] + t * (ends[judged, None, :] - starts[judged, None, :])
    depth = radii[judged, None] - held.flat_distance(centres.reshape(-1, 3)).reshape(-1, samples)
    return max(float(depth.max()), 0.0)


@functools.cache
def _judged(segment_names: tuple[str, ...]) -> np.ndarray:
    """(S,) bool: which capsules the free-space share judges (not :data:`UNJUDGED_SEGMENTS`)."""
    return np.array([name not in UNJUDGED_SEGMENTS for name in segment_names])


@numba.njit(cache=True, nogil=True)
def nearest_measured(observed, v, u, cells):
    """The smallest positive value of ``observed`` (h, w) within ``cells`` cells (a square) of
    ``(v, u)``: the nearest depth measured around a cell (m), 0 where there is none."""
    h, w = observed.shape
    best = np.inf
    for a in range(max(v - cells, 0), min(v + cells + 1, h)):
        for b in range(max(u - cells, 0), min(u + cells + 1, w)):
            z = observed[a, b]
            if 0.0 < z < best:
                best = z
    return best if best < np.inf else 0.0


@numba.njit(cache=True, nogil=True)
def _judge(rendered, segments, judged, observed, hand, edge_cells, free_space_m, behind_hand, seen_cells):
    """The counts of :meth:`FitMonitor.check` on the grid (h, w), in one pass over the box of
    the model and the hand and without Python's lock (the tracker may segment the next frame on
    another thread meanwhile): ``(model cells, hand cells, judged core cells, of them seen
    through, hand cells unexplained, cells of both, cells of either)``. The core is the judged
    model cells shrunk ``edge_cells`` times (3 x 3; the image's edge does not shrink it); a core
    cell is seen through where the nearest depth measured within ``seen_cells`` of it
    (:func:`nearest_measured`) is none or more than ``free_space_m`` behind the model, or
    (``behind_hand``) its own ``observed`` hand pixel lies that much in front; a hand cell is
    explained where a model cell lies within its 3 x 3 neighbourhood."""
    h, w = rendered.shape
    v0, v1, u0, u1 = h, -1, w, -1
    for v in range(h):
        for u in range(w):
            if rendered[v, u] > 0.0 or hand[v, u]:
                v0, v1, u0, u1 = min(v0, v), max(v1, v), min(u0, u), max(u1, u)
    if v1 < 0:
        return 0, 0, 0, 0, 0, 0, 0
    v0, u0 = max(v0 - 1 - edge_cells, 0), max(u0 - 1 - edge_cells, 0)
    v1, u1 = min(v1 + 2 + edge_cells, h), min(u1 + 2 + edge_cells, w)
    core = np.zeros((v1 - v0, u1 - u0), dtype=np.bool_)
    for v in range(v0, v1):
        for u in range(u0, u1):
            core[v - v0, u - u0] = rendered[v, u] > 0.0 and judged[segments[v, u]]
    shrunk = core.copy()
    for _ in range(edge_cells):
        for v in range(v1 - v0):
            for u in range(u1 - u0):
                keep = core[v, u]
                for dv in range(-1, 2):
                    for du in range(-1, 2):
                        a, b = v + dv, u + du
                        # (beyond the box lies only the image's edge: the box has a margin)
                        if keep and 0 <= a < v1 - v0 and 0 <= b < u1 - u0 and not core[a, b]:
                            keep = False
                shrunk[v, u] = keep
        core[:] = shrunk
    n_model = n_hand = n_core = n_through = n_unexplained = n_both = n_union = 0
    for v in range(v0, v1):
        for u in range(u0, u1):
            z = rendered[v, u]
            inside = z > 0.0
            seen = observed[v, u]
            own = hand[v, u]
            n_model += inside
            n_hand += own
            n_both += inside and own
            n_union += inside or own
            if core[v - v0, u - u0]:
                n_core += 1
                near = nearest_measured(observed, v, u, seen_cells)
                if near <= 0.0 or near > z + free_space_m or (behind_hand and own and seen < z - free_space_m):
                    n_through += 1
            if own and not inside:
                covered = False
                for a in range(max(v - 1, 0), min(v + 2, h)):
                    for b in range(max(u - 1, 0), min(u + 2, w)):
                        covered = covered or rendered[a, b] > 0.0
                n_unexplained += not covered
    return n_model, n_hand, n_core, n_through, n_unexplained, n_both, n_union


def inconsistent_keypoints(
    points: np.ndarray, depth_m: np.ndarray, camera: CameraIntrinsics, behind_m: float = 0.02, radius_px: int = 3
) -> np.ndarray:
    """Which keypoints (n, 3) (camera frame, m) lie in space the camera saw as empty: within
    ``radius_px`` pixels of the keypoint's projection it measured nothing, or only surfaces
    more than ``behind_m`` behind it. (n,) bool; outside the image counts as consistent (no
    evidence)."""
    uv = camera.project(np.asarray(points, dtype=np.float64))
    out = np.zeros(len(points), dtype=bool)
    H, W = depth_m.shape
    for k, ((u, v), z) in enumerate(zip(uv, points[:, 2], strict=True)):
        if not (np.isfinite(u) and np.isfinite(v)) or z <= 0:
            continue
        u, v = round(float(u)), round(float(v))
        if not (0 <= u < W and 0 <= v < H):
            continue
        window = depth_m[max(v - radius_px, 0) : v + radius_px + 1, max(u - radius_px, 0) : u + radius_px + 1]
        seen = window[window > 0]
        out[k] = len(seen) == 0 or bool(np.all(seen > z + behind_m))
    return out
