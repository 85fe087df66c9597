"""Default sizes of the capsule hand: an adult right hand, from published anthropometry.

Segment lengths are fractions of hand length (wrist crease to middle fingertip) from
Buchholz, Armstrong & Goldstein, "Anthropometric data for describing the kinematics of the
human hand", Ergonomics 35(3):261-273, 1992 (joint centre to joint centre; distal segments to
the fingertip). Hand length 0.185 m lies between the 50th percentile of adult men (about
0.195 m) and of adult women (about 0.180 m) in the ANSUR II survey (Gordon et al. 2014).
Radii are half the mean of finger breadth and depth at each phalanx, rounded, after Garrett,
"The adult human hand: some anthropometric and biomechanical considerations", Human Factors
13(2), 1971; palm and wrist radii follow the same survey's hand and wrist breadths. Knuckle
positions and rest fan angles are chosen so that the default hand's palm breadth (about
0.083 m) matches ANSUR II hand breadth.

Frames and joint conventions are those of :mod:`handik.hand.model`; lengths in metres.
"""

from __future__ import annotations

import math

import numpy as np

from handik.geometry.rotations import rotvec_to_matrix
from handik.hand.layout import FINGERS, JOINT_NAMES, N_JOINTS, N_PARAMS, N_POSE, PARAM_NAMES, POSTURE_NAMES

HAND_LENGTH_M = 0.185

_LENGTH_RATIO = {  # (proximal, middle, distal) phalanx; the thumb's are (metacarpal, proximal, distal)
    "thumb": (0.251, 0.196, 0.158),
    "index": (0.265, 0.143, 0.097),
    "middle": (0.277, 0.170, 0.108),
    "ring": (0.259, 0.165, 0.107),
    "pinky": (0.206, 0.117, 0.093),
}
_RADIUS_M = {
    "thumb": (0.0125, 0.0102, 0.0094),
    "index": (0.0090, 0.0080, 0.0072),
    "middle": (0.0092, 0.0082, 0.0073),
    "ring": (0.0086, 0.0078, 0.0070),
    "pinky": (0.0076, 0.0070, 0.0063),
}
# Base joint centres in the hand frame (m): the thumb's CMC joint, the fingers' MCP joints.
# The ulnar knuckles sit lower (palmar) because the palm arches.
_BASE_POSITION_M = {
    "thumb": (0.028, 0.018, -0.010),
    "index": (0.080, 0.024, 0.000),
    "middle": (0.083, 0.003, 0.000),
    "ring": (0.078, -0.016, -0.002),
    "pinky": (0.069, -0.034, -0.005),
}
# Rest orientation of each digit's base frame in the hand frame, as rotations applied in order
# (axis, degrees). Fingers fan slightly; the thumb points distally-radially, tilts palmar and is
# pronated 60 degrees about its own axis, so that its flexion sweeps across the palm and its
# positive abduction lifts it palmar (palmar abduction).
_REST_ROTATIONS_DEG = {
    "thumb": (("z", 35.0), ("y", 15.0), ("x", -60.0)),
    "index": (("z", 4.0),),
    "middle": (),
    "ring": (("z", -4.0),),
    "pinky": (("z", -9.0),),
}
# Joint limits (degrees), lower and upper, per posture parameter suffix.
_LIMITS_DEG = {
    "thumb_cmc_abd": (-20.0, 60.0),
    "thumb_cmc_flex": (-25.0, 55.0),
    "thumb_mcp_flex": (-10.0, 65.0),
    "thumb_ip_flex": (-20.0, 85.0),
    "index_mcp_abd": (-15.0, 25.0),
    "middle_mcp_abd": (-20.0, 20.0),
    "ring_mcp_abd": (-20.0, 15.0),
    "pinky_mcp_abd": (-35.0, 15.0),
}
_FINGER_FLEX_LIMITS_DEG = {"mcp_flex": (-25.0, 90.0), "pip_flex": (-5.0, 110.0), "dip_flex": (-10.0, 90.0)}

