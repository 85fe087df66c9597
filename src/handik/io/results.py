"""Tracking outputs written as the run goes, so an interrupted run keeps every finished frame.

- per-frame CSV: ``frame``, the 26 theta columns, ``status``, ``reason``,
  ``constraint_error_mm`` (flushed after every row);
- JSON summary, written atomically (to a temporary file, then renamed).
"""

from __future__ import annotations

import csv
import json
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from handik.hand.layout import PARAM_NAMES

FRAME_COLUMNS = ("frame", *PARAM_NAMES, "status", "reason", "constraint_error_mm")


class FrameCSVWriter:
    """Appends one row per frame and flushes it; use as a context manager."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._file = open(self.path, "w", newline="")  # closed in close()
        self._writer = csv.writer(self._file)
        self._writer.writerow(FRAME_COLUMNS)
        self._file.flush()
        self.rows = 0

    def write(
        self, frame: int, theta: np.ndarray, status: str, reason: str = "", constraint_error_mm: float = math.nan
    ):
        values = ["" if not np.isfinite(x) else repr(float(x)) for x in np.asarray(theta, dtype=float)]
        error = "" if not np.isfinite(constraint_error_mm) else f"{constraint_error_mm:.4f}"
        self._writer.writerow([frame, *values, status, reason, error])
        self._file.flush()
        self.rows += 1

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> FrameCSVWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_json_atomic(path: str | Path, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` so that readers never see a half-written file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
