"""The four hot stages of an IK iteration: each a plain NumPy specification, with its numba
kernel attached.

A call from Python runs the specification written here; a call from compiled code gets the
kernel instead (``numba.extending.overload``, the mechanism numba implements NumPy with). The
Levenberg-Marquardt loop of :mod:`handik.solve.lm` calls these stages, so the same loop is the
fast path when numba compiles it and the reference path when Python runs it. The tests hold
every kernel to its specification.

=================  ==========================================  ===============================
stage              specification                               kernel
=================  ==========================================  ===============================
joint_frames       ``kinematics_arrays_reference``             ``fk_into``
closest_points     ``closest_points_reference``                ``closest_points_blocked``
normal_equations   ``normal_equations_reference`` (dense J)    ``normal_equations_moments``
energy             ``attached_energy_reference``               ``attached_energy``
=================  ==========================================  ===============================
"""

from __future__ import annotations

from numba.extending import overload

from handik.geometry.capsules import closest_points_blocked, closest_points_reference
from handik.hand.jacobian import (
    attached_energy,
    attached_energy_reference,
    normal_equations_moments,
    normal_equations_reference,
)
from handik.hand.kinematics import fk_into, kinematics_arrays_reference

_CACHED = {"cache": True}


def joint_frames(theta, parents, offsets, rest_rotations, joint_dofs, dof_axes, frames, dof_axes_world, dof_origins):
    """Forward kinematics of one pose ``theta`` (26,) into ``frames`` (16, 4, 4) (camera from
    joint), ``dof_axes_world`` and ``dof_origins`` (26, 3) (each DoF's axis and a point on it)."""
    state = kinematics_arrays_reference(theta, parents, offsets, rest_rotations, joint_dofs, dof_axes)
    frames[:], dof_axes_world[:], dof_origins[:] = state


@overload(joint_frames, jit_options=_CACHED)
def _joint_frames_kernel(theta, parents, offsets, rest_rotations, joint_dofs, dof_axes, frames, axes, origins):
    return lambda theta, parents, offsets, rest_rotations, joint_dofs, dof_axes, frames, axes, origins: fk_into(
        theta, parents, offsets, rest_rotations, joint_dofs, dof_axes, frames, axes, origins
    )


def closest_points(targets, starts, ends, radii, segment_ids, points, distances, normals, query_normals, min_cos,
                   n_threads):  # fmt: skip
    """Closest points of ``targets`` (k, 3) on the union of capsules (``starts, ends`` (S, 3),
    ``radii`` (S,)) into ``segment_ids`` (k,), ``points`` (k, 3), ``distances`` (k,) (signed) and
    ``normals`` (k, 3); with ``min_cos > -1`` only capsules whose normal is within
    ``arccos(min_cos)`` of ``query_normals`` (k, 3) count where any does. ``n_threads`` splits
    the kernel's work (the specification ignores it)."""
    ids, p, d, n = closest_points_reference(targets, starts, ends, radii, query_normals, min_cos)
    segment_ids[:], points[:], distances[:], normals[:] = ids, p, d, n


@overload(closest_points, jit_options=_CACHED)
def _closest_points_kernel(targets, starts, ends, radii, segment_ids, points, distances, normals, query_normals,
                           min_cos, n_threads):  # fmt: skip
    def kernel(targets, starts, ends, radii, segment_ids, points, distances, normals, query_normals, min_cos,
               n_threads):  # fmt: skip
        closest_points_blocked(targets, starts, ends, radii, segment_ids, points, distances, normals, query_normals,
                               min_cos, n_threads)  # fmt: skip

    return kernel


def normal_equations(frames, dof_axes_world, dof_origins, chain_dofs, point_joints, local_points, targets, weights,
                     local_normals, plane_weight, moments, JtJ, Jtr):  # fmt: skip
    """``J^T W Q J`` into ``JtJ`` (26, 26) and ``J^T W Q r`` into ``Jtr`` (26,) for points attached
    to joints (see :func:`handik.hand.jacobian.normal_equations_into` for the arguments);
    returns the energy. ``moments`` (16, 44) is the kernel's workspace."""
    H, g, e = normal_equations_reference(frames, dof_axes_world, dof_origins, chain_dofs, point_joints, local_points,
                                         targets, weights, local_normals, plane_weight)  # fmt: skip
    JtJ[:] = H
    Jtr[:] = g
    return e


@overload(normal_equations, jit_options=_CACHED)
def _normal_equations_kernel(frames, dof_axes_world, dof_origins, chain_dofs, point_joints, local_points, targets,
                             weights, local_normals, plane_weight, moments, JtJ, Jtr):  # fmt: skip
    def kernel(frames, dof_axes_world, dof_origins, chain_dofs, point_joints, local_points, targets, weights,
               local_normals, plane_weight, moments, JtJ, Jtr):  # fmt: skip
        return normal_equations_moments(frames, dof_axes_world, dof_origins, chain_dofs, point_joints, local_points,
                                        targets, weights, local_normals, plane_weight, moments, JtJ, Jtr)  # fmt: skip

    return kernel


def energy(frames, point_joints, local_points, targets, weights, local_normals, plane_weight):
    """``0.5 sum_i w_i r_i^T Q_i r_i`` of points attached to joints (the energy of
    :func:`normal_equations` without the derivatives)."""
    return attached_energy_reference(frames, point_joints, local_points, targets, weights, local_normals, plane_weight)


@overload(energy, jit_options=_CACHED)
def _energy_kernel(frames, point_joints, local_points, targets, weights, local_normals, plane_weight):
    return lambda frames, point_joints, local_points, targets, weights, local_normals, plane_weight: attached_energy(
        frames, point_joints, local_points, targets, weights, local_normals, plane_weight
    )
