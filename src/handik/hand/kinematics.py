"""Forward kinematics: ``theta`` -> joint frames, capsules, and the world axes of every DoF.

One numba kernel does a single pose; the batched functions run it over any leading axes, so a
single call and a batch share the same code. :func:`kinematics_reference` is an independent
plain-NumPy version: the specification the tests compare the kernel against.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from handik.geometry.rotations import axis_angle_matrix_into, rotvec_to_matrix, rotvec_to_matrix_into
from handik.hand.layout import N_JOINTS, N_PARAMS
from handik.hand.model import HandModel


@numba.njit(cache=True)
def fk_into(theta, parents, offsets, rest_rotations, joint_dofs, dof_axes, frames, dof_axes_world, dof_origins):
    """Forward kinematics of one pose (the hot-path kernel).

    Parameters
    ----------
    theta : (26,)
    parents, offsets, rest_rotations, joint_dofs, dof_axes : see :class:`KinematicArrays`
    frames : (16, 4, 4) output, ``camera_from_joint``
    dof_axes_world : (26, 3) output, unit rotation axis of each posture DoF in the camera frame
    dof_origins : (26, 3) output, a point on that axis (the joint centre)
    """
    R = np.empty((3, 3))
    rotvec_to_matrix_into(theta[3:6], R)
    frames[0, :, :] = 0.0
    frames[0, :3, :3] = R
    frames[0, :3, 3] = theta[0:3]
    frames[0, 3, 3] = 1.0
    dof_axes_world[:, :] = 0.0
    dof_origins[:, :] = 0.0
    local = np.empty((3, 3))
    Rj = np.empty((3, 3))
    tmp = np.empty((3, 3))
    for j in range(1, parents.shape[0]):
        P = frames[parents[j]]
        # rotation and origin of the joint before its own DoFs: parent @ [rest | offset]
        for a in range(3):
            for b in range(3):
                s = 0.0
                for c in range(3):
                    s += P[a, c] * rest_rotations[j, c, b]
                Rj[a, b] = s
        o0 = P[0, 0] * offsets[j, 0] + P[0, 1] * offsets[j, 1] + P[0, 2] * offsets[j, 2] + P[0, 3]
        o1 = P[1, 0] * offsets[j, 0] + P[1, 1] * offsets[j, 1] + P[1, 2] * offsets[j, 2] + P[1, 3]
        o2 = P[2, 0] * offsets[j, 0] + P[2, 1] * offsets[j, 1] + P[2, 2] * offsets[j, 2] + P[2, 3]
        for slot in range(joint_dofs.shape[1]):
            d = joint_dofs[j, slot]
            if d < 0:
                continue
            ax = dof_axes[d]
            for a in range(3):
                dof_axes_world[d, a] = Rj[a, 0] * ax[0] + Rj[a, 1] * ax[1] + Rj[a, 2] * ax[2]
            dof_origins[d, 0] = o0
            dof_origins[d, 1] = o1
            dof_origins[d, 2] = o2
            axis_angle_matrix_into(ax, theta[d], local)
            for a in range(3):
                for b in range(3):
                    s = 0.0
                    for c in range(3):
                        s += Rj[a, c] * local[c, b]
                    tmp[a, b] = s
            Rj[:, :] = tmp
        F = frames[j]
        F[:3, :3] = Rj
        F[0, 3] = o0
        F[1, 3] = o1
        F[2, 3] = o2
        F[3, 0] = 0.0
        F[3, 1] = 0.0
        F[3, 2] = 0.0
        F[3, 3] = 1.0


@numba.njit(cache=True)
def world_capsules_into(frames, segment_joints, segment_starts, segment_ends, starts, ends):
    """Capsule axis endpoints in the camera frame, into ``starts, ends`` (S, 3), from the joint
    frames (16, 4, 4) and the endpoints in the joint frames (S, 3) (the kernel of :func:`capsules`)."""
    for s in range(segment_joints.shape[0]):
        F = frames[segment_joints[s]]
        for a in range(3):
            starts[s, a] = (
                F[a, 0] * segment_starts[s, 0] + F[a, 1] * segment_starts[s, 1] + F[a, 2] * segment_starts[s, 2]
                + F[a, 3]
            )  # fmt: skip
            ends[s, a] = (
                F[a, 0] * segment_ends[s, 0] + F[a, 1] * segment_ends[s, 1] + F[a, 2] * segment_ends[s, 2] + F[a, 3]
            )


@numba.njit(cache=True)
def _fk_batch(thetas, parents, offsets, rest_rotations, joint_dofs, dof_axes, frames, axes_w, origins):
    for i in range(thetas.shape[0]):
        fk_into(thetas[i], parents, offsets, rest_rotations, joint_dofs, dof_axes, frames[i], axes_w[i], origins[i])


class Kinematics(NamedTuple):
    """Forward-kinematics state of poses with batch shape ``B``.

    Attributes
    ----------
    frames : ndarray, shape (*B, 16, 4, 4)
        ``camera_from_joint`` for every joint.
    dof_axes : ndarray, shape (*B, 26, 3)
        World (camera-frame) unit axis of every posture DoF (rows 0-5 zero).
    dof_origins : ndarray, shape (*B, 26, 3)
        The joint centre each of those axes passes through.
    """

    frames: np.ndarray
    dof_axes: np.ndarray
    dof_origins: np.ndarray


def _as_theta(theta: np.ndarray) -> np.ndarray:
    theta = np.asarray(theta, dtype=np.float64)
    if theta.ndim == 0 or theta.shape[-1] != N_PARAMS:
        raise ValueError(f"theta must have shape (..., {N_PARAMS}), got {theta.shape}")
    return theta


def kinematics(model: HandModel, theta: np.ndarray) -> Kinematics:
    """Joint frames and DoF axes for ``theta`` of shape ``(..., 26)``; see :class:`Kinematics`."""
    theta = _as_theta(theta)
    batch = theta.shape[:-1]
    flat = np.ascontiguousarray(theta.reshape(-1, N_PARAMS))
    n = flat.shape[0]
    frames = np.empty((n, N_JOINTS, 4, 4))
    axes = np.empty((n, N_PARAMS, 3))
    origins = np.empty((n, N_PARAMS, 3))
    a = model.arrays
    _fk_batch(flat, a.parents, a.offsets, a.rest_rotations, a.joint_dofs, a.dof_axes, frames, axes, origins)
    return Kinematics(
        frames.reshape(batch + (N_JOINTS, 4, 4)),
        axes.reshape(batch + (N_PARAMS, 3)),
        origins.reshape(batch + (N_PARAMS, 3)),
    )


def forward_kinematics(model: HandModel, theta: np.ndarray) -> np.ndarray:
    """``camera_from_joint`` frames.

    Parameters
    ----------
    theta : ndarray, shape (..., 26)

    Returns
    -------
    ndarray, shape (..., 16, 4, 4)
    """
    return kinematics(model, theta).frames


def joint_positions(model: HandModel, theta: np.ndarray) -> np.ndarray:
    """Joint centres in the camera frame (m); ``(..., 26)`` -> ``(..., 16, 3)``."""
    return forward_kinematics(model, theta)[..., :3, 3]


def transform_points(frames: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply rigid transforms ``(..., 4, 4)`` to points ``(..., 3)`` (broadcasting)."""
    return np.einsum("...ij,...j->...i", frames[..., :3, :3], points) + frames[..., :3, 3]


