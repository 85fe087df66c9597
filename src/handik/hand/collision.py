"""Self-penetration of the capsule hand, and random physically valid postures.

Real fingers cannot pass through each other or the palm, so a posture whose non-adjacent
capsules overlap is not one a hand can take. Adjacent capsules (same joint, or a joint and its
parent) overlap by design at the joints and are not counted.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from handik.geometry.capsules import segment_distances
from handik.hand.kinematics import capsules
from handik.hand.layout import N_POSE
from handik.hand.model import HandModel


@lru_cache(maxsize=8)
def non_adjacent_pairs(model: HandModel) -> tuple[np.ndarray, np.ndarray]:
    """The capsule pairs ``(first (m,), second (m,))`` (segment indices, ``first < second``)
    that may not overlap: not of one joint, nor of a joint and its parent."""
    joints = model.arrays.segment_joints
    parents = model.arrays.parents
    first, second = [], []
    for i in range(len(joints)):
        for j in range(i + 1, len(joints)):
            a, b = joints[i], joints[j]
            if a == b or parents[a] == b or parents[b] == a:
                continue
            first.append(i)
            second.append(j)
    return np.array(first), np.array(second)


def self_penetration(model: HandModel, theta: np.ndarray) -> np.ndarray:
    """Deepest overlap (m) between non-adjacent capsules; 0 when none overlap.

    Parameters
    ----------
    theta : ndarray, shape (..., 26)

    Returns
    -------
    ndarray, shape (...)
    """
    starts, ends, radii = capsules(model, theta)
    i, j = non_adjacent_pairs(model)
    gap = segment_distances(starts[..., i, :], ends[..., i, :], starts[..., j, :], ends[..., j, :])
    depth = radii[i] + radii[j] - gap
    return np.maximum(depth.max(axis=-1), 0.0)


def random_posture(
    model: HandModel,
    rng: np.random.Generator,
    base: np.ndarray | None = None,
    max_penetration_m: float = 1e-3,
    max_tries: int = 10_000,
) -> np.ndarray:
    """A posture drawn uniformly within the joint limits, redrawn until no capsules interpenetrate.

    Parameters
    ----------
    rng : numpy.random.Generator
    base : ndarray, shape (26,), optional
        Pose to keep (``theta[0:6]``); default :meth:`HandModel.zero_pose`.
    max_penetration_m : float
        Largest accepted overlap between non-adjacent capsules.

    Returns
    -------
    ndarray, shape (26,)
    """
    theta = model.zero_pose() if base is None else np.array(base, dtype=float)
    for _ in range(max_tries):
        theta[N_POSE:] = rng.uniform(model.lower[N_POSE:], model.upper[N_POSE:])
        if self_penetration(model, theta) <= max_penetration_m:
            return theta
    raise RuntimeError(f"no posture without self-penetration found in {max_tries} draws")
