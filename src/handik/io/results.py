"""Tracking outputs written as the run goes, so an interrupted run keeps every finished frame.

- per-frame CSV: ``frame``, the 26 theta columns, ``status``, ``reason``,
  ``constraint_error_mm``, then ``hand`` and per part of the hand (:data:`PART_COLUMNS`)
  (flushed after every row);
- the 21 keypoints per frame, and one JSON message per frame over UDP.

Columns are only ever appended (readers take them by name, :mod:`handik.io.pose_csv`). Per part
``P`` of :data:`handik.hand.layout.PARTS` (the palm and the five digits;
:mod:`handik.tracker.visibility`): ``P_points`` the share of the frame's points it explains,
``P_visible`` the share of it the camera sees in the fit, ``P_trusted`` 1 where the fit monitor
trusts it, else 0; empty cells without a fit.

``frame`` is the frame as its source names it (:attr:`handik.sensor.frames.Frame.source_frame`:
``120`` for a recording folder's ``120.png``; 0, 1, 2, ... where the source has no numbers).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np

from handik.hand.layout import KEYPOINT_NAMES, PARAM_NAMES, PARTS

PART_COLUMNS = tuple(f"{part}_{what}" for part in PARTS for what in ("points", "visible", "trusted"))
FRAME_COLUMNS = ("frame", *PARAM_NAMES, "status", "reason", "constraint_error_mm", "hand", *PART_COLUMNS)
KEYPOINT_COLUMNS = ("frame", "status", *(f"{n}_{a}" for n in KEYPOINT_NAMES for a in "xyz"), "hand",
                    *(f"{n}_visible" for n in KEYPOINT_NAMES), *(f"{n}_trusted" for n in KEYPOINT_NAMES))  # fmt: skip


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


def _part_cells(visibility) -> list[str]:
    """The :data:`PART_COLUMNS` cells of a ``Visibility`` (empty for None)."""
    if visibility is None:
        return [""] * len(PART_COLUMNS)
    cells = []
    for points, visible, trusted in zip(visibility.points, visibility.visible, visibility.trusted, strict=True):
        cells += [f"{points:.3f}", f"{visible:.3f}", "1" if trusted else "0"]
    return cells


class FrameCSVWriter(_FlushedCSV):
    """Appends one row per frame (:data:`FRAME_COLUMNS`) and flushes it."""

    def __init__(self, path: str | Path) -> None:
        super().__init__(path, FRAME_COLUMNS)

    def write(
        self, frame: int, theta: np.ndarray, status: str, reason: str = "", constraint_error_mm: float = math.nan,
        hand: str = "", visibility=None,
    ):  # fmt: skip
        """One row; ``visibility``: the frame's :class:`handik.tracker.visibility.Visibility`
        (None: empty part cells, a frame without a fit)."""
        values = ["" if not np.isfinite(x) else repr(float(x)) for x in np.asarray(theta, dtype=float)]
        error = "" if not np.isfinite(constraint_error_mm) else f"{constraint_error_mm:.4f}"
        self._row([frame, *values, status, reason, error, hand, *_part_cells(visibility)])


class KeypointCSVWriter(_FlushedCSV):
    """Per-frame 3D keypoints (metres, camera frame), :data:`KEYPOINT_COLUMNS`: ``frame,
    status``, then ``<name>_x, <name>_y, <name>_z`` for the 21 keypoints of
    :data:`handik.hand.layout.KEYPOINT_NAMES`, then ``hand``, then ``<name>_visible`` (1 where
    the camera sees the keypoint in the fit, nothing else of the hand in front of it) and
    ``<name>_trusted`` (1 where it is visible and the fit monitor trusts its part of the hand);
    flushed after every row."""

    def __init__(self, path: str | Path) -> None:
        super().__init__(path, KEYPOINT_COLUMNS)

    def write(self, frame: int, status: str, keypoints: np.ndarray, hand: str = "", visibility=None) -> None:
        values = ["" if not np.isfinite(x) else f"{float(x):.6f}" for x in np.asarray(keypoints, dtype=float).ravel()]
        flags = [""] * (2 * len(KEYPOINT_NAMES))
        if visibility is not None:
            flags = [str(int(x)) for x in (*visibility.keypoints_visible, *visibility.keypoints_trusted)]
        self._row([frame, status, *values, hand, *flags])


class UDPStream:
    """One JSON message per frame to ``udp://HOST:PORT``: ``frame``, ``status``, ``theta``
    (26 values in the CSV column order), ``keypoints`` (21 x 3, metres), ``constraint_error_mm``,
    ``hand``, ``parts`` (per part of :data:`handik.hand.layout.PARTS`: ``points``, ``visible``,
    ``trusted``, as the CSV's part columns), ``keypoints_visible`` and ``keypoints_trusted`` (21
    booleans each, as the keypoint CSV's); ``parts`` and those two are null without a fit."""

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

    def send(
        self, frame: int, status: str, theta: np.ndarray, keypoints: np.ndarray, error_mm: float, hand: str = "",
        visibility=None,
    ) -> None:  # fmt: skip
        def clean(a):
            return [None if not np.isfinite(x) else float(x) for x in np.asarray(a, dtype=float).ravel()]

        kp = clean(keypoints)
        seen = visibility is not None
        message = {
            "frame": frame,
            "status": status,
            "theta": clean(theta),
            "keypoints": [kp[i : i + 3] for i in range(0, len(kp), 3)],
            "constraint_error_mm": None if not np.isfinite(error_mm) else float(error_mm),
            "hand": hand,
            "parts": visibility.as_dict() if seen else None,
            "keypoints_visible": [bool(x) for x in visibility.keypoints_visible] if seen else None,
            "keypoints_trusted": [bool(x) for x in visibility.keypoints_trusted] if seen else None,
        }
        self._socket.sendto(json.dumps(message).encode(), self.address)

    def close(self) -> None:
        self._socket.close()
