"""Tracking outputs written as the run goes, so an interrupted run keeps every finished frame.

- per-frame CSV: ``frame``, the 26 theta columns, ``status``, ``reason``,
  ``constraint_error_mm`` (flushed after every row);
- the 21 keypoints per frame, and one JSON message per frame over UDP.

``frame`` is the frame as its source names it (:attr:`handik.sensor.frames.Frame.source_frame`:
``120`` for a recording folder's ``120.png``; 0, 1, 2, ... where the source has no numbers).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from handik.hand.layout import PARAM_NAMES

FRAME_COLUMNS = ("frame", *PARAM_NAMES, "status", "reason", "constraint_error_mm")


class _FlushedCSV:
    """A CSV file that is flushed after every row; use as a context manager."""

    def __init__(self, path: str | Path, header) -> None:
        self.path = Path(path)
        self._file = open(self.path, "w", newline="")  # closed in close()
        self._writer = csv.writer(self._file)
        self.rows = 0
        self._writer.writerow(header)
        self._file.flush()

    def _row(self, values) -> None:
        self._writer.writerow(values)
        self._file.flush()
        self.rows += 1

    def close(self) -> None:
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class FrameCSVWriter(_FlushedCSV):
    """Appends one row per frame (:data:`FRAME_COLUMNS`) and flushes it."""

    def __init__(self, path: str | Path) -> None:
        super().__init__(path, FRAME_COLUMNS)

    def write(
        self, frame: int, theta: np.ndarray, status: str, reason: str = "", constraint_error_mm: float = math.nan
    ):
        values = ["" if not np.isfinite(x) else repr(float(x)) for x in np.asarray(theta, dtype=float)]
        error = "" if not np.isfinite(constraint_error_mm) else f"{constraint_error_mm:.4f}"
        self._row([frame, *values, status, reason, error])


class KeypointCSVWriter(_FlushedCSV):
    """Per-frame 3D keypoints (metres, camera frame): ``frame, status``, then ``<name>_x,
    <name>_y, <name>_z`` for the 21 keypoints of :data:`handik.hand.layout.KEYPOINT_NAMES`;
    flushed after every row."""

    def __init__(self, path: str | Path) -> None:
        from handik.hand.layout import KEYPOINT_NAMES

        super().__init__(path, ["frame", "status", *(f"{n}_{a}" for n in KEYPOINT_NAMES for a in "xyz")])

    def write(self, frame: int, status: str, keypoints: np.ndarray) -> None:
        values = ["" if not np.isfinite(x) else f"{float(x):.6f}" for x in np.asarray(keypoints, dtype=float).ravel()]
        self._row([frame, status, *values])


class UDPStream:
    """One JSON message per frame to ``udp://HOST:PORT``: ``frame``, ``status``, ``theta``
    (26 values in the CSV column order), ``keypoints`` (21 x 3, metres), ``constraint_error_mm``."""

    def __init__(self, url: str) -> None:
        import socket
        from urllib.parse import urlparse

        parsed = urlparse(url)
        if parsed.scheme != "udp" or not parsed.hostname or not parsed.port:
            raise ValueError(f"stream must look like udp://HOST:PORT, got {url!r}")
        try:  # resolve the host once, not on every frame; IPv4 first, as listeners mostly bind it
            found = socket.getaddrinfo(parsed.hostname, parsed.port, type=socket.SOCK_DGRAM)
        except OSError as exc:
            raise ValueError(f"stream {url!r}: cannot resolve {parsed.hostname!r} ({exc})") from exc
        family, _, _, _, address = min(found, key=lambda info: info[0] != socket.AF_INET)
        self.address = address
        self._socket = socket.socket(family, socket.SOCK_DGRAM)

    def send(self, frame: int, status: str, theta: np.ndarray, keypoints: np.ndarray, error_mm: float) -> None:
        def clean(a):
            return [None if not np.isfinite(x) else float(x) for x in np.asarray(a, dtype=float).ravel()]

        kp = clean(keypoints)
        message = {
            "frame": frame,
            "status": status,
            "theta": clean(theta),
            "keypoints": [kp[i : i + 3] for i in range(0, len(kp), 3)],
            "constraint_error_mm": None if not np.isfinite(error_mm) else float(error_mm),
        }
        self._socket.sendto(json.dumps(message).encode(), self.address)

    def close(self) -> None:
        self._socket.close()
