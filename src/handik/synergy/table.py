"""Posture tables: what every posture importer returns, and the checks they share.

A :class:`PostureSet` holds posture angles in radians in the order of
:data:`handik.hand.layout.POSTURE_NAMES`. The helpers here turn rows of text into numbers and
report a bad value by its file, row (1-based) and column, and count (or clip) the values
outside a hand model's joint limits.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handik.files import read_text
from handik.hand.layout import N_POSE, N_POSTURE
from handik.hand.model import HandModel

MAX_ABS_RAD = np.pi  # no joint turns half a revolution; larger values are degrees


@dataclass(frozen=True, eq=False)
class PostureSet:
    """Postures read from one source.

    Attributes
    ----------
    postures : ndarray, shape (n, 20)
        Posture angles (rad), :data:`POSTURE_NAMES` order.
    source : str
        File name, or ``"default"`` for the built-in corpus.
    format : str
    pose : ndarray, shape (n, 6), or None
        The six pose columns as the file gives them (units of the recording).
    frames : ndarray of int64, shape (n,), or None
    outside_limits : ndarray of int64, shape (20,)
        Per angle, how many values lay outside the model's joint limits (before any clipping).
    clipped : bool
        Whether those values were clipped into the limits.
    notes : tuple of str
        What the importer assumed or filled in, for a person to read.
    """

    postures: np.ndarray
    source: str
    format: str
    pose: np.ndarray | None = None
    frames: np.ndarray | None = None
    outside_limits: np.ndarray = field(default_factory=lambda: np.zeros(N_POSTURE, dtype=np.int64))
    clipped: bool = False
    notes: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.postures)

    @property
    def n_outside(self) -> int:
        """Number of angle values outside the joint limits."""
        return int(self.outside_limits.sum())

    def theta(self) -> np.ndarray:
        """Full parameter vectors ``(n, 26)``: the pose columns (zeros if absent), then the angles."""
        out = np.zeros((len(self), N_POSE + N_POSTURE))
        if self.pose is not None:
            out[:, :N_POSE] = self.pose
        out[:, N_POSE:] = self.postures
        return out


def finish(postures, source, format, clip, model, pose=None, frames=None, notes=()) -> PostureSet:
    model = HandModel.default() if model is None else model
    lower, upper = model.lower[N_POSE:], model.upper[N_POSE:]
    outside = ((postures < lower) | (postures > upper)).sum(axis=0).astype(np.int64)
    if clip:
        postures = np.clip(postures, lower, upper)
    return PostureSet(postures, source, format, pose, frames, outside, clip, tuple(notes))


def check_finite(values: np.ndarray, source, columns, rows) -> None:
    bad = np.argwhere(~np.isfinite(values))
    if len(bad):
        r, c = bad[0]
        raise ValueError(f"{source}: row {rows[r]}, column {columns[c]}: {values[r, c]} is not a number")


def check_radians(angles: np.ndarray, source, columns, rows) -> None:
    """Angles ``(n, k)`` in radians never exceed pi; larger ones are almost surely degrees."""
    big = np.argwhere(np.abs(angles) > MAX_ABS_RAD)
    if len(big):
        r, c = big[0]
        raise ValueError(
            f"{source}: row {rows[r]}, column {columns[c]}: {angles[r, c]:g} is more than pi; "
            f"the angles look like degrees (read them with units='deg')"
        )


def unit_factor(units: str) -> float:
    if units not in ("rad", "deg"):
        raise ValueError(f"units must be 'rad' or 'deg', got {units!r}")
    return 1.0 if units == "rad" else np.pi / 180.0


def parse_numbers(rows: list[list[str]], line_numbers: list[int], source, columns) -> np.ndarray:
    """Parse a table of strings; a bad entry is reported by line and column name."""
    try:
        return np.array(rows, dtype=np.float64)
    except ValueError:
        for line, row in zip(line_numbers, rows, strict=True):
            for c, token in enumerate(row):
                try:
                    float(token)
                except ValueError:
                    raise ValueError(f"{source}: row {line}, column {columns[c]}: {token!r} is not a number") from None
        raise


def read_lines(path: Path) -> list[tuple[int, str]]:
    """Non-empty, non-comment lines with their 1-based line numbers."""
    text = read_text(path, "posture table")
    lines = [(i + 1, line) for i, line in enumerate(text.splitlines())]
    return [(i, line) for i, line in lines if line.strip() and not line.lstrip().startswith("#")]
