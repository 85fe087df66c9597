"""Per-frame outputs of a tracking run ("sinks"), beside the per-frame CSV.

A sink is anything with ``write(frame, result, keypoints)`` and ``close()``:
:func:`handik.evaluate.tracking.track_source` calls ``write`` once per frame, in order, skipped
frames included, and ``close`` once at the end (also after an error or Ctrl-C). New outputs
(BVH, a viewer) plug in as further sinks.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from handik.io.results import KeypointCSVWriter, UDPStream

if TYPE_CHECKING:
    from handik.sensor.sources import Frame
    from handik.tracker import FrameResult


class FrameSink(Protocol):
    def write(self, frame: Frame, result: FrameResult, keypoints: np.ndarray) -> None:
        """One tracked frame.

        Parameters
        ----------
        frame : Frame
            The input: ``index``, ``depth`` (metres (H, W), or the ValueError of a skipped
            frame), ``colour``, ``timestamp_s``.
        result : FrameResult
            The tracker's output (``theta`` (26,), ``status``, ``constraint_error_mm``, ...).
        keypoints : ndarray, shape (21, 3)
            The 21 keypoints of ``result.theta`` (metres, camera frame), NaN without an estimate.
        """

    def close(self) -> None: ...


class KeypointCSVSink:
    """The 21 keypoints per frame to a CSV (:class:`handik.io.results.KeypointCSVWriter`)."""

    def __init__(self, path: str | Path) -> None:
        self._writer = KeypointCSVWriter(path)

    def write(self, frame: Frame, result: FrameResult, keypoints: np.ndarray) -> None:
        self._writer.write(frame.index, result.status, keypoints)

    def close(self) -> None:
        self._writer.close()


class UDPSink:
    """One JSON message per frame to ``udp://HOST:PORT`` (:class:`handik.io.results.UDPStream`)."""

    def __init__(self, url: str) -> None:
        self._stream = UDPStream(url)

    def write(self, frame: Frame, result: FrameResult, keypoints: np.ndarray) -> None:
        self._stream.send(frame.index, result.status, result.theta, keypoints, result.constraint_error_mm)

    def close(self) -> None:
        self._stream.close()
