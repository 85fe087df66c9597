"""The whole IK solve of :class:`handik.solve.ik.IKSolver` as one numba kernel (the fast path).

:meth:`IKSolver.solve` runs its loop in Python, calling a kernel per step: forward kinematics,
closest points, normal equations, energy, a linear solve. Each call costs microseconds of
Python and argument checking, about as much as the arithmetic at a few hundred points. This
module runs the same loop, decision for decision, inside a single compiled function: the
rounds of correspondences (closest points fused with attaching them to their joints), the
damped Gauss-Newton iterations with the active-set limits (full space) or the limit penalty
(subspace), the trust region and the Levenberg-Marquardt schedule. All workspace is allocated
once per solve.

It covers the data-to-model energy (``model_to_data="none"``, the tracker's setting). The
tests check it against the Python loop on the plain NumPy kernels (``path="reference"``) to
1e-9 in theta.

Parallelism: the closest-point search, the only part that grows with both the points and the
capsules, is split over the threads (``numba.prange``); everything else is a few microseconds
of serial work per iteration. With ``numba.set_num_threads(1)`` the same kernel runs on one
core.
"""

from __future__ import annotations

import time
import warnings

import numba
import numpy as np

from handik.geometry.capsules import closest_point_one, surface_point
from handik.geometry.rotations import compose_rotvec_into
from handik.hand.jacobian import attached_energy
from handik.hand.kinematics import fk_into

N_POSE = 6

# the profiling clock leaves the GIL-free code for a moment, which numba warns about once
warnings.filterwarnings("ignore", message="Code running in object mode won't allow parallel", module="numba")

# stages timed by solve_kernel(profile=True), in the order of its ``timings`` array
STAGES = ("correspondences", "normal_equations", "solve", "energy")

# reason codes returned by the kernel (see REASONS)
CONVERGED, MAX_ROUNDS, STALLED, NO_POINTS = 0, 1, 2, 3
REASONS = ("converged", "max_rounds", "stalled", "no_points")


@numba.njit(cache=True)
def _clock():
    """Seconds (``time.perf_counter``); only called when profiling."""
    with numba.objmode(t="float64"):
        t = time.perf_counter()
    return t


@numba.njit(cache=True)
def _world_capsules(frames, segment_joints, seg_starts, seg_ends, starts, ends):
    for s in range(segment_joints.shape[0]):
        F = frames[segment_joints[s]]
        for a in range(3):
            starts[s, a] = (
                F[a, 0] * seg_starts[s, 0] + F[a, 1] * seg_starts[s, 1] + F[a, 2] * seg_starts[s, 2] + F[a, 3]
            )
            ends[s, a] = F[a, 0] * seg_ends[s, 0] + F[a, 1] * seg_ends[s, 1] + F[a, 2] * seg_ends[s, 2] + F[a, 3]


@numba.njit(cache=True)
def _closest(targets, starts, ends, radii, seg, surface, dist, normals, query_normals, min_cos, n_blocks):
    """Closest points of the union of capsules, into ``seg, surface, dist, normals``.

    Without the normal test this is :func:`closest_point_one`'s arithmetic reordered to loop
    over the points inside the loop over capsules, which the compiler vectorises. With
    ``n_blocks > 1`` the targets are split into that many blocks on numba's threads.
    """
    k = targets.shape[0]
    if min_cos > -1.0:
        for i in range(k):
            s, d = closest_point_one(targets[i], starts, ends, radii, surface[i], normals[i], query_normals[i], min_cos)
            seg[i] = s
            dist[i] = d
    elif n_blocks <= 1:
        _closest_block(targets, starts, ends, radii, seg, surface, dist, normals, 0, k)
    else:
        _closest_parallel(targets, starts, ends, radii, seg, surface, dist, normals, n_blocks)


@numba.njit(cache=True, parallel=True)
def _closest_parallel(targets, starts, ends, radii, seg, surface, dist, normals, n_blocks):
    k = targets.shape[0]
    size = (k + n_blocks - 1) // n_blocks
    for b in numba.prange(n_blocks):
        _closest_block(targets, starts, ends, radii, seg, surface, dist, normals, b * size, min(k, (b + 1) * size))


