"""Per-frame ``theta`` CSV files in the project's column layout.

Columns: ``frame`` then the 26 names of :data:`handik.hand.layout.PARAM_NAMES`
(``tx, ty, tz`` metres, ``rx, ry, rz`` rotation vector and 20 angles in radians). Readers
accept extra columns after those (status, errors) and ignore them.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from handik.hand.layout import N_PARAMS, PARAM_NAMES

HEADER = ("frame", *PARAM_NAMES)


def write_theta_csv(path: str | Path, theta: np.ndarray, frames: np.ndarray | None = None) -> None:
    """Write ``theta`` (n, 26) with frame numbers ``frames`` (n,) (default 0..n-1)."""
    theta = np.atleast_2d(np.asarray(theta, dtype=np.float64))
    if theta.shape[1] != N_PARAMS:
        raise ValueError(f"theta must have shape (n, {N_PARAMS}), got {theta.shape}")
    frames = np.arange(len(theta)) if frames is None else np.asarray(frames)
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(HEADER)
        for i, row in zip(frames, theta, strict=True):
            writer.writerow([int(i), *(repr(float(x)) for x in row)])


def read_theta_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a CSV written by :func:`write_theta_csv` (or any CSV with those columns).

    Returns
    -------
    frames : ndarray of int64, shape (n,)
    theta : ndarray, shape (n, 26)

    Raises
    ------
    ValueError
        Naming the file, and the line and column where something is wrong: missing columns,
        non-numbers, NaN or infinite values, no rows.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read ({exc})") from exc
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise ValueError(f"{path}: empty file") from None
    missing = [name for name in HEADER if name not in header]
    if missing:
        raise ValueError(f"{path}: missing columns {', '.join(missing)} (expected {', '.join(HEADER)})")
    columns = [header.index(name) for name in HEADER]
    frames, rows = [], []
    for line, record in enumerate(reader, start=2):
        if not record or all(not x.strip() for x in record):
            continue
        if len(record) < len(header):
            raise ValueError(f"{path}: line {line} has {len(record)} fields, the header has {len(header)}")
        try:
            values = [float(record[c]) for c in columns]
        except ValueError:
            bad = next(HEADER[k] for k, c in enumerate(columns) if not _is_float(record[c]))
            raise ValueError(f"{path}: line {line}, column {bad}: not a number") from None
        if not all(np.isfinite(values)):
            bad = next(HEADER[k] for k, v in enumerate(values) if not np.isfinite(v))
            raise ValueError(f"{path}: line {line}, column {bad}: not a finite number")
        frames.append(values[0])
        rows.append(values[1:])
    if not rows:
        raise ValueError(f"{path}: no data rows")
    return np.asarray(frames, dtype=np.int64), np.asarray(rows, dtype=np.float64)


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
