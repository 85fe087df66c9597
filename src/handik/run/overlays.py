"""Pictures of what the tracker did, one PNG per frame (``handik track --overlay DIR``).

Each picture is the depth image in grey (near is light), the frame's target points in yellow,
the fitted hand's silhouette outlined in green (the capsule model rendered at the estimate by
the ray caster), its skeleton in cyan (the 21 keypoints, wrist to fingertips), and a line of
text: the source frame, the status with its reason, the hand (right or left), the mean data
distance. A frame without a hand shows the depth and its status only.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from handik.hand.layout import FINGERS, KEYPOINT_NAMES
from handik.hand.model import HandModel
from handik.preprocess.overlay import grey_depth, outline
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.frames import Frame
from handik.synthetic.render import render_hand
from handik.tracker import FrameResult

POINTS, OUTLINE, SKELETON, TEXT = (255, 230, 0), (40, 230, 60), (0, 220, 255), (255, 255, 255)
LEGEND = "yellow: points fitted  green: fitted hand  cyan: skeleton"


def _bones() -> list[tuple[int, int]]:
    """Keypoint index pairs of the skeleton: the wrist to each digit's first keypoint, then on."""
    bones = []
    for finger in FINGERS:
        chain = [0] + [k for k, name in enumerate(KEYPOINT_NAMES) if name.startswith(finger + "_")]
        bones += list(itertools.pairwise(chain))
    return bones


BONES = _bones()


def tracked_overlay(
    depth_m: np.ndarray, camera: CameraIntrinsics, model: HandModel, result: FrameResult, keypoints: np.ndarray,
    frame_index: int,
) -> Image.Image:  # fmt: skip
    """The picture of one tracked frame (see the module docstring); ``keypoints`` (21, 3) m."""
    rgb = grey_depth(depth_m)
    H, W = depth_m.shape
    if result.has_hand:
        rgb[outline(render_hand(model, result.theta, camera).depth_m > 0)] = OUTLINE
        if result.points is not None and len(result.points):
            uv = np.rint(camera.project(result.points)).astype(int)
            for dv in (-1, 0, 1):  # (3 x 3 dots: a single pixel is lost in a 640-wide picture)
                for du in (-1, 0, 1):
                    u, v = uv[:, 0] + du, uv[:, 1] + dv
                    inside = (u >= 0) & (u < W) & (v >= 0) & (v < H)
                    rgb[v[inside], u[inside]] = POINTS
    image = Image.fromarray(rgb.astype(np.uint8))
    draw = ImageDraw.Draw(image)
    if result.has_hand and np.all(np.isfinite(keypoints)):
        uv = camera.project(keypoints)
        for a, b in BONES:
            draw.line([tuple(uv[a]), tuple(uv[b])], fill=SKELETON, width=1)
    text = f"frame {frame_index}  {result.status.value}"
    if result.has_hand:
        text += f"  {result.hand + ' hand  ' if result.hand else ''}{result.constraint_error_mm:.1f} mm"
    if result.reason:
        text += f"  ({result.reason[:60]})"
    draw.text((3, 2), text, fill=TEXT)
    draw.text((3, H - 12), LEGEND, fill=TEXT)
    return image


class OverlaySink:
    """One PNG per frame into ``folder`` (``{frame:06d}.png``, the frame as the source names it), see
    :func:`tracked_overlay`; a skipped frame (its depth unreadable) has none. The hand model
    follows the tracker's (:meth:`bind`: a calibrated size)."""

    def __init__(self, folder: str | Path, model: HandModel, camera: CameraIntrinsics) -> None:
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.model, self.camera, self._tracker = model, camera, None

    def bind(self, tracker) -> None:
        self._tracker = tracker

    def write(self, frame: Frame, result: FrameResult, keypoints: np.ndarray) -> None:
        if not frame.ok:
            return
        model = self._tracker.model if self._tracker is not None else self.model
        image = tracked_overlay(frame.depth, self.camera, model, result, keypoints, frame.source_frame)
        image.save(self.folder / f"{frame.source_frame:06d}.png")

    def close(self) -> None:
        pass
