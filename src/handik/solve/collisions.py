"""The collision term: non-adjacent capsules that interpenetrate pushed apart.

Fingers cannot pass through each other or the palm, but the data term does not know it: a
hidden finger, or two fingers the camera sees as one blob, may be fitted through a neighbour.
The collision term of the model-based trackers (Tagliasacchi et al. 2015, Tkach et al. 2016)
adds, for every pair of non-adjacent capsules (:func:`handik.hand.collision.non_adjacent_pairs`,
the forearm stub's left out) whose axes come closer than the sum ``r_i + r_j`` of their radii,
the penetration ``p = r_i + r_j - d`` as an energy. Here it enters the normal equations as the
silhouette term does, by correspondences fixed for a round: the two closest points of the axes,
each attached to its capsule's joint, with targets half the penetration apart along the line
between them, so that a step moves them apart. Each such point weighs ``weight`` (not a share:
a penetration is wrong however many there are), so the energy is ``0.5 weight p^2 / 2`` per pair.

The same term keeps the hand out of an object it holds (:func:`object_targets`): the object's
capsules are fixed, so each overlapping hand capsule gets one point, its target the whole
penetration away from the object.

Units: metres; the camera frame of :mod:`handik.hand.kinematics`.
"""

from __future__ import annotations

import numpy as np
from numba.extending import overload

from handik.hand.collision import non_adjacent_pairs
from handik.hand.model import HandModel

UNCHECKED_SEGMENTS = ("forearm",)  # a stub of the arm: the thumb's base rests on it


def checked_segments(model: HandModel) -> np.ndarray:
    """(S,) bool: the capsules kept out of held objects (all but :data:`UNCHECKED_SEGMENTS`)."""
    return np.array([name not in UNCHECKED_SEGMENTS for name in model.segment_names])


def collision_pairs(model: HandModel) -> np.ndarray:
    """The capsule pairs the term checks, shape (m, 2) int64: every non-adjacent pair but
    those of :data:`UNCHECKED_SEGMENTS`."""
    first, second = non_adjacent_pairs(model)
    names = model.segment_names
    keep = [k for k in range(len(first)) if names[first[k]] not in UNCHECKED_SEGMENTS
            and names[second[k]] not in UNCHECKED_SEGMENTS]  # fmt: skip
    return np.ascontiguousarray(np.stack([first[keep], second[keep]], axis=1), dtype=np.int64)


def _closest_parameters(p0, d1, q0, d2):
    """The parameters ``(s, t)`` in [0, 1] of the closest points ``p0 + s d1`` and ``q0 + t d2``
    of two segments (Ericson 2005, section 5.1.9; scalar form of
    :func:`handik.geometry.capsules.segment_distances`)."""
    rx, ry, rz = p0[0] - q0[0], p0[1] - q0[1], p0[2] - q0[2]
    a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
    e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
    f = d2[0] * rx + d2[1] * ry + d2[2] * rz
    tiny = 1e-18
    if a <= tiny and e <= tiny:
        return 0.0, 0.0
    if a <= tiny:
        return 0.0, min(max(f / e, 0.0), 1.0)
    c = d1[0] * rx + d1[1] * ry + d1[2] * rz
    if e <= tiny:
        return min(max(-c / a, 0.0), 1.0), 0.0
    b = d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-12 * a * e else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t, s = 0.0, min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        t, s = 1.0, min(max((b - c) / a, 0.0), 1.0)
    return s, t


def _attach_point(frames, joint, x, y, z, dx, dy, dz, slot, local, targets):
    """Slot ``slot``: the point ``(x, y, z)`` in the frame of ``joint``, its target moved by ``(dx, dy, dz)``."""
    F = frames[joint]
    ox, oy, oz = x - F[0, 3], y - F[1, 3], z - F[2, 3]
    for a in range(3):  # R^T (p - o)
        local[slot, a] = F[0, a] * ox + F[1, a] * oy + F[2, a] * oz
    targets[slot, 0], targets[slot, 1], targets[slot, 2] = x + dx, y + dy, z + dz


