"""Pictures of what the tracker did, one PNG per frame (``handik track --overlay DIR``) and/or a
video of them (``--video FILE.gif|.mp4``, :mod:`handik.io.video`).

Each picture is the depth image in grey (near is light), the frame's target points in yellow,
the fitted hand's silhouette outlined in green (the capsule model rendered at the estimate by
the ray caster), its skeleton in cyan (the 21 keypoints, wrist to fingertips), and a line of
text: the source frame, the status with its reason, the hand (right or left), the mean data
distance. A frame without a hand shows the depth and its status only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from handik.hand.keypoints import BONES
from handik.hand.model import HandModel
from handik.io.video import VideoWriter
from handik.preprocess.overlay import grey_depth, outline
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.frames import Frame
from handik.synthetic.render import render_hand
from handik.tracker import FrameResult

POINTS, OUTLINE, SKELETON, TEXT = (255, 230, 0), (40, 230, 60), (0, 220, 255), (255, 255, 255)
LEGEND = "yellow: points fitted  green: fitted hand  cyan: skeleton"
COLOURS = (POINTS, OUTLINE, SKELETON, TEXT)  # what the pictures draw over the grey depth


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
    """The picture of every frame (:func:`tracked_overlay`): one PNG per frame into ``folder``
    (``{frame:06d}.png``, the frame as the source names it) and/or a frame of the video ``video`` (.gif or
    .mp4, :class:`handik.io.video.VideoWriter`, played at ``fps``), each picture drawn once for
    both. A skipped frame (its depth unreadable) has none. The hand model follows the tracker's
    (:meth:`bind`: a calibrated size)."""

    def __init__(self, folder: str | Path | None, model: HandModel, camera: CameraIntrinsics,
                 video: str | Path | None = None, fps: float = 30.0) -> None:  # fmt: skip
        if folder is None and video is None:
            raise ValueError("OverlaySink needs a folder or a video (or both)")
        self.folder = None if folder is None else Path(folder)
        if self.folder is not None:
            self.folder.mkdir(parents=True, exist_ok=True)
        self.video = None if video is None else VideoWriter(video, fps, colours=COLOURS)
        self.model, self.camera, self._tracker = model, camera, None

    def bind(self, tracker) -> None:
        self._tracker = tracker

    def write(self, frame: Frame, result: FrameResult, keypoints: np.ndarray) -> None:
        if not frame.ok:
            return
        model = self._tracker.model if self._tracker is not None else self.model
        image = tracked_overlay(frame.depth, self.camera, model, result, keypoints, frame.source_frame)
        if self.folder is not None:
            image.save(self.folder / f"{frame.source_frame:06d}.png")
        if self.video is not None:
            self.video.write(image)

    def close(self) -> None:
        if self.video is not None:
            self.video.close()