@numba.njit(cache=True)
def _closest_block(targets, starts, ends, radii, seg, surface, dist, normals, lo, hi):
    n = hi - lo
    if n <= 0:
        return
    qx = np.ascontiguousarray(targets[lo:hi, 0])
    qy = np.ascontiguousarray(targets[lo:hi, 1])
    qz = np.ascontiguousarray(targets[lo:hi, 2])
    best = np.full(n, np.inf)
    best_s = np.zeros(n, dtype=np.int64)
    bx = np.zeros(n)
    by = np.zeros(n)
    bz = np.zeros(n)
    for s in range(starts.shape[0]):
        ax = starts[s, 0]
        ay = starts[s, 1]
        az = starts[s, 2]
        dx = ends[s, 0] - ax
        dy = ends[s, 1] - ay
        dz = ends[s, 2] - az
        L2 = dx * dx + dy * dy + dz * dz
        r = radii[s]
        for i in range(n):
            t = 0.0
            if L2 > 0.0:
                t = ((qx[i] - ax) * dx + (qy[i] - ay) * dy + (qz[i] - az) * dz) / L2
                t = min(max(t, 0.0), 1.0)
            cx = ax + t * dx
            cy = ay + t * dy
            cz = az + t * dz
            ex = qx[i] - cx
            ey = qy[i] - cy
            ez = qz[i] - cz
            d = np.sqrt(ex * ex + ey * ey + ez * ez) - r
            better = d < best[i]
            best[i] = d if better else best[i]
            best_s[i] = s if better else best_s[i]
            bx[i] = cx if better else bx[i]
            by[i] = cy if better else by[i]
            bz[i] = cz if better else bz[i]
    for i in range(n):
        j = lo + i
        surface[j, 0], surface[j, 1], surface[j, 2], normals[j, 0], normals[j, 1], normals[j, 2] = surface_point(
            qx[i], qy[i], qz[i], bx[i], by[i], bz[i], best_s[i], starts, ends, radii
        )
        seg[j] = best_s[i]
        dist[j] = best[i]


@numba.njit(cache=True)
def _attach(frames, segment_joints, seg, surface, normals, dist, max_distance, joints, local, local_normals, weights):
    """Attach each closest point to its joint frame; weights 1 (0 beyond ``max_distance``),
    normalised to sum to one. Returns the sum before normalising."""
    k = seg.shape[0]
    total = 0.0
    for i in range(k):
        j = segment_joints[seg[i]]
        joints[i] = j
        F = frames[j]
        px = surface[i, 0] - F[0, 3]
        py = surface[i, 1] - F[1, 3]
        pz = surface[i, 2] - F[2, 3]
        for a in range(3):  # R^T (p - o)
            local[i, a] = F[0, a] * px + F[1, a] * py + F[2, a] * pz
            local_normals[i, a] = F[0, a] * normals[i, 0] + F[1, a] * normals[i, 1] + F[2, a] * normals[i, 2]
        w = 1.0
        if abs(dist[i]) > max_distance:
            w = 0.0
        weights[i] = w
        total += w
    if total > 0.0:
        for i in range(k):
            weights[i] /= total
    return total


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
def _limit_energy(theta, lower, upper, limit_weight):
    e = 0.0
    for d in range(theta.shape[0]):
        v = theta[d] - min(max(theta[d], lower[d]), upper[d])
        e += v * v
    return 0.5 * limit_weight * e


@numba.njit(cache=True)
def _apply_step(theta, delta, out):
    for d in range(theta.shape[0]):
        out[d] = theta[d] + delta[d]
    compose_rotvec_into(delta[3:6], theta[3:6], out[3:6])


@numba.njit(cache=True)
def _trust_region(delta, max_step):
    largest = 0.0
    for d in range(3, delta.shape[0]):
        largest = max(largest, abs(delta[d]))
    if largest > max_step:
        scale = max_step / largest
        for d in range(delta.shape[0]):
            delta[d] *= scale


