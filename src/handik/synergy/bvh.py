"""Hand motion-capture BVH files into the 20-angle posture layout.

Joint names such as ``THUMB_CMC``, ``INDEX_MCP`` or ``INDEX_PIP_FE`` are mapped to the digits'
joints; each joint's Euler channels become a rotation relative to its rest pose, and that
rotation is decomposed into flexion and abduction in the model's joint frames.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from handik.files import read_text
from handik.geometry.rotations import rotation_angle
from handik.hand.layout import FINGERS, JOINT_NAMES, N_POSTURE, POSTURE_NAMES
from handik.hand.model import HandModel
from handik.synergy.table import PostureSet, check_finite, finish, parse_numbers

# -- BVH ----------------------------------------------------------------------------------------

_BVH_NAME = re.compile(r"(?:^|[^a-z])(thumb|index|middle|ring|pinky|little)[^a-z]*(cmc|tm|mcp|pip|dip|ip)(?:[^a-z]|$)")
_DIGIT_JOINTS = {f: ("cmc", "mcp", "ip") if f == "thumb" else ("mcp", "pip", "dip") for f in FINGERS}
_AXIS = {"x": 0, "y": 1, "z": 2}
_CHANNELS = tuple(f"{axis}{kind}" for kind in ("position", "rotation") for axis in _AXIS)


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
    return finish(angles, str(path), "bvh", clip, model, frames=np.arange(len(motion)), notes=notes)


def _parse_bvh(path: Path):
    text = read_text(path, "BVH file")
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
                listed = tokens[i + 2 : i + 2 + k]
                unknown = [c for c in listed if c.lower() not in _CHANNELS]
                if unknown:
                    raise ValueError(f"joint {joints[stack[-1]].name}: unknown channel {unknown[0]!r} "
                                     "(expected Xposition .. Zrotation)")  # fmt: skip
                if k < 0 or len(listed) != k:
                    raise ValueError(f"joint {joints[stack[-1]].name}: CHANNELS {k} but {len(listed)} listed")
                joints[stack[-1]].channels = tuple(c.lower() for c in listed)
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
    if n_frames < 1:
        raise ValueError(f"{path}: 'Frames: {n_frames}': the file holds no motion")
    if not joints:
        raise ValueError(f"{path}: the HIERARCHY has no joints")
    rows = lines[2:]
    if len(rows) != n_frames:
        raise ValueError(f"{path}: 'Frames: {n_frames}' but {len(rows)} frames follow")
    for k, (n, row) in enumerate(rows):
        if len(row) != n_channels:
            raise ValueError(f"{path}: frame {k + 1} (line {n}) has {len(row)} values, expected {n_channels} channels")
    channel_names = [f"{j.name}.{c}" for j in joints for c in j.channels]
    values = parse_numbers([r for _, r in rows], [n for n, _ in rows], path, channel_names)
    check_finite(values, path, channel_names, [n for n, _ in rows])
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
    dropped = rotation_angle(rest)
    return abd, flex, dropped
