"""The 26-parameter layout of ``theta``, shared by every module, file and tool.

``theta`` has shape ``(26,)``:

- ``theta[0:3]``  wrist position in the camera frame (metres)
- ``theta[3:6]``  hand orientation ``camera_from_hand`` as a rotation vector (radians)
- ``theta[6:26]`` the 20 posture angles (radians), thumb first, then index, middle, ring,
  pinky; flexion is positive towards the palm, the zero posture is the flat open hand.

These names are also the column names of every CSV the project reads or writes.
"""

from __future__ import annotations

FINGERS: tuple[str, ...] = ("thumb", "index", "middle", "ring", "pinky")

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

TRANSLATION = slice(0, 3)
ROTATION = slice(3, 6)
POSTURE = slice(6, 26)

# Joint names, parents before children: the wrist/palm, then three joints per digit.
JOINT_NAMES: tuple[str, ...] = ("wrist",) + tuple(
    f"{finger}_{joint}"
    for finger in FINGERS
    for joint in (("cmc", "mcp", "ip") if finger == "thumb" else ("mcp", "pip", "dip"))
)
N_JOINTS = 16

assert len(PARAM_NAMES) == N_PARAMS and len(JOINT_NAMES) == N_JOINTS


def param_index(name: str) -> int:
    """Index of parameter ``name`` in ``theta``; raises ``KeyError`` naming the known names."""
    try:
        return PARAM_NAMES.index(name)
    except ValueError:
        raise KeyError(f"unknown parameter {name!r}; expected one of {', '.join(PARAM_NAMES)}") from None