@numba.njit(cache=True)
def _full_step(theta, H, g, lam, damping, frozen_mode, distal_mask, lower, upper, max_step, out):
    """Active-set damped step in the full space, into ``out`` (clipped to the limits)."""
    n = theta.shape[0]
    held = np.zeros(n, dtype=np.bool_)
    any_held = False
    for d in range(N_POSE, n):
        h = (theta[d] <= lower[d] and g[d] < 0) or (theta[d] >= upper[d] and g[d] > 0)
        if frozen_mode == 1:  # the rigid rounds: every posture angle
            h = True
        elif frozen_mode == 2:
            h = h or distal_mask[d]
        held[d] = h
        any_held = any_held or h
    delta = np.zeros(n)
    if any_held:
        free = np.flatnonzero(~held)
        m = free.shape[0]
        A = np.empty((m, m))
        b = np.empty(m)
        for a in range(m):
            fa = free[a]
            for c in range(m):
                A[a, c] = H[fa, free[c]]
            A[a, a] += damping + lam * H[fa, fa]
            b[a] = g[fa]
        x = np.linalg.solve(A, b)
        for a in range(m):
            delta[free[a]] = x[a]
    else:
        A = H.copy()
        for a in range(n):
            A[a, a] += damping + lam * H[a, a]
        delta[:] = np.linalg.solve(A, g)
    _trust_region(delta, max_step)
    _apply_step(theta, delta, out)
    for d in range(n):
        out[d] = min(max(out[d], lower[d]), upper[d])


@numba.njit(cache=True)
def _subspace_step(theta, H, g, energy, lam, damping, frozen_mode, M, lower, upper, limit_weight, max_step, out):
    """Damped step ``M delta_alpha`` in a subspace with the limit penalty; returns the energy
    at ``theta`` including the penalty."""
    n = theta.shape[0]
    Hp = H.copy()
    gp = g.copy()
    penalty = 0.0
    for d in range(n):
        v = theta[d] - min(max(theta[d], lower[d]), upper[d])
        if v != 0.0:
            Hp[d, d] += limit_weight
            gp[d] -= limit_weight * v
        penalty += v * v
    energy += 0.5 * limit_weight * penalty
    Hs = M.T @ Hp @ M
    gs = M.T @ gp
    m = M.shape[1]
    for a in range(m):
        Hs[a, a] += damping + lam * Hs[a, a]
    if frozen_mode == 1:
        delta_alpha = np.zeros(m)
        delta_alpha[:N_POSE] = np.linalg.solve(np.ascontiguousarray(Hs[:N_POSE, :N_POSE]), gs[:N_POSE])
    else:
        delta_alpha = np.linalg.solve(Hs, gs)
    delta = M @ delta_alpha
    _trust_region(delta, max_step)
    _apply_step(theta, delta, out)
    return energy


