"""The 26-parameter layout of ``theta``, shared by every module, file and tool.

``theta`` has shape ``(26,)``:

- ``theta[0:3]``  wrist position in the camera frame (metres)
- ``theta[3:6]``  hand orientation ``camera_from_hand`` as a rotation vector (radians)
- ``theta[6:26]`` the 20 posture angles (radians), thumb first, then index, middle, ring,
  pinky; flexion is positive towards the palm, the zero posture is the flat open hand.

These names are also the column names of every CSV the project reads or writes; the joint
and keypoint names are those of every skeleton the project writes.
"""

from __future__ import annotations

import numpy as np

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "pinky")
# The parts of the hand the outputs report on one by one (what the camera saw of each, whether
# the fit monitor trusts it; handik.tracker.visibility): the palm and the five digits.
PARTS: tuple[str, ...] = ("palm", *FINGERS)

POSE_NAMES: tuple[str, ...] = ("tx", "ty", "tz", "rx", "ry", "rz")

_THUMB_DOFS = ("cmc_abd", "cmc_flex", "mcp_flex", "ip_flex")
_FINGER_DOFS = ("mcp_abd", "mcp_flex", "pip_flex", "dip_flex")

POSTURE_NAMES: tuple[str, ...] = tuple(
    f"{finger}_{dof}" for finger in FINGERS for dof in (_THUMB_DOFS if finger == "thumb" else _FINGER_DOFS)
)

PARAM_NAMES: tuple[str, ...] = POSE_NAMES + POSTURE_NAMES

N_POSE = 6
N_POSTURE = 20
N_PARAMS = N_POSE + N_POSTURE

POSTURE = slice(N_POSE, N_PARAMS)  # theta[POSTURE]: the 20 posture angles

# Joint names, parents before children: the wrist/palm, then three joints per digit.
JOINT_NAMES: tuple[str, ...] = ("wrist",) + tuple(
    f"{finger}_{joint}"
    for finger in FINGERS
    for joint in (("cmc", "mcp", "ip") if finger == "thumb" else ("mcp", "pip", "dip"))
)
N_JOINTS = 16

# The 21 standard hand keypoints: the wrist, then per digit its three joints and its tip.
KEYPOINT_NAMES: tuple[str, ...] = ("wrist",) + tuple(
    name for finger in FINGERS for name in (*(j for j in JOINT_NAMES if j.startswith(finger + "_")), f"{finger}_tip")
)
N_KEYPOINTS = 21

assert len(PARAM_NAMES) == N_PARAMS and len(JOINT_NAMES) == N_JOINTS and len(KEYPOINT_NAMES) == N_KEYPOINTS


# Plausible ranges of theta's parts (every pose reader checks them, see :func:`implausible`)
MAX_POSITION_M = 100.0  # no depth camera sees a hand farther away
MAX_ROTATION_RAD = 2 * np.pi  # per rotation-vector component: more than a turn is no rotation vector
MAX_ANGLE_RAD = np.pi  # no joint turns half a revolution; larger values are degrees


def implausible(theta) -> tuple[int, int, str] | None:
    """The first value of ``theta`` (n, 26) that is no plausible pose: ``(row, column, why)``
    (``why`` begins with the value), or None where every value is finite and in range: the
    position within :data:`MAX_POSITION_M` metres, each rotation-vector component within
    :data:`MAX_ROTATION_RAD`, each posture angle within :data:`MAX_ANGLE_RAD`."""
    theta = np.asarray(theta, dtype=np.float64)
    limits = np.array([MAX_POSITION_M] * 3 + [MAX_ROTATION_RAD] * 3 + [MAX_ANGLE_RAD] * N_POSTURE)
    bad = np.argwhere(~(np.abs(theta) <= limits))  # NaN fails too
    if not len(bad):
        return None
    row, column = (int(i) for i in bad[0])
    value = theta[row, column]
    if not np.isfinite(value):
        return row, column, f"{value} is not a finite number"
    why = {
        0: f"is more than {MAX_POSITION_M:g} m from the camera (positions are metres)",
        3: "is more than 2 pi (rotation vectors are radians)",
        N_POSE: "is more than pi; the angles look like degrees (they are radians)",
    }[0 if column < 3 else 3 if column < N_POSE else N_POSE]
    return row, column, f"{value:g} {why}"


def param_index(name: str) -> int:
    """Index of parameter ``name`` in ``theta``; raises ``KeyError`` naming the known names."""
    try:
        return PARAM_NAMES.index(name)
    except ValueError:
        raise KeyError(f"unknown parameter {name!r}; expected one of {', '.join(PARAM_NAMES)}") from None


def subspace_basis(posture_basis):
    """``M = blockdiag(I_6, B)`` (paper eq. 3), shape (26, 6 + l), of a posture basis ``B`` (20, l):
    the pose passes through, the posture angles are spanned by the columns of ``B``."""
    B = np.asarray(posture_basis, dtype=np.float64)
    if B.ndim != 2 or B.shape[0] != N_POSTURE:
        raise ValueError(f"a posture basis must have shape ({N_POSTURE}, l), got {B.shape}")
    M = np.zeros((N_PARAMS, N_POSE + B.shape[1]))
    M[:N_POSE, :N_POSE] = np.eye(N_POSE)
    M[N_POSE:, N_POSE:] = B
    return M
