"""Posture databases: the built-in corpus and importers into the 20-angle layout.

Every importer returns a :class:`PostureSet` of posture angles in radians, in the order of
:data:`handik.hand.layout.POSTURE_NAMES`, flexion positive towards the palm and abduction
positive towards the thumb. Files that do not fit fail with a ``ValueError`` naming the file,
the row (line or frame, 1-based) and column, and what is wrong. Values beyond a hand model's
joint limits are counted, and clipped only when asked (``clip=True``).

Formats
-------
``text26``  whitespace table of 26 columns (the common posture files, ``../shared/data``):
            pose in the recording's own units, then the 20 angles (rad) with flexion negative.
            The abduction sign is kept (``abduction_sign=+1``): in all 2504 flat-hand frames of
            ``fingerfist.txt`` the middle finger is radial of the ring finger as read and no
            capsules interpenetrate; with the sign flipped 16 % do (see ``docs/postures.md``).
``csv``     the project's layout: a header with ``frame, tx, ty, tz, rx, ry, rz`` (optional)
            and the 20 posture names; other columns (status, errors) are ignored.
``bvh``     hand motion capture: joints named like ``THUMB_CMC``, ``INDEX_MCP``, ``INDEX_PIP_FE``;
            each joint's rotation relative to its rest pose becomes flexion / abduction
            (see :func:`handik.synergy.bvh.read_bvh`).
``glove``   data-glove matrices (``.mat`` via SciPy, or CSV / whitespace text) with a column
            map ``{posture name: column}`` and optional gains and offsets.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handik.hand.layout import N_POSE, N_POSTURE, POSE_NAMES, POSTURE_NAMES
from handik.hand.model import HandModel

FORMATS = ("auto", "text26", "csv", "bvh", "glove")
_ABD = np.array([name.endswith("_abd") for name in POSTURE_NAMES])
_MAX_ABS_RAD = np.pi  # no joint turns half a revolution; larger values are degrees
_TEXT26_COLUMNS = tuple(f"{i + 1} ({name})" for i, name in enumerate(POSE_NAMES + POSTURE_NAMES))  # 1-based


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


def resolve_format(source: str | Path, format: str = "auto", glove: bool = False) -> str:
    """The format :func:`load_postures` reads ``source`` with.

    ``"auto"`` picks by extension: ``.bvh``; ``.mat`` (glove); ``.csv`` (the project's layout,
    or glove when ``glove`` is true, i.e. a column map is given); anything else ``text26``.
    """
    if format not in FORMATS:
        raise ValueError(f"unknown posture format {format!r}; expected one of {', '.join(FORMATS)}")
    if str(source) == "default":
        return "default"
    if format != "auto":
        return format
    suffix = Path(source).suffix.lower()
    if suffix == ".csv":
        return "glove" if glove else "csv"
    return {".bvh": "bvh", ".mat": "glove"}.get(suffix, "text26")


def load_postures(source: str | Path, format: str = "auto", *, clip: bool = False, model=None, **options):
    """Read a posture database; ``source`` may be ``"default"`` for the built-in corpus.

    ``options`` go to the reader of the format (see :func:`resolve_format`): :func:`read_text26`,
    :func:`read_csv`, :func:`handik.synergy.bvh.read_bvh`, :func:`read_glove`, or
    :func:`handik.synergy.corpus.default_corpus`. ``clip`` clips into ``model``'s joint limits
    (default :meth:`HandModel.default`), which are also what ``outside_limits`` counts against.
    """
    format = resolve_format(source, format, glove="column_map" in options)
    if format == "default":
        from handik.synergy.corpus import default_corpus

        return _finish(np.array(default_corpus(**options).postures), "default", "default", clip, model)
    from handik.synergy.bvh import read_bvh  # here: bvh builds on this module

    reader = {"text26": read_text26, "csv": read_csv, "bvh": read_bvh, "glove": read_glove}[format]
    return reader(Path(source), clip=clip, model=model, **options)


# -- validation ---------------------------------------------------------------------------------


def _finish(postures, source, format, clip, model, pose=None, frames=None, notes=()) -> PostureSet:
    model = HandModel.default() if model is None else model
    lower, upper = model.lower[N_POSE:], model.upper[N_POSE:]
    outside = ((postures < lower) | (postures > upper)).sum(axis=0).astype(np.int64)
    if clip:
        postures = np.clip(postures, lower, upper)
    return PostureSet(postures, source, format, pose, frames, outside, clip, tuple(notes))


def _check_finite(values: np.ndarray, source, columns, rows) -> None:
    bad = np.argwhere(~np.isfinite(values))
    if len(bad):
        r, c = bad[0]
        raise ValueError(f"{source}: row {rows[r]}, column {columns[c]}: {values[r, c]} is not a number")


def _check_radians(angles: np.ndarray, source, columns, rows) -> None:
    """Angles ``(n, k)`` in radians never exceed pi; larger ones are almost surely degrees."""
    big = np.argwhere(np.abs(angles) > _MAX_ABS_RAD)
    if len(big):
        r, c = big[0]
        raise ValueError(
            f"{source}: row {rows[r]}, column {columns[c]}: {angles[r, c]:g} is more than pi; "
            f"the angles look like degrees (read them with units='deg')"
        )


def _unit_factor(units: str) -> float:
    if units not in ("rad", "deg"):
        raise ValueError(f"units must be 'rad' or 'deg', got {units!r}")
    return 1.0 if units == "rad" else np.pi / 180.0


def _numbers(rows: list[list[str]], line_numbers: list[int], source, columns) -> np.ndarray:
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


def _read_lines(path: Path) -> list[tuple[int, str]]:
    """Non-empty, non-comment lines with their 1-based line numbers."""
    try:
        text = path.read_text()
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text file ({exc})") from exc
    lines = [(i + 1, line) for i, line in enumerate(text.splitlines())]
    return [(i, line) for i, line in lines if line.strip() and not line.lstrip().startswith("#")]


# -- text26 -------------------------------------------------------------------------------------


def read_text26(
    path, *, flexion_sign: float = -1.0, abduction_sign: float = 1.0, units: str = "rad", clip=False, model=None
) -> PostureSet:
    """A whitespace table of 26 columns: 6 pose values, then the 20 angles.

    ``flexion_sign`` and ``abduction_sign`` multiply the file's flexion and abduction columns
    (the common files store flexion negative); the pose columns are kept as they are.
    """
    path = Path(path)
    lines = _read_lines(path)
    if not lines:
        raise ValueError(f"{path}: no postures in the file")
    rows = [line.split() for _, line in lines]
    numbers = [i for i, _ in lines]
    for (i, _), row in zip(lines, rows, strict=True):
        if len(row) != N_POSE + N_POSTURE:
            raise ValueError(f"{path}: row {i} has {len(row)} columns, expected 26 (6 pose values and 20 angles)")
    values = _numbers(rows, numbers, path, _TEXT26_COLUMNS)
    _check_finite(values, path, _TEXT26_COLUMNS, numbers)
    angles = values[:, N_POSE:] * np.where(_ABD, abduction_sign, flexion_sign)
    if units == "rad":
        _check_radians(angles, path, _TEXT26_COLUMNS[N_POSE:], numbers)
    angles = angles * _unit_factor(units)
    note = f"flexion sign {flexion_sign:+g}, abduction sign {abduction_sign:+g}"
    return _finish(angles, str(path), "text26", clip, model, pose=values[:, :N_POSE], notes=(note,))


# -- the project's CSV --------------------------------------------------------------------------


def read_csv(path, *, units: str = "rad", clip=False, model=None) -> PostureSet:
    """A CSV with a header naming the 20 posture columns (and optionally frame, tx .. rz)."""
    path = Path(path)
    try:
        table = list(csv.reader(io.StringIO(path.read_text())))
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text file ({exc})") from exc
    if not table:
        raise ValueError(f"{path}: empty file")
    header = [name.strip() for name in table[0]]
    missing = [name for name in POSTURE_NAMES if name not in header]
    if missing:
        raise ValueError(f"{path}: header lacks the posture columns {', '.join(missing)}")
    has_pose = all(name in header for name in POSE_NAMES)
    wanted = (["frame"] if "frame" in header else []) + (list(POSE_NAMES) if has_pose else []) + list(POSTURE_NAMES)
    index = [header.index(name) for name in wanted]
    rows, numbers = [], []
    for i, row in enumerate(table[1:], start=2):
        if not any(cell.strip() for cell in row):
            continue
        if len(row) != len(header):
            raise ValueError(f"{path}: row {i} has {len(row)} columns, the header {len(header)}")
        rows.append([row[j].strip() for j in index])
        numbers.append(i)
    if not rows:
        raise ValueError(f"{path}: no postures in the file")
    values = _numbers(rows, numbers, path, wanted)
    _check_finite(values, path, wanted, numbers)
    angles = values[:, -N_POSTURE:]
    if units == "rad":
        _check_radians(angles, path, POSTURE_NAMES, numbers)
    frames = values[:, 0].astype(np.int64) if wanted[0] == "frame" else None
    pose = values[:, -N_POSTURE - N_POSE : -N_POSTURE] if has_pose else None
    return _finish(angles * _unit_factor(units), str(path), "csv", clip, model, pose=pose, frames=frames)


def write_csv(path, postures: np.ndarray, pose: np.ndarray | None = None, frames: np.ndarray | None = None) -> None:
    """Write postures in the project's layout ``frame, tx, ty, tz, rx, ry, rz, <20 angles>``.

    Parameters
    ----------
    postures : ndarray, shape (n, 20)
        Angles (rad).
    pose : ndarray, shape (n, 6), optional
        Zeros when absent.
    frames : ndarray of int, shape (n,), optional
        ``0 .. n-1`` when absent.

    Floats are written with the shortest representation that reads back exactly.
    """
    postures = np.asarray(postures, dtype=np.float64)
    if postures.ndim != 2 or postures.shape[1] != N_POSTURE:
        raise ValueError(f"postures must have shape (n, {N_POSTURE}), got {postures.shape}")
    n = len(postures)
    pose = np.zeros((n, N_POSE)) if pose is None else np.asarray(pose, dtype=np.float64)
    frames = np.arange(n) if frames is None else np.asarray(frames)
    if pose.shape != (n, N_POSE) or frames.shape != (n,):
        raise ValueError(f"pose must have shape ({n}, 6) and frames ({n},), got {pose.shape} and {frames.shape}")
    lines = [",".join(("frame",) + POSE_NAMES + POSTURE_NAMES)]
    for f, p, a in zip(frames.tolist(), pose.tolist(), postures.tolist(), strict=True):
        lines.append(",".join([str(int(f))] + [repr(x) for x in p + a]))
    Path(path).write_text("\n".join(lines) + "\n")


# -- data gloves --------------------------------------------------------------------------------


def read_glove(
    path,
    column_map: Mapping[str, int | str | tuple],
    *,
    variable: str | None = None,
    units: str = "rad",
    clip=False,
    model=None,
) -> PostureSet:
    """A data-glove matrix (``.mat`` or a text table) mapped onto the 20 angles.

    Parameters
    ----------
    column_map : mapping
        ``{posture name: column}``, a column being a 0-based index, a header name (text files
        with a header), or ``(column, gain)`` / ``(column, gain, offset)`` for
        ``angle = gain * value + offset``. Angles left out of the map are zero.
    variable : str, optional
        The ``.mat`` variable; by default the only 2-D numeric one.
    units : ``"rad"`` or ``"deg"``
        Units of the calibrated angles.
    """
    path = Path(path)
    if path.suffix.lower() == ".mat":
        values, header, numbers = _mat_matrix(path, variable), None, None
    else:
        values, header, numbers = _text_matrix(path)
    numbers = list(range(1, len(values) + 1)) if numbers is None else numbers
    angles = np.zeros((len(values), N_POSTURE))
    names = []
    for name, spec in column_map.items():
        if name not in POSTURE_NAMES:
            raise ValueError(f"{path}: column map names {name!r}, which is not one of {', '.join(POSTURE_NAMES)}")
        spec = tuple(spec) if isinstance(spec, tuple | list) else (spec,)
        if not 1 <= len(spec) <= 3:
            raise ValueError(f"{path}: column map entry for {name} must be column, (column, gain) or (.., offset)")
        column, gain, offset = spec + (1.0, 0.0)[len(spec) - 1 :]
        if isinstance(column, str) and not column.lstrip("-").isdigit():
            if header is None or column not in header:
                raise ValueError(f"{path}: column map refers to column {column!r}, which the file does not name")
            column = header.index(column)
        column = int(column)
        if not 0 <= column < values.shape[1]:
            raise ValueError(f"{path}: column map uses column {column} for {name}, the file has {values.shape[1]}")
        _check_finite(values[:, column : column + 1], path, [f"{column} (mapped to {name})"], numbers)
        angles[:, POSTURE_NAMES.index(name)] = gain * values[:, column] + offset
        names.append(name)
    if not names:
        raise ValueError(f"{path}: the column map is empty")
    if units == "rad":
        _check_radians(angles, path, POSTURE_NAMES, numbers)
    unmapped = [n for n in POSTURE_NAMES if n not in names]
    notes = (f"not in the column map, set to zero: {', '.join(unmapped)}",) if unmapped else ()
    return _finish(angles * _unit_factor(units), str(path), "glove", clip, model, notes=notes)


def _mat_matrix(path: Path, variable: str | None) -> np.ndarray:
    from scipy.io import loadmat

    try:
        data = loadmat(str(path))
    except (ValueError, TypeError, NotImplementedError) as exc:
        raise ValueError(f"{path}: cannot read the .mat file ({exc})") from exc
    candidates = {
        k: v for k, v in data.items() if not k.startswith("__") and isinstance(v, np.ndarray) and v.ndim == 2
        and np.issubdtype(v.dtype, np.number)
    }  # fmt: skip
    if variable is None:
        if len(candidates) != 1:
            raise ValueError(f"{path}: name the glove matrix (variable=...) among {sorted(candidates)}")
        variable = next(iter(candidates))
    if variable not in candidates:
        raise ValueError(f"{path}: no 2-D numeric variable {variable!r}; found {sorted(candidates)}")
    return np.asarray(candidates[variable], dtype=np.float64)


def _text_matrix(path: Path):
    lines = _read_lines(path)
    if not lines:
        raise ValueError(f"{path}: no data in the file")
    comma = "," in lines[0][1]
    rows = [[t.strip() for t in (line.split(",") if comma else line.split())] for _, line in lines]
    header = None
    try:
        [float(t) for t in rows[0]]
    except ValueError:
        header, rows, lines = rows[0], rows[1:], lines[1:]
    width = len(header) if header else len(rows[0])
    for (i, _), row in zip(lines, rows, strict=True):
        if len(row) != width:
            raise ValueError(f"{path}: row {i} has {len(row)} columns, expected {width}")
    numbers = [i for i, _ in lines]
    return _numbers(rows, numbers, path, header or [str(c) for c in range(width)]), header, numbers
