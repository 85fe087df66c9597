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
            (see :func:`read_bvh`).
``glove``   data-glove matrices (``.mat`` via SciPy, or CSV / whitespace text) with a column
            map ``{posture name: column}`` and optional gains and offsets.
"""

from __future__ import annotations

import csv
import io
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handik.hand.layout import FINGERS, JOINT_NAMES, N_POSE, N_POSTURE, POSE_NAMES, POSTURE_NAMES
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
    :func:`read_csv`, :func:`read_bvh`, :func:`read_glove`, or
    :func:`handik.synergy.corpus.default_corpus`. ``clip`` clips into ``model``'s joint limits
    (default :meth:`HandModel.default`), which are also what ``outside_limits`` counts against.
    """
    format = resolve_format(source, format, glove="column_map" in options)
    if format == "default":
        from handik.synergy.corpus import default_corpus

        return _finish(np.array(default_corpus(**options).postures), "default", "default", clip, model)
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


# -- BVH ----------------------------------------------------------------------------------------

_BVH_NAME = re.compile(r"(?:^|[^a-z])(thumb|index|middle|ring|pinky|little)[^a-z]*(cmc|tm|mcp|pip|dip|ip)(?:[^a-z]|$)")
_DIGIT_JOINTS = {f: ("cmc", "mcp", "ip") if f == "thumb" else ("mcp", "pip", "dip") for f in FINGERS}
_AXIS = {"x": 0, "y": 1, "z": 2}


@dataclass
class _BvhJoint:
    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...] = ()
    first: int = 0  # column of its first channel in a frame row


def read_bvh(
    path,
    *,
    handedness: str = "right",
    rest_frame: int | None = None,
    joint_map: Mapping[str, str] | None = None,
    clip=False,
    model=None,
) -> PostureSet:
    """Hand motion capture in BVH: joint rotations -> flexion and abduction.

    Joints map to the model by name (``THUMB_CMC``, ``R_INDEX_MCP``, ``INDEX_PIP_FE``; ``LITTLE``
    reads as pinky, ``TM`` as CMC) or through ``joint_map`` ``{BVH joint: model joint}`` (model
    joint names as in :data:`handik.hand.layout.JOINT_NAMES`). Several BVH joints that map to one
    model joint (``INDEX_MCP_AA`` then ``INDEX_MCP_FE``) are composed in chain order; unmapped
    joints between two mapped ones count towards the child.

    Each joint's rotation relative to its rest pose (all channels zero, or frame ``rest_frame``,
    0-based; the rest pose is taken as the flat hand) is expressed in an anatomical frame:
    x along the bone, z the dorsal palm normal, y radial. The hand frame is the best fit
    (Kabsch) of the model's knuckle directions to the rest skeleton's; the thumb keeps the
    model's rest orientation. Base joints decompose as ``Rz(abduction) Ry(flexion)``, the others
    as ``Ry(flexion)``; rotation outside a joint's degrees of freedom is dropped (and noted).
    """
    path = Path(path)
    if handedness not in ("right", "left"):
        raise ValueError(f"handedness must be 'right' or 'left', got {handedness!r}")
    joints, motion = _parse_bvh(path)
    if rest_frame is not None and not 0 <= rest_frame < len(motion):
        raise ValueError(f"{path}: rest_frame {rest_frame} is outside the {len(motion)} frames")
    rest_row = np.zeros((1, motion.shape[1])) if rest_frame is None else motion[rest_frame : rest_frame + 1]
    G, G0, p0 = _bvh_globals(joints, motion), *_bvh_rest(joints, rest_row)
    groups = _bvh_groups(path, joints, joint_map or {})
    bases = [groups[f"{f}_{_DIGIT_JOINTS[f][0]}"][0] for f in FINGERS if f"{f}_{_DIGIT_JOINTS[f][0]}" in groups]
    if len(bases) < 3:
        raise ValueError(f"{path}: needs the base joints of at least three digits to find the palm, found {len(bases)}")
    root = _common_ancestor(joints, [joints[b].parent for b in bases])
    right = HandModel.default()
    base_index = {f: right.joint_names.index(f"{f}_{_DIGIT_JOINTS[f][0]}") for f in FINGERS}
    present = [f for f in FINGERS if f"{f}_{_DIGIT_JOINTS[f][0]}" in groups]
    knuckles_model = np.array([right.offsets[base_index[f]] for f in present])
    knuckles = np.array([p0[groups[f"{f}_{_DIGIT_JOINTS[f][0]}"][0]] for f in present]) - p0[root]
    H = _kabsch(_unit(knuckles_model), _unit(knuckles), 1.0 if handedness == "right" else -1.0)
    angles = np.zeros((len(motion), N_POSTURE))
    notes, missing = [], []
    for f in FINGERS:
        A_prev, parent_end = H @ right.rest_rotations[base_index[f]], root
        for k, joint in enumerate(_DIGIT_JOINTS[f]):
            name = f"{f}_{joint}"
            if name not in groups:
                missing.append(name)
                parent_end = None
                continue
            if parent_end is None:
                raise ValueError(f"{path}: {name} is mapped but the joint before it on the {f} is not")
            group = groups[name]
            if parent_end not in _ancestors(joints, group[0]):
                raise ValueError(f"{path}: {joints[group[0]].name} does not descend from {joints[parent_end].name}")
            bone = _bone_direction(joints, p0, group)
            A = A_prev if bone is None else _align(A_prev[:, 0], bone) @ A_prev
            a = G0[group[-1]].T @ A  # anatomical frame in the BVH joint's own frame
            L0 = G0[parent_end].T @ G0[group[-1]]
            L = np.swapaxes(G[:, parent_end], -1, -2) @ G[:, group[-1]]
            Q = a.T @ L0.T @ L @ a
            abd, flex, dropped = _decompose(Q, base=k == 0)
            columns = [p for p in POSTURE_NAMES if p.startswith(f + "_")]
            if k == 0:
                angles[:, POSTURE_NAMES.index(columns[0])] = abd
            angles[:, POSTURE_NAMES.index(columns[1 + k])] = flex
            if dropped.max() > np.radians(5.0):
                notes.append(f"{name}: up to {np.degrees(dropped.max()):.1f} deg of rotation outside its DoFs dropped")
            A_prev, parent_end = A, group[-1]
    if missing:
        notes.append(f"no BVH joint for {', '.join(missing)}; their angles are zero")
    return _finish(angles, str(path), "bvh", clip, model, frames=np.arange(len(motion)), notes=notes)