def collision_targets(frames, segment_joints, starts, ends, radii, pairs, weight, joints, local, targets, weights):
    """The term's correspondences for the capsules ``starts``, ``ends`` (S, 3) (camera frame,
    m) and ``radii`` (S,) of the joint ``frames`` (J, 4, 4): for pair ``m`` of ``pairs``
    (M, 2) whose capsules overlap, slots ``2m`` and ``2m + 1`` of ``joints`` (2M,), ``local``
    (2M, 3) (the points in their joints' frames), ``targets`` (2M, 3) and ``weights`` (2M,)
    get the closest points of the two axes with targets pushed apart and weight ``weight``;
    the other slots weight 0. Returns the deepest penetration (m, 0 where none). Plain Python
    that numba compiles (see below)."""
    deepest = 0.0
    d1 = np.empty(3)
    d2 = np.empty(3)
    for m in range(pairs.shape[0]):
        i, j = pairs[m, 0], pairs[m, 1]
        for a in range(3):
            d1[a] = ends[i, a] - starts[i, a]
            d2[a] = ends[j, a] - starts[j, a]
        s, t = _closest_parameters(starts[i], d1, starts[j], d2)
        px, py, pz = starts[i, 0] + s * d1[0], starts[i, 1] + s * d1[1], starts[i, 2] + s * d1[2]
        qx, qy, qz = starts[j, 0] + t * d2[0], starts[j, 1] + t * d2[1], starts[j, 2] + t * d2[2]
        nx, ny, nz = qx - px, qy - py, qz - pz
        d = np.sqrt(nx * nx + ny * ny + nz * nz)
        depth = radii[i] + radii[j] - d
        for slot in (2 * m, 2 * m + 1):
            weights[slot] = 0.0
            joints[slot] = segment_joints[i if slot == 2 * m else j]
        if depth <= 0.0 or d < 1e-9:
            continue  # (coincident axes: no direction to push along)
        deepest = max(deepest, depth)
        half = 0.5 * depth / d
        _attach_point(frames, joints[2 * m], px, py, pz, -half * nx, -half * ny, -half * nz, 2 * m, local, targets)
        _attach_point(frames, joints[2 * m + 1], qx, qy, qz, half * nx, half * ny, half * nz, 2 * m + 1, local,
                      targets)  # fmt: skip
        weights[2 * m] = weights[2 * m + 1] = weight
    return deepest


def object_targets(frames, segment_joints, starts, ends, radii, checked, o_starts, o_ends, o_radii, weight, joints,
                   local, targets, weights):  # fmt: skip
    """The correspondences keeping the hand's capsules ``starts``, ``ends`` (S, 3), ``radii``
    (S,) (those ``checked`` (S,) bool) out of fixed objects' capsules ``o_starts``, ``o_ends``
    (O, 3), ``o_radii`` (O,) (camera frame, m): for object ``o`` and capsule ``i`` that
    overlap, slot ``o S + i`` of ``joints`` (O S,), ``local`` (O S, 3), ``targets`` and
    ``weights`` gets the closest point of the hand capsule's axis, its target moved the whole
    penetration away from the object's axis, weight ``weight``; the other slots weight 0.
    Returns the deepest penetration (m, 0 where none). Plain Python that numba compiles."""
    deepest = 0.0
    n_seg = starts.shape[0]
    d1 = np.empty(3)
    d2 = np.empty(3)
    for o in range(o_radii.shape[0]):
        for a in range(3):
            d2[a] = o_ends[o, a] - o_starts[o, a]
        for i in range(n_seg):
            slot = o * n_seg + i
            weights[slot] = 0.0
            joints[slot] = segment_joints[i]
            if not checked[i]:
                continue
            for a in range(3):
                d1[a] = ends[i, a] - starts[i, a]
            s, t = _closest_parameters(starts[i], d1, o_starts[o], d2)
            px, py, pz = starts[i, 0] + s * d1[0], starts[i, 1] + s * d1[1], starts[i, 2] + s * d1[2]
            nx = px - (o_starts[o, 0] + t * d2[0])
            ny = py - (o_starts[o, 1] + t * d2[1])
            nz = pz - (o_starts[o, 2] + t * d2[2])
            d = np.sqrt(nx * nx + ny * ny + nz * nz)
            depth = radii[i] + o_radii[o] - d
            if depth <= 0.0 or d < 1e-9:
                continue  # (an axis through the object's: no direction to push along)
            deepest = max(deepest, depth)
            push = depth / d
            _attach_point(frames, joints[slot], px, py, pz, push * nx, push * ny, push * nz, slot, local, targets)
            weights[slot] = weight
    return deepest


@overload(_closest_parameters, jit_options={"cache": True})
def _closest_parameters_compiled(p0, d1, q0, d2):
    return _closest_parameters


@overload(_attach_point, jit_options={"cache": True})
def _attach_point_compiled(frames, joint, x, y, z, dx, dy, dz, slot, local, targets):
    return _attach_point


@overload(object_targets, jit_options={"cache": True})
def _object_targets_compiled(frames, segment_joints, starts, ends, radii, checked, o_starts, o_ends, o_radii, weight,
                             joints, local, targets, weights):  # fmt: skip
    return object_targets


@overload(collision_targets, jit_options={"cache": True})
def _collision_targets_compiled(frames, segment_joints, starts, ends, radii, pairs, weight, joints, local, targets,
                                weights):  # fmt: skip
    return collision_targets
