"""CSV files in the project's column layout: ``frame``, the 26 parameters, then anything else.

Columns (DESIGN.md): ``frame``, then :data:`handik.hand.layout.PARAM_NAMES` (``tx, ty, tz``
metres, ``rx, ry, rz`` a rotation vector, the 20 posture angles in radians). One reader and
one writer serve every such file: ground truth, tracker output read back, posture databases.
The reader takes the columns by name, in any order, ignores others (status, errors), and
accepts files without ``frame`` or without the six pose columns (a posture table); a callable
that needs them asks for them (``require``).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import NamedTuple

import numpy as np

from handik.files import read_text
from handik.hand.layout import N_PARAMS, N_POSE, PARAM_NAMES, POSE_NAMES, POSTURE_NAMES, implausible

HEADER = ("frame", *PARAM_NAMES)
MAX_FRAME = 2**53  # frame numbers beyond this are no longer whole numbers as floats


class PoseTable(NamedTuple):
    """The rows of a pose CSV.

    Attributes
    ----------
    frames : ndarray of int64, shape (n,), or None
        The ``frame`` column, where the file has one.
    pose : ndarray, shape (n, 6), or None
        ``tx .. rz``, where the file has all six.
    postures : ndarray, shape (n, 20)
        The posture angles (as written; radians in the project's files).
    lines : tuple of int
        The 1-based line number of each row, for messages about a row.
    """

    frames: np.ndarray | None
    pose: np.ndarray | None
    postures: np.ndarray
    lines: tuple[int, ...]

    @property
    def theta(self) -> np.ndarray:
        """Parameter vectors ``(n, 26)``; the pose is zero where the file has none."""
        out = np.zeros((len(self.postures), N_PARAMS))
        if self.pose is not None:
            out[:, :N_POSE] = self.pose
        out[:, N_POSE:] = self.postures
        return out


def read_pose_csv(path: str | Path, require: tuple[str, ...] = ("frame", "pose")) -> PoseTable:
    """Read a pose CSV; ``require`` names what must be there besides the 20 posture columns
    (``"frame"``, ``"pose"``: the six pose columns).

    Raises ``ValueError`` naming the file, and the line and column where something is wrong:
    missing columns, a row shorter than the header, non-numbers, NaN or infinite values, no
    rows. (A row longer than the header, a trailing comma, is read.)
    """
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        raise ValueError(f"{path}: no such file")
    reader = csv.reader(io.StringIO(read_text(path, "pose CSV")))
    try:
        return _read(path, reader, require)
    except csv.Error as exc:  # a field over the csv module's limit (128 KiB), a stray NUL
        raise ValueError(f"{path}: line {reader.line_num}: {exc}") from None


def _read(path: Path, reader, require: tuple[str, ...]) -> PoseTable:
    """The table of :func:`read_pose_csv` from its ``csv.reader``."""
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise ValueError(f"{path}: empty file") from None
    has_frame = "frame" in header
    has_pose = all(name in header for name in POSE_NAMES)
    needed = (
        (["frame"] if "frame" in require or has_frame else [])
        + (list(POSE_NAMES) if "pose" in require or has_pose else [])
        + list(POSTURE_NAMES)
    )
    missing = [name for name in needed if name not in header]
    if missing:
        raise ValueError(f"{path}: missing columns {', '.join(missing)} (expected {', '.join(HEADER)})")
    columns = [header.index(name) for name in needed]
    rows, lines = [], []
    for line, record in enumerate(reader, start=2):
        if not record or all(not x.strip() for x in record):
            continue
        if len(record) < len(header):
            raise ValueError(f"{path}: line {line} has {len(record)} fields, the header has {len(header)}")
        try:
            values = [float(record[c]) for c in columns]
        except ValueError:
            bad = next(needed[k] for k, c in enumerate(columns) if not _is_float(record[c]))
            raise ValueError(f"{path}: line {line}, column {bad}: not a number") from None
        if not all(np.isfinite(values)):
            bad = next(needed[k] for k, v in enumerate(values) if not np.isfinite(v))
            raise ValueError(f"{path}: line {line}, column {bad}: not a finite number")
        rows.append(values)
        lines.append(line)
    if not rows:
        raise ValueError(f"{path}: no data rows")
    table = np.asarray(rows, dtype=np.float64)
    frames = None
    if needed[0] == "frame":
        wrong = np.flatnonzero((table[:, 0] != np.round(table[:, 0])) | (np.abs(table[:, 0]) > MAX_FRAME))
        if len(wrong):
            raise ValueError(f"{path}: line {lines[wrong[0]]}, column frame: {table[wrong[0], 0]:g} is not a frame "
                             f"number (a whole number up to 2^53)")  # fmt: skip
        frames = table[:, 0].astype(np.int64)
    pose = table[:, -len(POSTURE_NAMES) - N_POSE : -len(POSTURE_NAMES)] if POSE_NAMES[0] in needed else None
    return PoseTable(frames, pose, table[:, -len(POSTURE_NAMES) :], tuple(lines))


def read_theta_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``(frames (n,) int64, theta (n, 26))`` of a pose CSV that has every column of :data:`HEADER`;
    every value must be a plausible pose (:func:`handik.hand.layout.implausible`: metres and
    radians within their ranges), else ``ValueError`` names the line and column."""
    table = read_pose_csv(path)
    theta = table.theta
    bad = implausible(theta)
    if bad is not None:
        row, column, why = bad
        raise ValueError(f"{path}: line {table.lines[row]}, column {PARAM_NAMES[column]}: {why}")
    return table.frames, theta


def write_pose_csv(path: str | Path, theta: np.ndarray, frames: np.ndarray | None = None) -> None:
    """Write ``theta`` (n, 26) with frame numbers ``frames`` (n,) (default 0..n-1); floats in
    the shortest form that reads back exactly."""
    theta = np.atleast_2d(np.asarray(theta, dtype=np.float64))
    if theta.ndim != 2 or theta.shape[1] != N_PARAMS:
        raise ValueError(f"theta must have shape (n, {N_PARAMS}), got {theta.shape}")
    frames = np.arange(len(theta)) if frames is None else np.asarray(frames)
    if frames.shape != (len(theta),):
        raise ValueError(f"frames must have shape ({len(theta)},), got {frames.shape}")
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(HEADER)
        for i, row in zip(frames, theta, strict=True):
            writer.writerow([int(i), *(repr(float(x)) for x in row)])


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