def _parse_bvh(path: Path):
    try:
        text = path.read_text()
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text file ({exc})") from exc
    head, sep, tail = text.partition("MOTION")
    tokens = head.split()
    if not sep or not tokens or tokens[0] != "HIERARCHY":
        raise ValueError(f"{path}: not a BVH file (expected HIERARCHY ... MOTION)")
    joints: list[_BvhJoint] = []
    stack: list[int] = []
    pending, n_channels, i = None, 0, 1
    try:
        while i < len(tokens):
            t = tokens[i]
            if t in ("ROOT", "JOINT", "End"):
                pending = tokens[i + 1] if t != "End" else f"{joints[stack[-1]].name}_end_site"
                i += 2
            elif t == "{":
                joints.append(_BvhJoint(pending, stack[-1] if stack else -1, np.zeros(3)))
                stack.append(len(joints) - 1)
                i += 1
            elif t == "}":
                stack.pop()
                i += 1
            elif t == "OFFSET":
                joints[stack[-1]].offset = np.array(tokens[i + 1 : i + 4], dtype=np.float64)
                i += 4
            elif t == "CHANNELS":
                k = int(tokens[i + 1])
                joints[stack[-1]].channels = tuple(c.lower() for c in tokens[i + 2 : i + 2 + k])
                joints[stack[-1]].first = n_channels
                n_channels += k
                i += 2 + k
            else:
                raise ValueError(f"unexpected {t!r} in the HIERARCHY")
    except (IndexError, ValueError) as exc:
        raise ValueError(f"{path}: malformed BVH hierarchy ({exc})") from exc
    lines = [(n, line.split()) for n, line in enumerate(tail.splitlines(), start=head.count("\n") + 1) if line.strip()]
    try:
        if lines[0][1][0].lower() != "frames:":
            raise ValueError
        n_frames = int(lines[0][1][1])
    except (IndexError, ValueError):
        raise ValueError(f"{path}: expected 'Frames: N' after MOTION") from None
    rows = lines[2:]
    if len(rows) != n_frames:
        raise ValueError(f"{path}: 'Frames: {n_frames}' but {len(rows)} frames follow")
    for k, (n, row) in enumerate(rows):
        if len(row) != n_channels:
            raise ValueError(f"{path}: frame {k + 1} (line {n}) has {len(row)} values, expected {n_channels} channels")
    channel_names = [f"{j.name}.{c}" for j in joints for c in j.channels]
    values = _numbers([r for _, r in rows], [n for n, _ in rows], path, channel_names)
    _check_finite(values, path, channel_names, [n for n, _ in rows])
    return joints, values


def _local_rotations(joints, motion: np.ndarray) -> np.ndarray:
    """``(F, J, 3, 3)`` local rotations; BVH composes a joint's rotation channels in listed order."""
    R = np.tile(np.eye(3), (len(motion), len(joints), 1, 1))
    for j, joint in enumerate(joints):
        for c, channel in enumerate(joint.channels):
            if channel.endswith("rotation"):
                R[:, j] = R[:, j] @ _axis_rotation(_AXIS[channel[0]], np.radians(motion[:, joint.first + c]))
    return R


def _bvh_globals(joints, motion):
    L = _local_rotations(joints, motion)
    G = np.empty_like(L)
    for j, joint in enumerate(joints):
        G[:, j] = L[:, j] if joint.parent < 0 else G[:, joint.parent] @ L[:, j]
    return G