def capsules(model: HandModel, theta: np.ndarray, frames: np.ndarray | None = None):
    """World-space capsules of the posed hand.

    Parameters
    ----------
    theta : ndarray, shape (..., 26)
    frames : ndarray, shape (..., 16, 4, 4), optional
        Precomputed :func:`forward_kinematics` of ``theta``.

    Returns
    -------
    starts, ends : ndarray, shape (..., S, 3)
        Capsule axis endpoints in the camera frame (m).
    radii : ndarray, shape (S,)
        Capsule radii (m), already scaled.
    """
    if frames is None:
        frames = forward_kinematics(model, theta)
    a = model.arrays
    F = frames[..., a.segment_joints, :, :]
    return transform_points(F, a.segment_starts), transform_points(F, a.segment_ends), a.segment_radii


def kinematics_reference(model: HandModel, theta: np.ndarray) -> Kinematics:
    """Plain NumPy :func:`kinematics` of ``theta`` (..., 26), vectorised over the batch: the
    specification the kernel is tested against, and what the reference backend runs.

    Composes the transforms of :mod:`handik.hand.model`'s docstring literally and reads each
    DoF's axis off the frame it rotates in.
    """
    theta = _as_theta(theta)
    a = model.arrays
    return kinematics_arrays_reference(theta, a.parents, a.offsets, a.rest_rotations, a.joint_dofs, a.dof_axes)


def kinematics_arrays_reference(theta, parents, offsets, rest_rotations, joint_dofs, dof_axes) -> Kinematics:
    """:func:`kinematics_reference` on the model's arrays (see :class:`handik.hand.model.KinematicArrays`)."""
    batch = theta.shape[:-1]
    frames = np.zeros(batch + (N_JOINTS, 4, 4))
    frames[..., 3, 3] = 1.0
    axes = np.zeros(batch + (N_PARAMS, 3))
    origins = np.zeros(batch + (N_PARAMS, 3))
    frames[..., 0, :3, :3] = rotvec_to_matrix(theta[..., 3:6])
    frames[..., 0, :3, 3] = theta[..., 0:3]
    for j in range(1, N_JOINTS):
        parent = frames[..., parents[j], :, :]
        R = parent[..., :3, :3] @ rest_rotations[j]
        origin = parent[..., :3, :3] @ offsets[j] + parent[..., :3, 3]
        for d in joint_dofs[j]:
            if d >= 0:
                axes[..., d, :] = R @ dof_axes[d]
                origins[..., d, :] = origin
                R = R @ rotvec_to_matrix(dof_axes[d] * theta[..., d, None])
        frames[..., j, :3, :3] = R
        frames[..., j, :3, 3] = origin
    return Kinematics(frames, axes, origins)
