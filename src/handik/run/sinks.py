"""Per-frame outputs of a tracking run ("sinks"), beside the per-frame CSV.

A sink is anything with ``write(frame, result, keypoints)`` and ``close()``:
:func:`handik.run.track.track_source` calls ``write`` once per frame, in order, skipped
frames included, and ``close`` once at the end (also after an error or Ctrl-C). A sink with a
``bind(tracker)`` method is given the tracker before the first frame (to follow its hand
model's size). New outputs (BVH, a viewer) plug in as further sinks.
"""

from __future__ import annotations

from pathlib import Path
from typing import Protocol

import numpy as np

from handik.hand.model import HandModel
from handik.io.bvh import BVHWriter
from handik.io.results import KeypointCSVWriter, UDPStream
from handik.io.viewer import RerunViewer
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.frames import Frame
from handik.tracker import FrameResult, Tracker


class FrameSink(Protocol):
    def write(self, frame: Frame, result: FrameResult, keypoints: np.ndarray) -> None:
        """One tracked frame.

        Parameters
        ----------
        frame : Frame
            The input: ``index``, ``depth`` (metres (H, W), or the ValueError of a skipped
            frame), ``colour``, ``timestamp_s``.
        result : FrameResult
            The tracker's output (``theta`` (26,), ``status``, ``constraint_error_mm``,
            ``points``: the target points fitted, None for a frame without).
        keypoints : ndarray, shape (21, 3)
            The 21 keypoints of ``result.theta`` (metres, camera frame), NaN without an estimate
            or without a hand in the frame.
        """

    def close(self) -> None: ...


class KeypointCSVSink:
    """The 21 keypoints per frame to a CSV (:class:`handik.io.results.KeypointCSVWriter`)."""

    def __init__(self, path: str | Path) -> None:
        self._writer = KeypointCSVWriter(path)

    def write(self, frame: Frame, result: FrameResult, keypoints: np.ndarray) -> None:
        hand = result.hand if result.has_hand else ""
        self._writer.write(frame.source_frame, result.status, keypoints, hand, result.visibility)

    def close(self) -> None:
        self._writer.close()


class UDPSink:
    """One JSON message per frame to ``udp://HOST:PORT`` (:class:`handik.io.results.UDPStream`)."""

    def __init__(self, url: str) -> None:
        self._stream = UDPStream(url)

    def write(self, frame: Frame, result: FrameResult, keypoints: np.ndarray) -> None:
        theta = result.theta if result.has_hand else np.full_like(result.theta, np.nan)  # (sent as nulls)
        hand = result.hand if result.has_hand else ""
        self._stream.send(frame.source_frame, result.status, theta, keypoints, result.constraint_error_mm, hand,
                          result.visibility)  # fmt: skip

    def close(self) -> None:
        self._stream.close()


class BVHSink:
    """The tracked motion as BVH (:class:`handik.io.bvh.BVHWriter`), one row per frame.

    A BVH needs a pose in every frame: a frame without a hand (or skipped) holds the last
    estimate; the per-frame CSV's ``status`` says which frames those are.

    The skeleton's offsets are those of the hand the tracker uses (:meth:`bind`). When the
    tracker calibrates the hand's size on its first frames, the rows wait in memory until it has
    (the offsets must be right from the header on), then the file is written and goes on row by
    row as usual."""

    def __init__(self, path: str | Path, model: HandModel, frame_time_s: float) -> None:
        self.path, self.frame_time_s = Path(path), frame_time_s
        self._model = model
        self._tracker = None
        self._writer = None
        self._pending: list[np.ndarray] = []
        if not self.path.parent.is_dir():
            raise ValueError(f"{self.path}: no such folder to write the BVH in")

    def bind(self, tracker: Tracker) -> None:
        self._tracker = tracker

    def _sizing(self) -> bool:
        return self._tracker is not None and self._tracker.calibrating

    def _open(self) -> None:
        model = self._tracker.model if self._tracker is not None else self._model
        self._writer = BVHWriter(self.path, model, self.frame_time_s)
        for theta in self._pending:
            self._writer.write(theta)
        self._pending = []

    def write(self, frame: Frame, result: FrameResult, keypoints: np.ndarray) -> None:
        if self._writer is None and self._sizing():
            self._pending.append(np.array(result.theta))
            return
        if self._writer is None:
            self._open()
        self._writer.write(result.theta)

    def close(self) -> None:
        if self._writer is None:
            self._open()  # the run ended before the size was calibrated: the hand as it is
        self._writer.close()


class ViewerSink:
    """Each frame to rerun (:class:`handik.io.viewer.RerunViewer`): a live viewer (``spawn``)
    and/or a ``.rrd`` recording (``save_path``)."""

    def __init__(self, model: HandModel, camera: CameraIntrinsics, spawn: bool = False, save_path=None) -> None:
        self._model, self._camera = model, camera
        self._tracker = None
        self._viewer = RerunViewer(spawn=spawn, save_path=save_path, model=model)

    def bind(self, tracker: Tracker) -> None:
        self._tracker = tracker  # draw the capsules of the hand the tracker uses (its size)

    def write(self, frame: Frame, result: FrameResult, keypoints: np.ndarray) -> None:
        depth = frame.depth if frame.ok else None
        model = self._tracker.model if self._tracker is not None else self._model
        self._viewer.log_frame(
            frame.source_frame, depth_m=depth, camera=self._camera, points=result.points, model=model,
            theta=result.theta, keypoints=keypoints, status=result.status, timestamp_s=frame.timestamp_s,
            constraint_error_mm=result.constraint_error_mm,
        )  # fmt: skip

    def close(self) -> None:
        self._viewer.close()