def _bvh_rest(joints, rest_row):
    """Global rotations ``(J, 3, 3)`` and positions ``(J, 3)`` of the rest pose."""
    G = _bvh_globals(joints, rest_row)[0]
    p = np.zeros((len(joints), 3))
    for j, joint in enumerate(joints):
        local = joint.offset.copy()
        for c, channel in enumerate(joint.channels):
            if channel.endswith("position"):
                local[_AXIS[channel[0]]] += rest_row[0, joint.first + c]
        p[j] = local if joint.parent < 0 else p[joint.parent] + G[joint.parent] @ local
    return G, p


def _bvh_groups(path, joints, joint_map) -> dict[str, list[int]]:
    groups: dict[str, list[int]] = {}
    for j, joint in enumerate(joints):
        target = joint_map.get(joint.name)
        if target is None:
            match = _BVH_NAME.search(joint.name.lower())
            if match is None or joint.name.endswith("_end_site"):
                continue
            digit, kind = match.groups()
            target = f"{'pinky' if digit == 'little' else digit}_{'cmc' if kind == 'tm' else kind}"
        if target not in JOINT_NAMES[1:]:
            raise ValueError(f"{path}: BVH joint {joint.name!r} maps to {target!r}, not a joint of the model")
        group = groups.setdefault(target, [])
        if group and group[-1] not in _ancestors(joints, j):
            raise ValueError(f"{path}: {joints[group[-1]].name} and {joint.name} map to {target} but are not one chain")
        group.append(j)
    if not groups:
        raise ValueError(f"{path}: no BVH joint maps to a hand joint (name them like INDEX_MCP or pass joint_map)")
    return groups


def _ancestors(joints, j: int) -> list[int]:
    out = []
    while j >= 0:
        j = joints[j].parent
        out.append(j)
    return out[:-1]


def _common_ancestor(joints, candidates: list[int]) -> int:
    chains = [[c, *_ancestors(joints, c)] for c in candidates]
    common = [j for j in chains[0] if all(j in chain for chain in chains[1:])]
    if not common:
        raise ValueError("the digits' base joints have no common parent joint (the hand)")
    return common[0]


def _bone_direction(joints, p0, group) -> np.ndarray | None:
    """Unit direction from the group's joint centre to the next joint at another position."""
    start, j = p0[group[0]], group[-1]
    scale = max(float(np.linalg.norm(p0 - p0[0], axis=1).max()), 1e-12)
    while True:
        children = [c for c, joint in enumerate(joints) if joint.parent == j]
        if not children:
            return None
        j = children[0]
        d = p0[j] - start
        if np.linalg.norm(d) > 1e-9 * scale:
            return d / np.linalg.norm(d)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _kabsch(model_dirs: np.ndarray, data_dirs: np.ndarray, det: float) -> np.ndarray:
    """Orthogonal ``H`` with determinant ``det`` minimising ``sum |data - H model|^2``."""
    U, _, Vt = np.linalg.svd(data_dirs.T @ model_dirs)
    D = np.diag([1.0, 1.0, det * np.linalg.det(U) * np.linalg.det(Vt)])
    return U @ D @ Vt


def _align(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation taking unit ``u`` to unit ``v``."""
    w, c = np.cross(u, v), float(u @ v)
    s2 = float(w @ w)
    if s2 < 1e-24:
        if c > 0:
            return np.eye(3)
        raise ValueError("a BVH bone points opposite to the model's digit direction")
    K = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    return np.eye(3) + K + K @ K * ((1.0 - c) / s2)


def _axis_rotation(axis: int, angle: np.ndarray) -> np.ndarray:
    """Rotations ``(..., 3, 3)`` by ``angle (...)`` about coordinate axis 0, 1 or 2."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(np.shape(angle) + (3, 3))
    i, j = (axis + 1) % 3, (axis + 2) % 3
    R[..., axis, axis] = 1.0
    R[..., i, i], R[..., j, j], R[..., i, j], R[..., j, i] = c, c, -s, s
    return R


def _decompose(Q: np.ndarray, base: bool):
    """``Q (F, 3, 3)`` -> abduction, flexion, dropped rotation angle (rad), each ``(F,)``.

    ``Q = Rz(abd) Ry(flex)`` for base joints (``Q e_y = Rz(abd) e_y`` fixes abd for any flexion),
    ``Ry(flex)`` otherwise; flexion is the rotation's projection on y, valid past 90 degrees.
    """
    abd = np.arctan2(-Q[:, 0, 1], Q[:, 1, 1]) if base else np.zeros(len(Q))
    Qy = np.swapaxes(_axis_rotation(2, abd), -1, -2) @ Q
    flex = np.arctan2(Qy[:, 0, 2] - Qy[:, 2, 0], Qy[:, 0, 0] + Qy[:, 2, 2])
    rest = np.swapaxes(_axis_rotation(1, flex), -1, -2) @ Qy
    dropped = np.arccos(np.clip((np.trace(rest, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0))
    return abd, flex, dropped
