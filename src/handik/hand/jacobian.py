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
:func:`normal_equations_moments` (the fast path), which builds ``J^T W J`` and ``J^T W r`` from
a few sums over the points of each joint; :func:`normal_equations_into` accumulates them point
by point (each point touches the six pose columns and at most four posture columns of its own
finger), and :func:`normal_equations_reference` from the dense Jacobian (the specification).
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


N_MOMENTS = 44  # per joint: see normal_equations_moments


@numba.njit(cache=True)
def normal_equations_moments(frames, dof_axes_w, dof_origins, chain_dofs, point_joints, local_points, targets,
                             weights, local_normals, plane_weight, moments, JtJ, Jtr):  # fmt: skip
    """:func:`handik.hand.jacobian.normal_equations_into` from per-joint moments of the points.

    Every Jacobian column of a point ``p`` on joint ``j`` is an affine function of ``p`` (and its
    point-to-plane row a linear function of the Plücker coordinates ``(n, p x n)``): with
    ``p' = p - o_j`` (``o_j`` the joint's origin, which keeps the sums small) the column is
    ``J_c = a_c x p' + b_c`` (translation: ``a = 0, b = e``; orientation: ``a = e, b = e x
    (o_j - wrist)``; a revolute DoF with world axis ``a`` through ``o``: ``b = a x (o_j - o)``).
    So ``J^T W Q J`` and ``J^T W Q r`` of all the points of a joint follow from a few sums over
    them: ``sum w``, ``sum w p'``, ``sum w p' p'^T``, ``sum w r``, ``sum w p' x r``, and the
    6x6 second moment and residual-weighted sum of ``(n, p' x n)``. One pass over the points
    accumulates those (``moments`` (16, 44) is the workspace); the blocks are then assembled
    per joint, about a quarter of the arithmetic of the point-by-point kernel. Same arguments
    and result as that kernel (to rounding).
    """
    moments[:, :] = 0.0
    energy = 0.0
    for i in range(local_points.shape[0]):
        w = weights[i]
        if w <= 0.0:
            continue
        j = point_joints[i]
        F = frames[j]
        q = local_points[i]
        m = local_normals[i]
        px = F[0, 0] * q[0] + F[0, 1] * q[1] + F[0, 2] * q[2]
        py = F[1, 0] * q[0] + F[1, 1] * q[1] + F[1, 2] * q[2]
        pz = F[2, 0] * q[0] + F[2, 1] * q[1] + F[2, 2] * q[2]
        nx = F[0, 0] * m[0] + F[0, 1] * m[1] + F[0, 2] * m[2]
        ny = F[1, 0] * m[0] + F[1, 1] * m[1] + F[1, 2] * m[2]
        nz = F[2, 0] * m[0] + F[2, 1] * m[1] + F[2, 2] * m[2]
        rx = targets[i, 0] - F[0, 3] - px
        ry = targets[i, 1] - F[1, 3] - py
        rz = targets[i, 2] - F[2, 3] - pz
        rn = nx * rx + ny * ry + nz * rz
        energy += 0.5 * w * (rx * rx + ry * ry + rz * rz + plane_weight * rn * rn)
        M = moments[j]
        M[0] += w
        M[1] += w * px
        M[2] += w * py
        M[3] += w * pz
        M[4] += w * px * px
        M[5] += w * px * py
        M[6] += w * px * pz
        M[7] += w * py * py
        M[8] += w * py * pz
        M[9] += w * pz * pz
        M[10] += w * rx
        M[11] += w * ry
        M[12] += w * rz
        M[13] += w * (py * rz - pz * ry)
        M[14] += w * (pz * rx - px * rz)
        M[15] += w * (px * ry - py * rx)
        if plane_weight > 0.0:
            v0 = nx
            v1 = ny
            v2 = nz
            v3 = py * nz - pz * ny
            v4 = pz * nx - px * nz
            v5 = px * ny - py * nx
            wp = w * plane_weight
            M[16] += wp * v0 * v0
            M[17] += wp * v0 * v1
            M[18] += wp * v0 * v2
            M[19] += wp * v0 * v3
            M[20] += wp * v0 * v4
            M[21] += wp * v0 * v5
            M[22] += wp * v1 * v1
            M[23] += wp * v1 * v2
            M[24] += wp * v1 * v3
            M[25] += wp * v1 * v4
            M[26] += wp * v1 * v5
            M[27] += wp * v2 * v2
            M[28] += wp * v2 * v3
            M[29] += wp * v2 * v4
            M[30] += wp * v2 * v5
            M[31] += wp * v3 * v3
            M[32] += wp * v3 * v4
            M[33] += wp * v3 * v5
            M[34] += wp * v4 * v4
            M[35] += wp * v4 * v5
            M[36] += wp * v5 * v5
            wr = wp * rn
            M[37] += wr * v0
            M[38] += wr * v1
            M[39] += wr * v2
            M[40] += wr * v3
            M[41] += wr * v4
            M[42] += wr * v5
    JtJ[:, :] = 0.0
    Jtr[:] = 0.0
    A = np.zeros((10, 3))  # a_c per column
    B = np.zeros((10, 3))  # b_c per column
    idx = np.empty(10, dtype=np.int64)
    S2 = np.empty((3, 3))
    Q = np.empty((6, 6))
    QL = np.empty((10, 6))
    S2a = np.empty((10, 3))
    axs = np.empty((10, 3))
    wx = frames[0, 0, 3]
    wy = frames[0, 1, 3]
    wz = frames[0, 2, 3]
    for j in range(moments.shape[0]):
        M = moments[j]
        s0 = M[0]
        if s0 <= 0.0:
            continue
        ox = frames[j, 0, 3]
        oy = frames[j, 1, 3]
        oz = frames[j, 2, 3]
        A[:, :] = 0.0
        B[:, :] = 0.0
        for c in range(3):
            idx[c] = c
            B[c, c] = 1.0
            idx[3 + c] = 3 + c
            A[3 + c, c] = 1.0
        # e_c x (o_j - wrist)
        ux = ox - wx
        uy = oy - wy
        uz = oz - wz
        B[3, 1] = -uz
        B[3, 2] = uy
        B[4, 0] = uz
        B[4, 2] = -ux
        B[5, 0] = -uy
        B[5, 1] = ux
        n = 6
        for slot in range(chain_dofs.shape[1]):
            d = chain_dofs[j, slot]
            if d < 0:
                break
            a0 = dof_axes_w[d, 0]
            a1 = dof_axes_w[d, 1]
            a2 = dof_axes_w[d, 2]
            ux = ox - dof_origins[d, 0]
            uy = oy - dof_origins[d, 1]
            uz = oz - dof_origins[d, 2]
            A[n, 0] = a0
            A[n, 1] = a1
            A[n, 2] = a2
            B[n, 0] = a1 * uz - a2 * uy
            B[n, 1] = a2 * ux - a0 * uz
            B[n, 2] = a0 * uy - a1 * ux
            idx[n] = d
            n += 1
        S2[0, 0] = M[4]
        S2[0, 1] = S2[1, 0] = M[5]
        S2[0, 2] = S2[2, 0] = M[6]
        S2[1, 1] = M[7]
        S2[1, 2] = S2[2, 1] = M[8]
        S2[2, 2] = M[9]
        trace = M[4] + M[7] + M[9]
        s1x = M[1]
        s1y = M[2]
        s1z = M[3]
        t = 16
        for a in range(6):
            for b in range(a, 6):
                Q[a, b] = M[t]
                Q[b, a] = M[t]
                t += 1
        for c in range(n):
            for a in range(3):
                S2a[c, a] = S2[a, 0] * A[c, 0] + S2[a, 1] * A[c, 1] + S2[a, 2] * A[c, 2]
            # a_c x s1
            axs[c, 0] = A[c, 1] * s1z - A[c, 2] * s1y
            axs[c, 1] = A[c, 2] * s1x - A[c, 0] * s1z
            axs[c, 2] = A[c, 0] * s1y - A[c, 1] * s1x
            for a in range(6):
                QL[c, a] = (
                    Q[a, 0] * B[c, 0] + Q[a, 1] * B[c, 1] + Q[a, 2] * B[c, 2]
                    + Q[a, 3] * A[c, 0] + Q[a, 4] * A[c, 1] + Q[a, 5] * A[c, 2]
                )  # fmt: skip
            Jtr[idx[c]] += (
                A[c, 0] * M[13] + A[c, 1] * M[14] + A[c, 2] * M[15]
                + B[c, 0] * M[10] + B[c, 1] * M[11] + B[c, 2] * M[12]
                + B[c, 0] * M[37] + B[c, 1] * M[38] + B[c, 2] * M[39]
                + A[c, 0] * M[40] + A[c, 1] * M[41] + A[c, 2] * M[42]
            )  # fmt: skip
        for c in range(n):
            for e in range(c, n):
                aa = A[c, 0] * A[e, 0] + A[c, 1] * A[e, 1] + A[c, 2] * A[e, 2]
                value = (
                    aa * trace
                    - (A[c, 0] * S2a[e, 0] + A[c, 1] * S2a[e, 1] + A[c, 2] * S2a[e, 2])
                    + (B[c, 0] * axs[e, 0] + B[c, 1] * axs[e, 1] + B[c, 2] * axs[e, 2])
                    + (B[e, 0] * axs[c, 0] + B[e, 1] * axs[c, 1] + B[e, 2] * axs[c, 2])
                    + s0 * (B[c, 0] * B[e, 0] + B[c, 1] * B[e, 1] + B[c, 2] * B[e, 2])
                    + (B[e, 0] * QL[c, 0] + B[e, 1] * QL[c, 1] + B[e, 2] * QL[c, 2]
                       + A[e, 0] * QL[c, 3] + A[e, 1] * QL[c, 4] + A[e, 2] * QL[c, 5])
                )  # fmt: skip
                JtJ[idx[c], idx[e]] += value
                if e != c:
                    JtJ[idx[e], idx[c]] += value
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
