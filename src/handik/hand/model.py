"""The capsule hand model: topology, parameter layout, joint limits, capsule sizes, JSON.

The model is constant configuration (pinocchio's *model*); per-frame state lives in the
kinematics results. Geometry is stored in each joint's local frame, unscaled; ``scale``
multiplies every length and radius.

Frames
------
The *hand frame* has its origin at the wrist joint centre. For a right hand: ``x`` points
distally (towards the middle finger's knuckle), ``y`` radially (towards the thumb), ``z``
dorsally (out of the back of the hand), so the palm faces ``-z``. Every finger joint rotates
about its local ``z`` for abduction (positive = towards the thumb side) and about its local
``y`` for flexion (positive = towards the palm). A left hand is the mirror image across the
hand's x-z plane: the same ``theta`` gives the mirrored posture, so flexion stays positive
towards the palm.

A joint ``j`` with parent ``p`` has ``parent_from_joint = Trans(offset_j) @ Rot(rest_j) @
Rot(axis_1, theta_1) @ Rot(axis_2, theta_2)`` for its (up to two) degrees of freedom in order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import NamedTuple

import numpy as np

from handik.files import read_json, write_json
from handik.geometry.rotations import matrix_to_rotvec, rotvec_to_matrix
from handik.hand.anthropometry import HAND_LENGTH_M, default_right_hand
from handik.hand.layout import FINGERS, JOINT_NAMES, N_JOINTS, N_PARAMS, N_POSE, PARAM_NAMES, POSTURE_NAMES

FORMAT_NAME = "handik-hand-model"
FORMAT_VERSION = 1
MIRROR = np.diag([1.0, -1.0, 1.0])  # reflection across the hand's x-z plane


class KinematicArrays(NamedTuple):
    """The model flattened into arrays for the numba kernels (scaled, float64/int64).

    Shapes: ``parents (16,)``, ``offsets (16, 3)``, ``rest_rotations (16, 3, 3)``,
    ``joint_dofs (16, 2)`` (theta indices, -1 where absent), ``dof_axes (26, 3)`` (local axes,
    rows of pose parameters unused), ``chain_dofs (16, 4)`` (theta indices of every posture DoF
    on the path from the wrist to the joint, -1 padded), ``segment_joints (S,)``,
    ``segment_starts, segment_ends (S, 3)`` in the joint frame, ``segment_radii (S,)``,
    ``lower, upper (26,)``.
    """

    parents: np.ndarray
    offsets: np.ndarray
    rest_rotations: np.ndarray
    joint_dofs: np.ndarray
    dof_axes: np.ndarray
    chain_dofs: np.ndarray
    segment_joints: np.ndarray
    segment_starts: np.ndarray
    segment_ends: np.ndarray
    segment_radii: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True, eq=False)
class HandModel:
    """A 16-joint, 26-parameter hand made of capsules.

    Attributes
    ----------
    joint_names : tuple of 16 str
        Parents come before children; joint 0 is the wrist/palm.
    parents : ndarray, shape (16,)
        Parent joint index, -1 for the wrist.
    offsets : ndarray, shape (16, 3)
        Joint origin in the parent frame (m, unscaled).
    rest_rotations : ndarray, shape (16, 3, 3)
        ``parent_from_joint`` rotation at zero angles.
    joint_dofs : ndarray, shape (16, 2)
        Theta indices of each joint's degrees of freedom in application order, -1 if absent.
    dof_axes : ndarray, shape (26, 3)
        Rotation axis of each posture parameter in its joint's frame (rows 0-5 are zero).
    segment_names : tuple of str
    segment_joints : ndarray, shape (S,)
        Joint each capsule is rigidly attached to.
    segment_starts, segment_ends : ndarray, shape (S, 3)
        Capsule axis endpoints in the joint frame (m, unscaled).
    segment_radii : ndarray, shape (S,)
        Capsule radii (m, unscaled).
    lower, upper : ndarray, shape (26,)
        Joint limits (rad); +-inf for the six pose parameters.
    scale : float
        Global size factor applied to every length and radius.
    handedness : str
        ``"right"`` or ``"left"``.

    Every field is checked on construction (and so on loading), a ``ValueError`` naming the
    first that is wrong: shapes, finite offsets and capsule ends within :data:`MAX_LENGTH_M`,
    capsules of positive length and radius (at most :data:`MAX_RADIUS_M`), the fingertip
    capsules :data:`REQUIRED_SEGMENTS` on their joints, limits within [-pi, pi] with lower <=
    upper, ``scale`` within :data:`HAND_SCALE_RANGE`.
    """

    joint_names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    rest_rotations: np.ndarray
    joint_dofs: np.ndarray
    dof_axes: np.ndarray
    segment_names: tuple[str, ...]
    segment_joints: np.ndarray
    segment_starts: np.ndarray
    segment_ends: np.ndarray
    segment_radii: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    scale: float = 1.0
    handedness: str = "right"

    def __post_init__(self) -> None:
        for name in (
            "parents", "offsets", "rest_rotations", "joint_dofs", "dof_axes", "segment_joints",
            "segment_starts", "segment_ends", "segment_radii", "lower", "upper",
        ):  # fmt: skip
            value = getattr(self, name)
            dtype = np.int64 if name in ("parents", "joint_dofs", "segment_joints") else np.float64
            array = np.array(value, dtype=dtype)
            array.setflags(write=False)  # the model is constant; kernels read it only
            object.__setattr__(self, name, array)
        object.__setattr__(self, "scale", check_scale(self.scale))
        _validate(self)

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def default(cls, handedness: str = "right", scale: float = 1.0) -> HandModel:
        """The default adult hand, its length :data:`handik.hand.anthropometry.HAND_LENGTH_M` times
        ``scale`` (the sizes and their sources: :mod:`handik.hand.anthropometry`)."""
        model = cls(**default_right_hand(), scale=check_scale(scale, "the hand's scale"), handedness="right")
        if handedness == "left":
            return model.mirrored()
        if handedness != "right":
            raise ValueError(f"handedness must be 'right' or 'left', got {handedness!r}")
        return model

    def mirrored(self) -> HandModel:
        """The mirror-image hand (right <-> left) across the hand's x-z plane.

        ``S @ parent_from_joint @ S`` with ``S = diag(1, -1, 1)`` is again a rigid transform
        whose rotations turn about ``-S @ axis``, so the same angles give the mirrored posture.
        """
        S = MIRROR
        return HandModel(
            joint_names=self.joint_names,
            parents=self.parents,
            offsets=self.offsets @ S,
            rest_rotations=S @ self.rest_rotations @ S,
            joint_dofs=self.joint_dofs,
            dof_axes=-(self.dof_axes @ S) + 0.0,  # + 0.0 turns -0.0 into 0.0
            segment_names=self.segment_names,
            segment_joints=self.segment_joints,
            segment_starts=self.segment_starts @ S,
            segment_ends=self.segment_ends @ S,
            segment_radii=self.segment_radii,
            lower=self.lower,
            upper=self.upper,
            scale=self.scale,
            handedness="left" if self.handedness == "right" else "right",
        )

    def with_scale(self, scale: float) -> HandModel:
        """The same hand with global size factor ``scale``."""
        return HandModel(**{**self._fields(), "scale": float(scale)})

    # -- derived ------------------------------------------------------------------------------

    @property
    def n_segments(self) -> int:
        return len(self.segment_names)

    @cached_property
    def arrays(self) -> KinematicArrays:
        """Scaled, contiguous arrays for the kernels (computed once per model)."""
        s = self.scale
        chain = np.full((N_JOINTS, 4), -1, dtype=np.int64)
        for j in range(N_JOINTS):
            dofs: list[int] = []
            k = j
            while k >= 0:
                dofs = [d for d in self.joint_dofs[k] if d >= 0] + dofs
                k = int(self.parents[k])
            chain[j, : len(dofs)] = dofs
        return KinematicArrays(
            parents=np.ascontiguousarray(self.parents),
            offsets=np.ascontiguousarray(self.offsets * s),
            rest_rotations=np.ascontiguousarray(self.rest_rotations),
            joint_dofs=np.ascontiguousarray(self.joint_dofs),
            dof_axes=np.ascontiguousarray(self.dof_axes),
            chain_dofs=chain,
            segment_joints=np.ascontiguousarray(self.segment_joints),
            segment_starts=np.ascontiguousarray(self.segment_starts * s),
            segment_ends=np.ascontiguousarray(self.segment_ends * s),
            segment_radii=np.ascontiguousarray(self.segment_radii * s),
            lower=np.ascontiguousarray(self.lower),
            upper=np.ascontiguousarray(self.upper),
        )

    def clip_to_limits(self, theta: np.ndarray) -> np.ndarray:
        """``theta`` (..., 26) with every posture angle clipped into its joint limits."""
        return np.clip(theta, self.lower, self.upper)

    def zero_pose(self, distance_m: float = 0.5) -> np.ndarray:
        """A flat open hand ``distance_m`` in front of the camera, palm towards it, fingers up.

        Returns
        -------
        ndarray, shape (26,)
        """
        theta = np.zeros(N_PARAMS)
        theta[2] = distance_m
        # hand x (distal) -> camera -y (up in the image), hand z (dorsal) -> camera +z (away),
        # so the palm faces the camera.
        # The same rotation serves a left hand: its mirrored thumb lands on the image's left.
        camera_from_hand = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        theta[3:6] = matrix_to_rotvec(camera_from_hand)
        return theta

    # -- JSON ---------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """A JSON-ready description (lengths in metres, unscaled; angles in radians)."""
        joints = []
        for j, name in enumerate(self.joint_names):
            joints.append(
                {
                    "name": name,
                    "parent": None if self.parents[j] < 0 else self.joint_names[self.parents[j]],
                    "offset": self.offsets[j].tolist(),
                    "rest_rotvec": matrix_to_rotvec(self.rest_rotations[j]).tolist(),
                    "dofs": [
                        {"param": PARAM_NAMES[d], "axis": self.dof_axes[d].tolist()}
                        for d in self.joint_dofs[j]
                        if d >= 0
                    ],
                }
            )
        segments = [
            {
                "name": name,
                "joint": self.joint_names[self.segment_joints[i]],
                "start": self.segment_starts[i].tolist(),
                "end": self.segment_ends[i].tolist(),
                "radius": float(self.segment_radii[i]),
            }
            for i, name in enumerate(self.segment_names)
        ]
        limits = {PARAM_NAMES[d]: [float(self.lower[d]), float(self.upper[d])] for d in range(N_POSE, N_PARAMS)}
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "handedness": self.handedness,
            "scale": self.scale,
            "joints": joints,
            "segments": segments,
            "limits_rad": limits,
        }

    @classmethod
    def from_dict(cls, data: dict, source: str = "hand model") -> HandModel:
        """Inverse of :meth:`to_dict`; raises ``ValueError`` naming ``source`` and the problem."""
        try:
            if data.get("format") != FORMAT_NAME:
                raise ValueError(f"'format' must be {FORMAT_NAME!r}, got {data.get('format')!r}")
            if data.get("version") != FORMAT_VERSION:
                raise ValueError(f"unsupported version {data.get('version')!r}")
            joints = data["joints"]
            names = tuple(j["name"] for j in joints)
            if names != JOINT_NAMES:
                raise ValueError(f"joints must be {list(JOINT_NAMES)} in this order, got {list(names)}")
            parents = [-1 if j["parent"] is None else names.index(j["parent"]) for j in joints]
            joint_dofs = np.full((N_JOINTS, 2), -1, dtype=np.int64)
            dof_axes = np.zeros((N_PARAMS, 3))
            for i, joint in enumerate(joints):
                if len(joint["dofs"]) > 2:
                    raise ValueError(f"joint {joint['name']!r} has more than two degrees of freedom")
                for k, dof in enumerate(joint["dofs"]):
                    if dof["param"] not in POSTURE_NAMES:
                        raise ValueError(f"joint {joint['name']!r}: unknown parameter {dof['param']!r}")
                    d = PARAM_NAMES.index(dof["param"])
                    joint_dofs[i, k] = d
                    dof_axes[d] = dof["axis"]
            lower = np.full(N_PARAMS, -np.inf)
            upper = np.full(N_PARAMS, np.inf)
            for name, (lo, hi) in data["limits_rad"].items():
                if name not in POSTURE_NAMES:
                    raise ValueError(f"limits_rad: unknown parameter {name!r}")
                lower[PARAM_NAMES.index(name)] = lo
                upper[PARAM_NAMES.index(name)] = hi
            segments = data["segments"]
            if not isinstance(segments, list):
                raise ValueError("segments must be a list of capsules")
            return cls(
                joint_names=names,
                parents=np.array(parents),
                offsets=_numbers([j["offset"] for j in joints], "offset", (N_JOINTS, 3)),
                rest_rotations=rotvec_to_matrix(
                    _numbers([j["rest_rotvec"] for j in joints], "rest_rotvec", (N_JOINTS, 3))
                ),
                joint_dofs=joint_dofs,
                dof_axes=dof_axes,
                segment_names=tuple(s["name"] for s in segments),
                segment_joints=np.array([names.index(s["joint"]) for s in segments], dtype=np.int64),
                segment_starts=_numbers([s["start"] for s in segments], "start", (len(segments), 3)),
                segment_ends=_numbers([s["end"] for s in segments], "end", (len(segments), 3)),
                segment_radii=_numbers([s["radius"] for s in segments], "radius", (len(segments),)),
                lower=lower,
                upper=upper,
                scale=data.get("scale", 1.0),
                handedness=data.get("handedness", "right"),
            )
        except (KeyError, TypeError, IndexError) as exc:
            raise ValueError(f"{source}: malformed hand model ({type(exc).__name__}: {exc})") from exc
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from exc

    def save_json(self, path: str | Path) -> None:
        """Write the model as JSON (see :meth:`to_dict`)."""
        write_json(path, self.to_dict())

    @classmethod
    def load_json(cls, path: str | Path) -> HandModel:
        """Read a model written by :meth:`save_json`; ``ValueError`` names the file and problem."""
        path = Path(path)
        data = read_json(path, "hand model JSON")
        if not isinstance(data, dict):
            raise ValueError(f"{path}: a hand model JSON must be an object")
        return cls.from_dict(data, source=str(path))

    def _fields(self) -> dict:
        return {name: getattr(self, name) for name in self.__dataclass_fields__}


HAND_SCALE_RANGE = (0.5, 2.0)  # global size factors of a hand (the default one: 9-37 cm long)
MAX_LENGTH_M = 0.3  # no offset, capsule end or capsule of a hand (unscaled) is longer
MAX_RADIUS_M = 0.05  # nor a capsule thicker (the forearm stub's radius is 2.1 cm)
# the capsules every model needs: each digit's distal one ends at its fingertip keypoint
REQUIRED_SEGMENTS = {f"{finger}_dp": f"{finger}_{'ip' if finger == 'thumb' else 'dip'}" for finger in FINGERS}


def check_scale(scale, name: str = "scale") -> float:
    """``scale`` as a float if it is a plausible hand size factor (:data:`HAND_SCALE_RANGE`),
    else ``ValueError`` ``"<name> must be a number from 0.5 to 2 ..."``."""
    lo, hi = HAND_SCALE_RANGE
    try:
        value = float(scale)
    except (TypeError, ValueError, OverflowError):
        value = math.nan
    if not lo <= value <= hi:
        raise ValueError(f"{name} must be a number from {lo:g} to {hi:g} (a size factor; 1 is the model as given, "
                         f"{HAND_LENGTH_M * 100:g} cm long for the default hand), got {scale!r}")  # fmt: skip
    return value


def _validate(model: HandModel) -> None:
    """Every field of ``model`` of the right shape and in its plausible range; ``ValueError``
    naming the first field that is not (and the joint, capsule or parameter in it)."""
    if len(model.joint_names) != N_JOINTS:
        raise ValueError(f"a hand model has {N_JOINTS} joints, got {len(model.joint_names)}")
    if model.parents[0] != -1 or any(not (0 <= model.parents[j] < j) for j in range(1, N_JOINTS)):
        raise ValueError("joint parents must come before their children, with the wrist as root")
    shapes = {
        "offsets": (N_JOINTS, 3), "rest_rotations": (N_JOINTS, 3, 3), "joint_dofs": (N_JOINTS, 2),
        "dof_axes": (N_PARAMS, 3), "lower": (N_PARAMS,), "upper": (N_PARAMS,),
    }  # fmt: skip
    for name, shape in shapes.items():
        if getattr(model, name).shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {getattr(model, name).shape}")
    n = len(model.segment_names)
    for name, shape in {"segment_joints": (n,), "segment_starts": (n, 3), "segment_ends": (n, 3),
                        "segment_radii": (n,)}.items():  # fmt: skip
        if getattr(model, name).shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {getattr(model, name).shape}")
    used = sorted(int(d) for d in model.joint_dofs.ravel() if d >= 0)
    if used != list(range(N_POSE, N_PARAMS)):
        raise ValueError("every posture parameter must belong to exactly one joint")
    norms = np.linalg.norm(model.dof_axes[N_POSE:], axis=1)
    if not np.allclose(norms, 1.0, atol=1e-9):
        raise ValueError("every degree-of-freedom axis must be a unit vector")
    R = model.rest_rotations
    if not np.allclose(R @ np.swapaxes(R, -1, -2), np.eye(3), atol=1e-9) or not np.allclose(np.linalg.det(R), 1.0):
        raise ValueError("rest rotations must be rotation matrices")
    _check_lengths("offsets", model.offsets, model.joint_names)
    _check_segments(model)
    for d in range(N_POSE, N_PARAMS):
        lo, hi = model.lower[d], model.upper[d]
        if not (-np.pi <= lo <= hi <= np.pi):
            raise ValueError(f"limits_rad: {PARAM_NAMES[d]} is [{lo:g}, {hi:g}]; limits must be finite, within "
                             f"[-pi, pi] and lower <= upper")  # fmt: skip
    if model.handedness not in ("right", "left"):
        raise ValueError(f"handedness must be 'right' or 'left', got {model.handedness!r}")


def _numbers(values, key: str, shape: tuple) -> np.ndarray:
    """``values`` as a float array of ``shape``; ``ValueError`` naming the JSON ``key`` otherwise."""
    if len(values) == 0:
        return np.zeros(shape)
    try:
        array = np.array(values, dtype=float)
    except (TypeError, ValueError, OverflowError):
        array = None
    if array is None or array.shape != shape:
        raise ValueError(f"every {key!r} must be {'a number' if len(shape) == 1 else 'three numbers'}")
    return array


def _check_lengths(field: str, values: np.ndarray, names, part: str = "") -> None:
    """Every coordinate of ``values`` (k, 3) finite and within :data:`MAX_LENGTH_M`."""
    bad = np.argwhere(~(np.abs(values) <= MAX_LENGTH_M))
    if len(bad):
        i = int(bad[0][0])
        raise ValueError(f"{field}: {names[i]}{part} is {values[i].tolist()} m; coordinates must be finite and "
                         f"within {MAX_LENGTH_M:g} m (unscaled metres)")  # fmt: skip


def _check_segments(model: HandModel) -> None:
    """The capsules: the required ones present on their joints, each a finite, positive length
    and radius within their plausible ranges, attached to a joint that exists."""
    names = model.segment_names
    missing = [name for name in REQUIRED_SEGMENTS if name not in names]
    if missing:
        raise ValueError(f"segments: the fingertip capsules {', '.join(REQUIRED_SEGMENTS)} are needed, "
                         f"missing {', '.join(missing)}")  # fmt: skip
    if np.any(model.segment_joints < 0) or np.any(model.segment_joints >= N_JOINTS):
        raise ValueError("segments: a capsule is attached to a joint that does not exist")
    for name, joint in REQUIRED_SEGMENTS.items():
        attached = model.joint_names[model.segment_joints[names.index(name)]]
        if attached != joint:
            raise ValueError(f"segments: {name} must be attached to {joint}, not {attached}")
    _check_lengths("segments", model.segment_starts, names, "'s start")
    _check_lengths("segments", model.segment_ends, names, "'s end")
    lengths = np.linalg.norm(model.segment_ends - model.segment_starts, axis=1)
    for i, name in enumerate(names):
        if not 0 < lengths[i] <= MAX_LENGTH_M:
            raise ValueError(f"segments: {name} is {lengths[i]:g} m long; a capsule's length must be positive and "
                             f"at most {MAX_LENGTH_M:g} m")  # fmt: skip
        if not 0 < model.segment_radii[i] <= MAX_RADIUS_M:
            raise ValueError(f"segments: {name} has radius {model.segment_radii[i]:g} m; radii must be positive and "
                             f"at most {MAX_RADIUS_M:g} m (unscaled metres)")  # fmt: skip
