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

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from handik.files import check_regular
from handik.hand.layout import N_POSE, N_POSTURE, POSE_NAMES, POSTURE_NAMES
from handik.io.pose_csv import read_pose_csv
from handik.synergy.bvh import read_bvh
from handik.synergy.corpus import default_corpus
from handik.synergy.table import (
    PostureSet,
    check_finite,
    check_radians,
    finish,
    parse_numbers,
    read_lines,
    unit_factor,
)

FORMATS = ("auto", "text26", "csv", "bvh", "glove")
_ABD = np.array([name.endswith("_abd") for name in POSTURE_NAMES])
_TEXT26_COLUMNS = tuple(f"{i + 1} ({name})" for i, name in enumerate(POSE_NAMES + POSTURE_NAMES))  # 1-based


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
        return finish(np.array(default_corpus(**options).postures), "default", "default", clip, model)
    reader = {"text26": read_text26, "csv": read_csv, "bvh": read_bvh, "glove": read_glove}[format]
    return reader(Path(source), clip=clip, model=model, **options)


# -- text26 -------------------------------------------------------------------------------------


def read_text26(
    path, *, flexion_sign: float = -1.0, abduction_sign: float = 1.0, units: str = "rad", clip=False, model=None
) -> PostureSet:
    """A whitespace table of 26 columns: 6 pose values, then the 20 angles.

    ``flexion_sign`` and ``abduction_sign`` multiply the file's flexion and abduction columns
    (the common files store flexion negative); the pose columns are kept as they are.
    """
    path = Path(path)
    lines = read_lines(path)
    if not lines:
        raise ValueError(f"{path}: no postures in the file")
    rows = [line.split() for _, line in lines]
    numbers = [i for i, _ in lines]
    for (i, _), row in zip(lines, rows, strict=True):
        if len(row) != N_POSE + N_POSTURE:
            raise ValueError(f"{path}: row {i} has {len(row)} columns, expected 26 (6 pose values and 20 angles)")
    values = parse_numbers(rows, numbers, path, _TEXT26_COLUMNS)
    check_finite(values, path, _TEXT26_COLUMNS, numbers)
    angles = values[:, N_POSE:] * np.where(_ABD, abduction_sign, flexion_sign)
    if units == "rad":
        check_radians(angles, path, _TEXT26_COLUMNS[N_POSE:], numbers)
    angles = angles * unit_factor(units)
    note = f"flexion sign {flexion_sign:+g}, abduction sign {abduction_sign:+g}"
    return finish(angles, str(path), "text26", clip, model, pose=values[:, :N_POSE], notes=(note,))


# -- the project's CSV --------------------------------------------------------------------------


def read_csv(path, *, units: str = "rad", clip=False, model=None) -> PostureSet:
    """A pose CSV (:func:`handik.io.pose_csv.read_pose_csv`): a header naming the 20 posture
    columns, optionally ``frame`` and ``tx .. rz``; other columns (status, errors) are ignored."""
    table = read_pose_csv(path, require=())
    if units == "rad":
        check_radians(table.postures, path, POSTURE_NAMES, table.lines)
    postures = table.postures * unit_factor(units)
    return finish(postures, str(path), "csv", clip, model, pose=table.pose, frames=table.frames)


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
        check_finite(values[:, column : column + 1], path, [f"{column} (mapped to {name})"], numbers)
        angles[:, POSTURE_NAMES.index(name)] = gain * values[:, column] + offset
        names.append(name)
    if not names:
        raise ValueError(f"{path}: the column map is empty")
    if units == "rad":
        check_radians(angles, path, POSTURE_NAMES, numbers)
    unmapped = [n for n in POSTURE_NAMES if n not in names]
    notes = (f"not in the column map, set to zero: {', '.join(unmapped)}",) if unmapped else ()
    return finish(angles * unit_factor(units), str(path), "glove", clip, model, notes=notes)


def _mat_matrix(path: Path, variable: str | None) -> np.ndarray:
    from scipy.io import loadmat

    check_regular(path, ".mat")
    try:
        data = loadmat(str(path))
    except MemoryError:
        raise ValueError(f"{path}: cannot read the .mat file (it declares more data than fits in memory)") from None
    except Exception as exc:  # SciPy's MatReadError, ValueError, OSError, zlib errors: all damage in the file
        raise ValueError(f"{path}: cannot read the .mat file ({exc or type(exc).__name__})") from exc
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
    lines = read_lines(path)
    if not lines:
        raise ValueError(f"{path}: no data in the file")
    comma = "," in lines[0][1]
    rows = [[t.strip() for t in (line.split(",") if comma else line.split())] for _, line in lines]
    header = None
    try:
        [float(t) for t in rows[0]]
    except ValueError:
        header, rows, lines = rows[0], rows[1:], lines[1:]
    if not rows:
        raise ValueError(f"{path}: a header and no data rows")
    width = len(header) if header else len(rows[0])
    for (i, _), row in zip(lines, rows, strict=True):
        if len(row) != width:
            raise ValueError(f"{path}: row {i} has {len(row)} columns, expected {width}")
    numbers = [i for i, _ in lines]
    return parse_numbers(rows, numbers, path, header or [str(c) for c in range(width)]), header, numbers
