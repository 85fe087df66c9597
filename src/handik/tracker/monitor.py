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

A fit passes when both shares are at most ``max_free_space`` and ``max_unexplained``; the
thresholds are calibrated on synthetic sequences with ground truth (``benchmarks/monitor.py``,
``docs/recovery.md``). The grid has a cell every ``width / 160`` pixels (2 at 320x240, 4 at
640x480): about 19 200 rays whatever the camera, a fraction of a millisecond.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handik.hand.kinematics import capsules
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import capsule_boxes, render_into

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
    """

    max_free_space: float = 0.12
    search_free_space: float = 0.08
    max_unexplained: float = 0.2
    free_space_m: float = 0.02
    grid_px: int = 0
    edge_cells: int = 1
    behind_hand: bool = True


@dataclass(frozen=True)
class FitCheck:
    """The monitor's verdict on one fit: the shares in free space and unexplained, the
    silhouettes' ``overlap`` (IoU), the model's and the hand's pixels on the grid, ``passed``
    and, where it did not, ``reason``; ``doubtful``: failed, or passed close to the threshold
    (worth a search)."""

    free_space: float
    unexplained: float
    overlap: float
    model_cells: int
    hand_cells: int
    passed: bool
    reason: str = ""
    doubtful: bool = False

    @property
    def score(self) -> float:
        """Lower is better: the two shares added (how hypotheses of one frame are compared)."""
        return self.free_space + self.unexplained


class FitMonitor:
    """Checks fits against the depth image they were fitted to, for one camera."""

    def __init__(self, camera: CameraIntrinsics, config: MonitorConfig | None = None) -> None:
        self.config = cfg = config or MonitorConfig()
        self.camera = camera
        step = cfg.grid_px or max(1, round(camera.width / 160))
        self.step, self.offset = step, step // 2
        # the grid's camera: cell (i, j) is pixel (i * step + offset, j * step + offset) exactly
        rows = len(range(self.offset, camera.height, step))
        cols = len(range(self.offset, camera.width, step))
        self.grid = CameraIntrinsics(
            cols, rows, camera.fx / step, camera.fy / step, (camera.cx - self.offset) / step,
            (camera.cy - self.offset) / step, camera.depth_unit_m,
        )  # fmt: skip
        self._depth = np.zeros((rows, cols))
        self._segment = np.full((rows, cols), -1, dtype=np.int64)
        self._normals = np.zeros((rows, cols, 3))

    def on_grid(self, image: np.ndarray) -> np.ndarray:
        """An image (H, W) of the camera sampled at the grid's cells (h, w)."""
        return image[self.offset :: self.step, self.offset :: self.step]

    def render(self, model: HandModel, theta: np.ndarray) -> np.ndarray:
        """The model's depth (h, w) on the grid (m; 0 where it is not); :attr:`segments` holds
        the capsule seen at each cell (-1 where none)."""
        starts, ends, radii = capsules(model, np.asarray(theta, dtype=np.float64))
        starts, ends, radii = (np.ascontiguousarray(x, dtype=np.float64) for x in (starts, ends, radii))
        g = self.grid
        render_into(starts, ends, radii, capsule_boxes(g, starts, ends, radii), g.fx, g.fy, g.cx, g.cy,
                    self._depth, self._segment, self._normals)  # fmt: skip
        return self._depth.copy()

    @property
    def segments(self) -> np.ndarray:
        """The capsule index (h, w) of the last :meth:`render` at each cell (-1 where none)."""
        return self._segment

    def check(self, model: HandModel, theta: np.ndarray, depth_m: np.ndarray, hand_mask: np.ndarray) -> FitCheck:
        """The verdict on the fit ``theta`` (26,) of ``model`` to the metric ``depth_m`` (H, W)
        (0 where nothing was measured) whose hand pixels are ``hand_mask`` (H, W) bool."""
        cfg = self.config
        rendered = self.render(model, theta)
        observed = self.on_grid(depth_m)
        hand = self.on_grid(hand_mask)
        inside = rendered > 0
        n_model, n_hand = int(inside.sum()), int(hand.sum())
        unjudged = [i for i, name in enumerate(model.segment_names) if name in UNJUDGED_SEGMENTS]
        core = inside & ~np.isin(self._segment, unjudged)
        for _ in range(cfg.edge_cells):
            core = core & ~_grow(~core)
        n_core = int(core.sum())
        seen_through = core & ((observed <= 0) | (observed > rendered + cfg.free_space_m))
        if cfg.behind_hand:  # the hand's own surface in front of the model: the model is inside it
            seen_through |= core & hand & (observed > 0) & (observed < rendered - cfg.free_space_m)
        free = float(seen_through.sum()) / n_core if n_core else 1.0
        covered = _grow(inside)
        unexplained = float((hand & ~covered).sum()) / max(n_hand, 1)
        union = int((inside | hand).sum())
        overlap = float((inside & hand).sum()) / union if union else 0.0
        reasons = []
        if free > cfg.max_free_space:
            reasons.append(f"{free:.0%} of the model in free space")
        if unexplained > cfg.max_unexplained:
            reasons.append(f"{unexplained:.0%} of the hand unexplained")
        doubtful = bool(reasons) or free > cfg.search_free_space
        return FitCheck(free, unexplained, overlap, n_model, n_hand, not reasons, "; ".join(reasons), doubtful)


def _grow(mask: np.ndarray) -> np.ndarray:
    """``mask`` (h, w) bool grown by one cell (3 x 3)."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    grown = out.copy()
    grown[:, 1:] |= out[:, :-1]
    grown[:, :-1] |= out[:, 1:]
    return grown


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
