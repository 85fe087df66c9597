"""Tracked motion as BVH (Biovision Hierarchy), the skeleton-animation format that animation tools import.

The file
--------
- ``HIERARCHY``: ``ROOT wrist`` with ``CHANNELS 6 Xposition Yposition Zposition Zrotation
  Xrotation Yrotation``, then one ``JOINT`` per model joint (:data:`handik.hand.layout.JOINT_NAMES`,
  parents before children) with ``CHANNELS 3 Zrotation Xrotation Yrotation``, and an ``End Site``
  at each fingertip (the tip keypoint of :mod:`handik.hand.keypoints`). Every ``OFFSET`` is the
  joint's origin in its parent's frame, the model's scaled offsets in ``length_unit``
  (centimetres by default, which most animation tools assume; ``"m"`` and ``"mm"`` also work).
- ``MOTION``: one row per frame, ``Frame Time`` the recording's frame interval in seconds.

Channels
--------
BVH composes a joint's rotation channels in the order listed, each about the joint's own
(already rotated) axes: ``Zrotation a Xrotation b Yrotation c`` is ``Rz(a) @ Rx(b) @ Ry(c)``
(degrees). That product is exactly the model's ``parent_from_joint`` rotation, rest rotation
times degree-of-freedom rotations (see :mod:`handik.hand.model`), so the rest orientation of each
digit is inside its channels and the offsets carry no rotation. Z-X-Y suits the hand: a finger's
base joint turns about z (abduction) and then y (flexion), so its ``Xrotation`` stays 0 and
the angles are ``rest + abduction`` and ``flexion``; gimbal lock (``Xrotation`` = +-90 degrees)
can only occur at the thumb's base or the root, and the decomposition stays exact there.

The root carries ``theta``'s pose: position ``theta[0:3]`` and rotation ``camera_from_hand``,
in the camera frame (x right, y down, z forward) or, with ``y_up=True``, in the y-up frame that
is the camera frame turned 180 degrees about its x axis (x right, y up, z towards the viewer).

Frames without a hand
---------------------
A frame whose ``theta`` is not all finite repeats the last finite pose; before the first one it
is the model's zero pose (``HandModel.zero_pose()``: the flat hand 0.5 m in front of the camera,
palm towards it). Every frame thus has a row, so rows stay in step with the recording's frames.

Interrupted runs
----------------
Each row is written as it comes, and the ``Frames:`` count (a fixed-width field, padded with
spaces) is updated after it and flushed, so a killed run leaves a valid BVH of every finished
frame. Only if the process dies in the microseconds between writing a row and updating the
count does the file hold one row more than ``Frames:`` says (readers that trust the count, such
as Blender's, then ignore that row).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from handik.geometry.rotations import rotvec_to_matrix
from handik.hand.kinematics import forward_kinematics
from handik.hand.layout import FINGERS, N_PARAMS
from handik.hand.model import HandModel

ROOT_CHANNELS: tuple[str, ...] = ("Xposition", "Yposition", "Zposition", "Zrotation", "Xrotation", "Yrotation")
JOINT_CHANNELS: tuple[str, ...] = ("Zrotation", "Xrotation", "Yrotation")
EULER_ORDER = "ZXY"  # the rotation channels' order, intrinsic: R = Rz @ Rx @ Ry
LENGTH_UNITS: dict[str, float] = {"m": 1.0, "cm": 100.0, "mm": 1000.0}  # BVH length units per metre

# The y-up frame of ``y_up=True``: the camera frame turned 180 degrees about its x axis.
YUP_FROM_CAMERA = np.diag([1.0, -1.0, -1.0])

_COUNT_WIDTH = 12  # characters of the patched ``Frames:`` field: enough for any recording


def euler_zxy_deg(R: np.ndarray) -> np.ndarray:
    """Z-X-Y Euler angles (degrees) with ``R = Rz(z) @ Rx(x) @ Ry(y)``.

    Parameters
    ----------
    R : ndarray, shape (..., 3, 3)
        Rotation matrices.

    Returns
    -------
    ndarray, shape (..., 3)
        ``(z, x, y)`` in degrees, the order of :data:`JOINT_CHANNELS`; ``x`` in [-90, 90], the
        others in (-180, 180]. At gimbal lock (``x`` = +-90) ``y`` is 0 and ``z`` carries the
        whole remaining turn, so the product reproduces ``R`` to rounding everywhere.
    """
    R = np.asarray(R, dtype=np.float64)
    # Rz(z) Rx(x) Ry(y) has third row (-cos x sin y, sin x, cos x cos y). atan2 with cos x from
    # the hypot keeps x accurate near +-90 degrees, where arcsin(sin x) loses half the digits.
    x = np.arctan2(R[..., 2, 1], np.hypot(R[..., 2, 0], R[..., 2, 2]))
    y = np.arctan2(-R[..., 2, 0], R[..., 2, 2])  # 0 at gimbal lock, where any y will do
    # z from what is left, R Ry(y)^T Rx(x)^T = Rz(z), rather than from R's second column: near
    # gimbal lock y is inaccurate, and z taken from the rest absorbs that error exactly.
    zeros = np.zeros_like(x)
    rest = R @ rotvec_to_matrix(np.stack([zeros, -y, zeros], -1)) @ rotvec_to_matrix(np.stack([-x, zeros, zeros], -1))
    z = np.arctan2(rest[..., 1, 0], rest[..., 0, 0])
    return np.degrees(np.stack([z, x, y], axis=-1))


def fingertip_offsets(model: HandModel) -> np.ndarray:
    """Fingertips in their distal joint's frame (m, scaled), thumb first; shape ``(5, 3)``.

    The tip is the far end of the distal capsule's surface along its axis, as in
    :func:`handik.hand.keypoints.keypoints`.
    """
    a = model.arrays
    tips = np.empty((len(FINGERS), 3))
    for f, finger in enumerate(FINGERS):
        s = model.segment_names.index(f"{finger}_dp")
        axis = a.segment_ends[s] - a.segment_starts[s]
        tips[f] = a.segment_ends[s] + a.segment_radii[s] * axis / np.linalg.norm(axis)
    return tips


def bvh_hierarchy(model: HandModel, length_unit: str = "cm") -> str:
    """The ``HIERARCHY`` section for ``model`` (offsets in ``length_unit``), ending in a newline."""
    scale = _unit_scale(length_unit)
    a = model.arrays
    tips = zip(FINGERS, fingertip_offsets(model), strict=True)
    tip_of = {model.joint_names.index(_distal_joint(model, f)): t for f, t in tips}  # distal joint -> End Site
    lines = ["HIERARCHY"]

    def offset(v) -> str:
        return "OFFSET " + " ".join(_number(scale * float(c)) for c in v)

    def joint(j: int, depth: int) -> None:
        pad = "\t" * depth
        root = j == 0
        lines.append(f"{pad}{'ROOT' if root else 'JOINT'} {model.joint_names[j]}")
        lines.append(pad + "{")
        lines.append(f"{pad}\t{offset(np.zeros(3) if root else a.offsets[j])}")
        channels = ROOT_CHANNELS if root else JOINT_CHANNELS
        lines.append(f"{pad}\tCHANNELS {len(channels)} {' '.join(channels)}")
        for c in range(j + 1, len(a.parents)):
            if a.parents[c] == j:  # children by index: the order of bvh_joint_order
                joint(c, depth + 1)
        if j in tip_of:
            lines.extend([f"{pad}\tEnd Site", f"{pad}\t" + "{", f"{pad}\t\t{offset(tip_of[j])}", f"{pad}\t" + "}"])
        lines.append(pad + "}")

    joint(0, 0)
    return "\n".join(lines) + "\n"


def bvh_joint_order(model: HandModel) -> list[int]:
    """Joint indices in the order the hierarchy lists them (depth first, children by index).

    This is the order of the channels in every motion row; for the default hand it is simply
    0..15, since each digit's joints are consecutive.
    """
    parents = model.arrays.parents
    order: list[int] = []

    def visit(j: int) -> None:
        order.append(j)
        for c in range(j + 1, len(parents)):
            if parents[c] == j:
                visit(c)

    visit(0)
    return order


def bvh_motion_row(
    model: HandModel, theta: np.ndarray, length_unit: str = "cm", y_up: bool = False, frames: np.ndarray | None = None
) -> np.ndarray:
    """The channel values of one frame, in hierarchy order.

    Parameters
    ----------
    theta : ndarray, shape (26,)
        A finite pose.
    frames : ndarray, shape (16, 4, 4), optional
        Precomputed ``forward_kinematics(model, theta)``.

    Returns
    -------
    ndarray, shape (6 + 3 * 15,)
        Root position (``length_unit``) and root Z-X-Y angles (degrees), then each joint's Z-X-Y
        angles (degrees), joints in :func:`bvh_joint_order`.
    """
    if frames is None:
        frames = forward_kinematics(model, theta)
    R = frames[:, :3, :3]
    parents = model.arrays.parents
    # parent_from_joint = camera_from_parent^T @ camera_from_joint: rest times DoF rotations
    children = bvh_joint_order(model)[1:]
    local = np.swapaxes(R[parents[children]], -1, -2) @ R[children]
    root_rotation, root_position = R[0], frames[0, :3, 3]
    if y_up:
        root_rotation, root_position = YUP_FROM_CAMERA @ root_rotation, YUP_FROM_CAMERA @ root_position
    return np.concatenate(
        [
            _unit_scale(length_unit) * root_position,
            euler_zxy_deg(root_rotation),
            euler_zxy_deg(local).ravel(),
        ]
    )


class BVHWriter:
    """Writes tracked motion to a BVH file, one row per :meth:`write` (see the module docstring).

    Parameters
    ----------
    path : str or Path
    model : HandModel
        The tracked hand; the hierarchy's offsets are its scaled joint offsets.
    frame_time_s : float
        Seconds between frames (``1 / fps`` of the recording), written as ``Frame Time``.
    length_unit : {"cm", "m", "mm"}
        Unit of the offsets and the root position.
    y_up : bool
        Root in the y-up frame (camera frame turned 180 degrees about x) instead of the camera frame.

    Use as a context manager, or call :meth:`close`; the file is valid after every row anyway.
    """

    def __init__(
        self, path: str | Path, model: HandModel, frame_time_s: float, length_unit: str = "cm", y_up: bool = False
    ) -> None:
        if not (isinstance(frame_time_s, (int, float)) and math.isfinite(frame_time_s) and frame_time_s > 0):
            raise ValueError(f"BVH frame time must be a positive number of seconds, got {frame_time_s!r}")
        self.path = Path(path)
        self.model = model
        self.frame_time_s = float(frame_time_s)
        self.length_unit = length_unit
        self.y_up = bool(y_up)
        self.frames = 0
        self._last_theta = model.zero_pose()
        header = bvh_hierarchy(model, length_unit) + "MOTION\nFrames: "
        # binary mode: the count is patched in place by byte offset
        self._file = open(self.path, "wb")  # closed in close()
        self._file.write(header.encode("ascii"))
        self._count_at = self._file.tell()
        self._file.write(f"{self._count_field(0)}\nFrame Time: {self.frame_time_s:.9g}\n".encode("ascii"))
        self._file.flush()

    def write(self, theta: np.ndarray) -> None:
        """Append one frame; ``theta`` (26,) not all finite repeats the last finite pose."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.shape != (N_PARAMS,):
            raise ValueError(f"theta must have shape ({N_PARAMS},), got {theta.shape}")
        if np.all(np.isfinite(theta)):
            self._last_theta = theta.copy()
        values = bvh_motion_row(self.model, self._last_theta, self.length_unit, self.y_up)
        self._file.write((" ".join(_number(v) for v in values) + "\n").encode("ascii"))
        self.frames += 1
        self._file.flush()  # the row reaches the OS before the count that announces it
        self._patch_count()

    def close(self) -> None:
        if not self._file.closed:
            self._patch_count()
            self._file.close()

    def __enter__(self) -> BVHWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _count_field(self, n: int) -> str:
        text = str(n)
        if len(text) > _COUNT_WIDTH:
            raise ValueError(f"{self.path}: more than {10**_COUNT_WIDTH - 1} BVH frames")
        return text.ljust(_COUNT_WIDTH)

    def _patch_count(self) -> None:
        self._file.seek(self._count_at)
        self._file.write(self._count_field(self.frames).encode("ascii"))
        self._file.seek(0, 2)
        self._file.flush()


def _unit_scale(length_unit: str) -> float:
    try:
        return LENGTH_UNITS[length_unit]
    except KeyError:
        raise ValueError(f"BVH length unit must be one of {', '.join(LENGTH_UNITS)}, got {length_unit!r}") from None


def _distal_joint(model: HandModel, finger: str) -> str:
    """The joint the finger's distal capsule hangs on (``thumb_ip``, ``index_dip``, ...)."""
    return model.joint_names[int(model.segment_joints[model.segment_names.index(f"{finger}_dp")])]


def _number(v: float) -> str:
    # six decimals: 1e-6 degree (2e-8 rad) and 1e-6 cm, far below anything tracked; rounding
    # first and "+ 0.0" keep tiny negatives from printing as "-0.000000"
    return f"{round(float(v), 6) + 0.0:.6f}"
