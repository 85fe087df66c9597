"""The 21 standard hand keypoints: the wrist, then four per digit from base to tip, thumb first.

Per digit: its three joint centres (thumb CMC, MCP, IP; finger MCP, PIP, DIP) and the tip,
the far end of the distal capsule's surface along its axis. Camera frame, metres.
"""

from __future__ import annotations

import functools
import itertools

import numpy as np

from handik.hand.kinematics import capsules, forward_kinematics
from handik.hand.layout import FINGERS, JOINT_NAMES, KEYPOINT_NAMES, N_KEYPOINTS
from handik.hand.model import HandModel


def _bones() -> tuple[tuple[int, int], ...]:
    bones = []
    for finger in FINGERS:
        chain = [0] + [k for k, name in enumerate(KEYPOINT_NAMES) if name.startswith(finger + "_")]
        bones += list(itertools.pairwise(chain))
    return tuple(bones)


BONES = _bones()
"""The skeleton: index pairs into :data:`KEYPOINT_NAMES`, the wrist to each digit's first keypoint, then on."""
TIPS = tuple(k for k, name in enumerate(KEYPOINT_NAMES) if name.endswith("_tip"))
"""The indices of the five fingertips in :data:`KEYPOINT_NAMES`, thumb first."""
PALM = (0, *(KEYPOINT_NAMES.index(f"{finger}_mcp") for finger in FINGERS[1:]))
"""The keypoints around the palm: the wrist and the four fingers' MCP joints."""


def keypoints(model: HandModel, theta: np.ndarray, frames: np.ndarray | None = None) -> np.ndarray:
    """Keypoints of :data:`KEYPOINT_NAMES`; ``theta`` (..., 26) -> (..., 21, 3) (``frames``
    (..., 16, 4, 4): its :func:`forward_kinematics`, where already computed)."""
    theta = np.asarray(theta, dtype=np.float64)
    frames = forward_kinematics(model, theta) if frames is None else frames
    return keypoints_of_capsules(model, frames, *capsules(model, theta, frames))


def keypoints_of_capsules(model: HandModel, frames: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                          radii: np.ndarray) -> np.ndarray:  # fmt: skip
    """:func:`keypoints` of a pose whose joint ``frames`` (..., 16, 4, 4) and capsules
    (:func:`handik.hand.kinematics.capsules`: ``starts``, ``ends`` (..., S, 3) m, ``radii``
    (S,) m) are already computed -> (..., 21, 3)."""
    joint_rows, joints, tip_rows, tips = _layout(tuple(model.segment_names))
    out = np.empty(frames.shape[:-3] + (N_KEYPOINTS, 3))
    out[..., joint_rows, :] = frames[..., :3, 3][..., joints, :]
    axis = ends[..., tips, :] - starts[..., tips, :]
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    out[..., tip_rows, :] = ends[..., tips, :] + radii[tips][:, None] * axis
    return out


@functools.cache
def _layout(segment_names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where :func:`keypoints` takes each keypoint from: ``(rows, joints)``, the keypoints at
    a joint's origin (the wrist, then each digit's three joints) and those joints' indices;
    ``(tip rows, segments)``, each fingertip and its digit's distal segment."""
    rows, joints, tip_rows, tips = [0], [0], [], []
    for f, finger in enumerate(FINGERS):
        own = [JOINT_NAMES.index(j) for j in JOINT_NAMES if j.startswith(finger + "_")]
        rows += [1 + 4 * f, 2 + 4 * f, 3 + 4 * f]
        joints += own
        tip_rows.append(4 + 4 * f)
        tips.append(segment_names.index(f"{finger}_dp"))
    return tuple(np.array(x, dtype=np.int64) for x in (rows, joints, tip_rows, tips))


def hand_hint(model: HandModel, theta: np.ndarray) -> np.ndarray:
    """``[palm centre, wrist]`` (2, 3), camera frame (m), of the pose ``theta`` (26,), the palm
    centre the mean of the :data:`PALM` keypoints: where the hand was, as the segmentation
    takes it (:func:`handik.preprocess.segment.segment_hand`)."""
    kp = keypoints(model, theta)
    return np.stack([kp[list(PALM)].mean(axis=0), kp[0]])