@numba.njit(cache=True, nogil=True)
def solve_kernel(
    targets, target_normals, min_cos, theta0,
    parents, offsets, rest_rotations, joint_dofs, dof_axes, chain_dofs,
    segment_joints, segment_starts, segment_ends, segment_radii, lower, upper, distal_mask,
    basis, use_subspace,
    max_rounds, iterations_per_round, damping, initial_lambda, min_lambda, max_lambda,
    step_tolerance, energy_tolerance, min_energy, max_distance, plane_weight,
    rigid_rounds, base_rounds, max_step_rad, limit_weight,
    n_threads, theta_out, profile, timings,
):  # fmt: skip
    """Fit the hand to ``targets`` (k, 3) from ``theta0`` (26,), already clipped (full space) or
    projected (subspace ``basis`` (26, m)); the loop of :meth:`IKSolver.solve` without the
    model-to-data term.

    ``target_normals`` (k, 3) is read only when ``min_cos > -1``. ``max_distance`` is ``inf``
    for no gating; ``n_threads`` splits the closest-point search. With ``profile``, seconds
    per stage (:data:`STAGES`) are added to ``timings`` (4,) (about 0.6 us per clock
    reading). Writes the result into ``theta_out`` (26,) and returns ``(iterations, energy,
    reason code, rounds, mean unsigned distance)``.
    """
    k = targets.shape[0]
    n_params = theta0.shape[0]
    n_joints = parents.shape[0]
    n_seg = segment_joints.shape[0]
    frames = np.empty((n_joints, 4, 4))
    axes_w = np.empty((n_params, 3))
    origins = np.empty((n_params, 3))
    starts = np.empty((n_seg, 3))
    ends = np.empty((n_seg, 3))
    seg = np.empty(k, dtype=np.int64)
    surface = np.empty((k, 3))
    dist = np.empty(k)
    normals = np.empty((k, 3))
    joints = np.empty(k, dtype=np.int64)
    local = np.empty((k, 3))
    local_normals = np.empty((k, 3))
    weights = np.empty(k)
    H = np.empty((n_params, n_params))
    g = np.empty(n_params)
    moments = np.empty((n_joints, N_MOMENTS))
    theta = theta0.copy()
    candidate = np.empty(n_params)
    query_normals = target_normals if min_cos > -1.0 else normals

    lam = initial_lambda
    iterations = 0
    reason = MAX_ROUNDS
    energy = np.inf
    rounds = 0
    for r in range(1, max_rounds + 1):
        rounds = r
        if profile:
            t0 = _clock()
        # correspondences at theta
        fk_into(theta, parents, offsets, rest_rotations, joint_dofs, dof_axes, frames, axes_w, origins)
        _world_capsules(frames, segment_joints, segment_starts, segment_ends, starts, ends)
        _closest(targets, starts, ends, segment_radii, seg, surface, dist, normals, query_normals, min_cos, n_threads)
        if _attach(frames, segment_joints, seg, surface, normals, dist, max_distance, joints, local, local_normals,
                   weights) == 0.0:  # fmt: skip
            reason = NO_POINTS
            break
        start_energy = _limit_energy(theta, lower, upper, limit_weight) + attached_energy(
            frames, joints, local, targets, weights, local_normals, plane_weight
        )
        if profile:
            t1 = _clock()
            timings[0] += t1 - t0
        energy = start_energy
        largest_step = 0.0
        stalled = False
        frozen_mode = 1 if r <= rigid_rounds else (2 if r <= rigid_rounds + base_rounds else 0)
        for _ in range(iterations_per_round):
            iterations += 1
            if profile:
                t0 = _clock()
            fk_into(theta, parents, offsets, rest_rotations, joint_dofs, dof_axes, frames, axes_w, origins)
            energy = normal_equations_moments(frames, axes_w, origins, chain_dofs, joints, local, targets, weights,
                                              local_normals, plane_weight, moments, H, g)  # fmt: skip
            if profile:
                t1 = _clock()
                timings[1] += t1 - t0
            if use_subspace:
                energy = _subspace_step(theta, H, g, energy, lam, damping, frozen_mode, basis, lower, upper,
                                        limit_weight, max_step_rad, candidate)  # fmt: skip
            else:
                _full_step(theta, H, g, lam, damping, frozen_mode, distal_mask, lower, upper, max_step_rad, candidate)
            if profile:
                t0 = _clock()
                timings[2] += t0 - t1
            fk_into(candidate, parents, offsets, rest_rotations, joint_dofs, dof_axes, frames, axes_w, origins)
            new_energy = _limit_energy(candidate, lower, upper, limit_weight) + attached_energy(
                frames, joints, local, targets, weights, local_normals, plane_weight
            )
            if profile:
                timings[3] += _clock() - t0
            if new_energy < energy:
                step = 0.0
                for d in range(n_params):
                    step = max(step, abs(candidate[d] - theta[d]))
                largest_step = max(largest_step, step)
                theta[:] = candidate
                energy = new_energy
                lam = max(lam / 3.0, min_lambda)
                if energy < min_energy:
                    break
            else:
                lam *= 5.0
                if lam > max_lambda:
                    stalled = True
                    break
        done = energy < min_energy or (
            largest_step < step_tolerance or start_energy - energy <= energy_tolerance * start_energy
        )
        if r <= rigid_rounds + base_rounds:
            continue
        if done:
            reason = CONVERGED
            break
        if stalled:
            reason = STALLED
            break
    # mean unsigned distance of the targets to the surface at the result
    fk_into(theta, parents, offsets, rest_rotations, joint_dofs, dof_axes, frames, axes_w, origins)
    _world_capsules(frames, segment_joints, segment_starts, segment_ends, starts, ends)
    _closest(targets, starts, ends, segment_radii, seg, surface, dist, normals, normals, -2.0, n_threads)
    total = 0.0
    for i in range(k):
        total += abs(dist[i])
    theta_out[:] = theta
    return iterations, energy, reason, rounds, total / k
