"""Analytic Jacobians of points attached to the hand, and fused normal equations.

For a point ``p`` rigidly attached to a segment of joint ``j``:

- translation ``theta[0:3]`` contributes the identity;
- the orientation contributes ``-[p - wrist]_x``: the solvers update ``theta[3:6]`` through a
  rotation increment ``delta`` applied on the left, ``camera_from_hand <- exp([delta]_x) @
  camera_from_hand`` (see :func:`handik.geometry.rotations.compose_rotvec`), and these columns
  are the derivatives with respect to ``delta`` at zero;
- every revolute DoF ``d`` on the chain from the wrist to ``j``, with world axis ``a_d``
  through ``o_d``, contributes ``a_d x (p - o_d)``.

The dense Jacobian (:func:`point_jacobian`) is for tests and tools. The solvers use
:func:`normal_equations_into`, which accumulates ``J^T W J`` and ``J^T W r`` point by point:
each point touches the six pose columns and at most four posture columns of its own finger.
"""

from __future__ import annotations

import numba
import numpy as np

from handik.hand.kinematics import Kinematics, kinematics
from handik.hand.layout import N_PARAMS
from handik.hand.model import HandModel

_MAX_COLUMNS = 10  # six pose columns + the four posture DoFs of the longest chain


def point_jacobian(
    model: HandModel,
    theta: np.ndarray,
    points: np.ndarray,
    segment_ids: np.ndarray,
    state: Kinematics | None = None,
) -> np.ndarray:
    """Jacobian of points attached to segments, with respect to theta (pose as an increment).

    Parameters
    ----------
    theta : ndarray, shape (26,)
    points : ndarray, shape (k, 3)
        Current camera-frame positions (m) of the points.
    segment_ids : ndarray of int, shape (k,)
        Segment (capsule) each point is attached to.
    state : Kinematics, optional
        Precomputed :func:`handik.hand.kinematics.kinematics` of ``theta``.

    Returns
    -------
    ndarray, shape (k, 3, 26)
        ``J[i, :, c]`` is the derivative of point ``i`` along column ``c`` (m per m or rad).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    segment_ids = np.asarray(segment_ids, dtype=np.int64).reshape(-1)
    if state is None:
        state = kinematics(model, theta)
    a = model.arrays
    k = points.shape[0]
    J = np.zeros((k, 3, N_PARAMS))
    J[:, :, 0:3] = np.eye(3)
    rel = points - state.frames[0, :3, 3]
    for axis in range(3):
        e = np.zeros(3)
        e[axis] = 1.0
        J[:, :, 3 + axis] = np.cross(e, rel)
    joints = a.segment_joints[segment_ids]
    for i in range(k):
        for d in a.chain_dofs[joints[i]]:
            if d >= 0:
                J[i, :, d] = np.cross(state.dof_axes[d], points[i] - state.dof_origins[d])
    return J


@numba.njit(cache=True)
def normal_equations_into(
    frames, dof_axes_w, dof_origins, chain_dofs, point_joints, local_points, targets, weights,
    local_normals, plane_weight, JtJ, Jtr,
):  # fmt: skip
    """Accumulate ``J^T W Q J`` and ``J^T W Q r`` with ``r = targets - p(theta)``; returns the energy.

    Per point, ``Q = I + plane_weight * n n^T`` with ``n`` the model normal at the point: 0 gives
    the point-to-point energy, a large value adds the point-to-plane term whose Gauss-Newton
    steps let points slide along the surface (ICP's slow direction) in a few iterations.

    Parameters
    ----------
    frames : (16, 4, 4), ``dof_axes_w``, ``dof_origins`` : (26, 3)
        Forward-kinematics state (:class:`handik.hand.kinematics.Kinematics` of one pose).
    chain_dofs : (16, 4) posture DoFs on each joint's chain, -1 padded.
    point_joints : (k,) joint each model point is attached to.
    local_points : (k, 3) the model points in their joint frames.
    targets : (k, 3) target positions (camera frame).
    weights : (k,) non-negative weights; zero drops a point.
    local_normals : (k, 3) unit model normals in the joint frames (read only if plane_weight > 0).
    plane_weight : float, weight of the point-to-plane term relative to point-to-point.
    JtJ : (26, 26) output, overwritten.
    Jtr : (26,) output, overwritten.

    Returns
    -------
    float
        ``0.5 * sum_i w_i r_i^T Q_i r_i``.
    """
    JtJ[:, :] = 0.0
    Jtr[:] = 0.0
    cols = np.zeros((3, _MAX_COLUMNS))
    idx = np.empty(_MAX_COLUMNS, dtype=np.int64)
    ncol = np.zeros(_MAX_COLUMNS)  # n^T J per column (point-to-plane row)
    for c in range(3):
        idx[c] = c
        idx[3 + c] = 3 + c
    cols[0, 0] = 1.0
    cols[1, 1] = 1.0
    cols[2, 2] = 1.0
    wx = frames[0, 0, 3]
    wy = frames[0, 1, 3]
    wz = frames[0, 2, 3]
    energy = 0.0
    for i in range(local_points.shape[0]):
        w = weights[i]
        if w <= 0.0:
            continue
        j = point_joints[i]
        F = frames[j]
        q = local_points[i]
        px = F[0, 0] * q[0] + F[0, 1] * q[1] + F[0, 2] * q[2] + F[0, 3]
        py = F[1, 0] * q[0] + F[1, 1] * q[1] + F[1, 2] * q[2] + F[1, 3]
        pz = F[2, 0] * q[0] + F[2, 1] * q[1] + F[2, 2] * q[2] + F[2, 3]
        rx = targets[i, 0] - px
        ry = targets[i, 1] - py
        rz = targets[i, 2] - pz
        nx = ny = nz = 0.0
        rn = 0.0
        if plane_weight > 0.0:
            m = local_normals[i]
            nx = F[0, 0] * m[0] + F[0, 1] * m[1] + F[0, 2] * m[2]
            ny = F[1, 0] * m[0] + F[1, 1] * m[1] + F[1, 2] * m[2]
            nz = F[2, 0] * m[0] + F[2, 1] * m[1] + F[2, 2] * m[2]
            rn = nx * rx + ny * ry + nz * rz
        energy += 0.5 * w * (rx * rx + ry * ry + rz * rz + plane_weight * rn * rn)
        # orientation increment: e_k x (p - wrist)
        vx = px - wx
        vy = py - wy
        vz = pz - wz
        cols[0, 3] = 0.0
        cols[1, 3] = -vz
        cols[2, 3] = vy
        cols[0, 4] = vz
        cols[1, 4] = 0.0
        cols[2, 4] = -vx
        cols[0, 5] = -vy
        cols[1, 5] = vx
        cols[2, 5] = 0.0
        n = 6
        for s in range(chain_dofs.shape[1]):
            d = chain_dofs[j, s]
            if d < 0:
                break
            ax = dof_axes_w[d]
            ux = px - dof_origins[d, 0]
            uy = py - dof_origins[d, 1]
            uz = pz - dof_origins[d, 2]
            cols[0, n] = ax[1] * uz - ax[2] * uy
            cols[1, n] = ax[2] * ux - ax[0] * uz
            cols[2, n] = ax[0] * uy - ax[1] * ux
            idx[n] = d
            n += 1
        if plane_weight > 0.0:
            for a in range(n):
                ncol[a] = nx * cols[0, a] + ny * cols[1, a] + nz * cols[2, a]
        for a in range(n):
            ca0 = cols[0, a]
            ca1 = cols[1, a]
            ca2 = cols[2, a]
            Jtr[idx[a]] += w * (ca0 * rx + ca1 * ry + ca2 * rz + plane_weight * ncol[a] * rn)
            for b in range(a, n):
                JtJ[idx[a], idx[b]] += w * (
                    ca0 * cols[0, b] + ca1 * cols[1, b] + ca2 * cols[2, b] + plane_weight * ncol[a] * ncol[b]
                )
    # only one triangle (in column-index order) was written per pair; symmetrise
    for a in range(N_PARAMS):
        for b in range(a + 1, N_PARAMS):
            s = JtJ[a, b] + JtJ[b, a]
            JtJ[a, b] = s
            JtJ[b, a] = s
    return energy


@numba.njit(cache=True)
def attached_energy(frames, point_joints, local_points, targets, weights, local_normals, plane_weight):
    """The energy of :func:`normal_equations_into` alone (same arguments, no derivatives)."""
    energy = 0.0
    for i in range(local_points.shape[0]):
        w = weights[i]
        if w <= 0.0:
            continue
        F = frames[point_joints[i]]
        q = local_points[i]
        m = local_normals[i]
        e = 0.0
        rn = 0.0
        for a in range(3):
            r = targets[i, a] - (F[a, 0] * q[0] + F[a, 1] * q[1] + F[a, 2] * q[2] + F[a, 3])
            e += r * r
            if plane_weight > 0.0:
                rn += r * (F[a, 0] * m[0] + F[a, 1] * m[1] + F[a, 2] * m[2])
        energy += 0.5 * w * (e + plane_weight * rn * rn)
    return energy


def normal_equations_reference(
    frames, dof_axes_w, dof_origins, chain_dofs, point_joints, local_points, targets, weights,
    local_normals, plane_weight,
):  # fmt: skip
    """Plain NumPy :func:`normal_equations_into` (the same arguments, less the outputs), from
    the dense Jacobian; returns ``(JtJ (26, 26), Jtr (26,), energy)``. The reference path."""
    R = frames[point_joints, :3, :3]
    p = np.einsum("kij,kj->ki", R, local_points) + frames[point_joints, :3, 3]
    n = np.einsum("kij,kj->ki", R, local_normals)
    r = targets - p
    k = len(p)
    J = np.zeros((k, 3, N_PARAMS))
    J[:, :, 0:3] = np.eye(3)
    rel = p - frames[0, :3, 3]
    for axis in range(3):
        J[:, :, 3 + axis] = np.cross(np.eye(3)[axis], rel)
    rows = np.arange(k)
    for slot in range(chain_dofs.shape[1]):
        d = chain_dofs[point_joints, slot]
        on = d >= 0
        J[rows[on], :, d[on]] = np.cross(dof_axes_w[d[on]], p[on] - dof_origins[d[on]])
    nJ = np.einsum("ki,kic->kc", n, J)  # the point-to-plane rows
    rn = np.einsum("ki,ki->k", n, r)
    JtJ = np.einsum("k,kic,kid->cd", weights, J, J) + plane_weight * np.einsum("k,kc,kd->cd", weights, nJ, nJ)
    Jtr = np.einsum("k,kic,ki->c", weights, J, r) + plane_weight * np.einsum("k,kc,k->c", weights, nJ, rn)
    energy = 0.5 * float(np.sum(weights * (np.einsum("ki,ki->k", r, r) + plane_weight * rn * rn)))
    return JtJ, Jtr, energy


def attached_energy_reference(frames, point_joints, local_points, targets, weights, local_normals, plane_weight):
    """Plain NumPy :func:`attached_energy`."""
    R = frames[point_joints, :3, :3]
    r = targets - (np.einsum("kij,kj->ki", R, local_points) + frames[point_joints, :3, 3])
    rn = np.einsum("ki,ki->k", np.einsum("kij,kj->ki", R, local_normals), r)
    return 0.5 * float(np.sum(weights * (np.einsum("ki,ki->k", r, r) + plane_weight * rn * rn)))


def normal_equations(
    model: HandModel,
    theta: np.ndarray,
    point_joints: np.ndarray,
    local_points: np.ndarray,
    targets: np.ndarray,
    weights: np.ndarray | None = None,
    local_normals: np.ndarray | None = None,
    plane_weight: float = 0.0,
    state: Kinematics | None = None,
):
    """``(J^T W Q J, J^T W Q r, energy)`` for attached points; wrapper of the kernel.

    Parameters
    ----------
    theta : (26,); point_joints : (k,); local_points, targets : (k, 3); weights : (k,) or None;
    local_normals : (k, 3) or None (needed when ``plane_weight > 0``); plane_weight : float.

    Returns
    -------
    JtJ : ndarray, shape (26, 26)
    Jtr : ndarray, shape (26,)
    energy : float
    """
    if state is None:
        state = kinematics(model, theta)
    k = len(point_joints)
    weights = np.ones(k) if weights is None else np.ascontiguousarray(weights, dtype=np.float64)
    if local_normals is None:
        if plane_weight > 0:
            raise ValueError("plane_weight > 0 needs local_normals")
        local_normals = np.zeros((k, 3))
    JtJ = np.empty((N_PARAMS, N_PARAMS))
    Jtr = np.empty(N_PARAMS)
    energy = normal_equations_into(
        state.frames, state.dof_axes, state.dof_origins, model.arrays.chain_dofs,
        np.ascontiguousarray(point_joints, dtype=np.int64), np.ascontiguousarray(local_points, dtype=np.float64),
        np.ascontiguousarray(targets, dtype=np.float64), weights,
        np.ascontiguousarray(local_normals, dtype=np.float64), float(plane_weight), JtJ, Jtr,
    )  # fmt: skip
    return JtJ, Jtr, energy