# Palm and forearm capsules, attached to the wrist joint: (name, start, end, radius), metres.
_PALM_CAPSULES = (
    ("palm_index", (0.020, 0.013, 0.000), _BASE_POSITION_M["index"], 0.0115),
    ("palm_middle", (0.020, 0.002, 0.000), _BASE_POSITION_M["middle"], 0.0115),
    ("palm_ring", (0.020, -0.009, -0.001), _BASE_POSITION_M["ring"], 0.0112),
    ("palm_pinky", (0.022, -0.019, -0.002), _BASE_POSITION_M["pinky"], 0.0105),
    ("palm_thenar", (0.018, 0.012, -0.006), (0.045, 0.028, -0.006), 0.0120),
    ("forearm", (-0.005, 0.000, 0.000), (-0.085, 0.000, 0.000), 0.0210),
)

_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
# In every digit frame abduction turns about z and flexion about y (see the module docstring).
_DOF_AXIS = {"abd": _AXES["z"], "flex": _AXES["y"]}


def _rotation_from_sequence(sequence) -> np.ndarray:
    R = np.eye(3)
    for axis, degrees in sequence:
        R = R @ rotvec_to_matrix(np.asarray(_AXES[axis]) * math.radians(degrees))
    return R


def default_right_hand() -> dict:
    """The fields of the default right :class:`handik.hand.model.HandModel` (unscaled), by name."""
    offsets = np.zeros((N_JOINTS, 3))
    rest = np.tile(np.eye(3), (N_JOINTS, 1, 1))
    parents = np.zeros(N_JOINTS, dtype=np.int64)
    parents[0] = -1
    joint_dofs = np.full((N_JOINTS, 2), -1, dtype=np.int64)
    dof_axes = np.zeros((N_PARAMS, 3))
    seg_names, seg_joints, seg_a, seg_b, seg_r = [], [], [], [], []

    for name, a, b, r in _PALM_CAPSULES:
        seg_names.append(name)
        seg_joints.append(0)
        seg_a.append(a)
        seg_b.append(b)
        seg_r.append(r)

    for f, finger in enumerate(FINGERS):
        base = 1 + 3 * f
        lengths = [HAND_LENGTH_M * ratio for ratio in _LENGTH_RATIO[finger]]
        radii = _RADIUS_M[finger]
        for k in range(3):
            j = base + k
            parents[j] = 0 if k == 0 else j - 1
            if k == 0:
                offsets[j] = _BASE_POSITION_M[finger]
                rest[j] = _rotation_from_sequence(_REST_ROTATIONS_DEG[finger])
            else:
                offsets[j] = (lengths[k - 1], 0.0, 0.0)
            # base joints carry (abduction, flexion); the others flexion only
            params = [p for p in POSTURE_NAMES if p.startswith(finger + "_")]
            mine = params[0:2] if k == 0 else [params[k + 1]]
            for slot, param in enumerate(mine):
                d = PARAM_NAMES.index(param)
                joint_dofs[j, slot] = d
                dof_axes[d] = _DOF_AXIS[param.rsplit("_", 1)[1]]
            # capsule along the segment; the distal one stops a radius short of the fingertip
            end = lengths[k] - (radii[k] if k == 2 else 0.0)
            seg_names.append(
                f"{finger}_{('mc' if finger == 'thumb' else 'pp', 'pp' if finger == 'thumb' else 'mp', 'dp')[k]}"
            )
            seg_joints.append(j)
            seg_a.append((0.0, 0.0, 0.0))
            seg_b.append((end, 0.0, 0.0))
            seg_r.append(radii[k])

    lower = np.full(N_PARAMS, -np.inf)
    upper = np.full(N_PARAMS, np.inf)
    for d in range(N_POSE, N_PARAMS):
        name = PARAM_NAMES[d]
        finger, suffix = name.split("_", 1)
        lo, hi = _LIMITS_DEG.get(name) or _FINGER_FLEX_LIMITS_DEG[suffix]
        lower[d], upper[d] = math.radians(lo), math.radians(hi)

    return dict(
        joint_names=JOINT_NAMES,
        parents=parents,
        offsets=offsets,
        rest_rotations=rest,
        joint_dofs=joint_dofs,
        dof_axes=dof_axes,
        segment_names=tuple(seg_names),
        segment_joints=np.array(seg_joints),
        segment_starts=np.array(seg_a, dtype=float),
        segment_ends=np.array(seg_b, dtype=float),
        segment_radii=np.array(seg_r, dtype=float),
        lower=lower,
        upper=upper,
    )
