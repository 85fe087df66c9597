"""The Levenberg-Marquardt loop of every IK fit, written once and run two ways.

A *round* matches every target ``t_i`` to its closest point ``p_i`` on the capsules and attaches
``p_i`` to its joint; up to ``iterations_per_round`` damped Gauss-Newton iterations then move
those attached points towards their targets (paper eqs. 1-2):

    (J^T W Q J + D + lambda diag(J^T W Q J)) delta = J^T W Q (t - p(theta))

with ``Q = I + plane_weight n n^T`` (a point-to-plane term beside the paper's point-to-point
energy), the paper's damping ``D`` and the Levenberg-Marquardt factor ``lambda``: lowered after
a step that lowers the energy, raised (the step rejected) otherwise. A trust region caps the
largest angle change of a step. In the full space the joint limits are kept by an active set
(an angle at a limit whose descent leaves the range is held for the step) and clipping; in a
subspace ``theta = M alpha + mu`` by a penalty (clipping would leave the subspace). The
orientation is updated by a left rotation increment (no gimbal lock). The first rounds move
the pose only (rigid ICP), the next the pose and the digits' base joints, then everything.

The loop below is plain Python that numba can compile, and its hot stages are those of
:mod:`handik.solve.stages`: :data:`COMPILED` is the loop compiled by numba (one call per fit,
the stage kernels compiled in), :data:`INTERPRETED` the same loop run by Python, each stage
then running its NumPy specification (the reference path).
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable
from typing import NamedTuple

import numba
import numpy as np
from numba.extending import overload

from handik.geometry.rotations import compose_rotvec_into
from handik.hand.jacobian import N_MOMENTS
from handik.hand.kinematics import world_capsules_into
from handik.hand.layout import N_POSE
from handik.solve.collisions import collision_targets, object_targets
from handik.solve.free_space import free_space_targets
from handik.solve.silhouette import silhouette_targets
from handik.solve.stages import closest_points, energy, joint_frames, normal_equations

# the profiling clock leaves the GIL-free code for a moment, which numba warns about once
warnings.filterwarnings("ignore", message="Code running in object mode won't allow parallel", module="numba")

# stages timed with ``timings``, in the order of that array
STAGES = ("correspondences", "normal_equations", "solve", "energy")

# reason codes returned by the loop (see REASONS)
CONVERGED, MAX_ROUNDS, STALLED, NO_POINTS = 0, 1, 2, 3
REASONS = ("converged", "max_rounds", "stalled", "no_points")

# the modes of the rounds: the pose only, the pose and the digits' base joints, everything
RIGID, BASE, ALL = 1, 2, 0


class Settings(NamedTuple):
    """The loop's settings, as the compiled code takes them (see :class:`handik.solve.ik.IKConfig`)."""

    max_rounds: int
    iterations_per_round: int
    rigid_rounds: int
    base_rounds: int
    damping: float
    initial_lambda: float
    min_lambda: float
    max_lambda: float
    step_tolerance: float
    energy_tolerance: float
    min_energy: float
    max_distance_m: float  # inf: no gating
    plane_weight: float
    max_step_rad: float
    limit_weight: float
    min_normal_cos: float  # -2: no normal test
    silhouette_weight: float  # 0: no silhouette term
    free_space_weight: float  # 0: no free-space term
    free_space_margin_m: float
    collision_weight: float  # 0: no collision term
    prior_weight: float  # scale of the quadratic prior (the soft and the velocity prior); 0: none


@numba.njit(cache=True)
def _clock():
    """Seconds (``time.perf_counter``); read only when profiling."""
    with numba.objmode(t="float64"):
        t = time.perf_counter()
    return t


@numba.njit(cache=True)
def _attach(frames, segment_joints, seg, surface, normals, dist, max_distance, joints, local, local_normals, weights):
    """Attach each closest point to its joint frame; weights 1 (0 beyond ``max_distance``),
    normalised to sum to one (each energy term is a mean over its points). Returns the sum
    before normalising."""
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


@numba.njit(cache=True)
def limit_energy(theta, lower, upper, limit_weight):
    """The joint-limit penalty ``0.5 w |theta - clip(theta)|^2`` (m^2)."""
    e = 0.0
    for d in range(theta.shape[0]):
        v = theta[d] - min(max(theta[d], lower[d]), upper[d])
        e += v * v
    return 0.5 * limit_weight * e


@numba.njit(cache=True)
def prior_energy(theta, prior_Q, prior_mean, weight):
    """The soft prior ``0.5 w (theta - mu)^T Q (theta - mu)`` (m^2): ``Q`` (26, 26) projects
    onto what a subspace cannot express (``I - B B^T`` on the posture, zero on the pose), so the
    energy is the squared distance of the posture from the subspace through ``mu`` (26,)."""
    n = theta.shape[0]
    e = 0.0
    for a in range(n):
        da = theta[a] - prior_mean[a]
        if da == 0.0:
            continue
        row = 0.0
        for b in range(n):
            row += prior_Q[a, b] * (theta[b] - prior_mean[b])
        e += da * row
    return 0.5 * weight * e


@numba.njit(cache=True)
def add_prior(theta, prior_Q, prior_mean, weight, H, g):
    """Add the soft prior's Gauss-Newton terms to ``H`` (26, 26) and ``g`` (26,) (``g`` is
    the descent direction, minus the gradient); returns its energy."""
    n = theta.shape[0]
    e = 0.0
    for a in range(n):
        row = 0.0
        for b in range(n):
            H[a, b] += weight * prior_Q[a, b]
            row += prior_Q[a, b] * (theta[b] - prior_mean[b])
        g[a] -= weight * row
        e += (theta[a] - prior_mean[a]) * row  # (the energy from the same rows)
    return 0.5 * weight * e


@numba.njit(cache=True)
def apply_step_into(theta, delta, out):
    """``theta`` moved by ``delta`` (each (26,)) into ``out``: translation and angles add, the
    orientation composes (``delta[3:6]`` is a rotation increment on the left, camera frame)."""
    for d in range(theta.shape[0]):
        out[d] = theta[d] + delta[d]
    compose_rotvec_into(delta[3:6], theta[3:6], out[3:6])


@numba.njit(cache=True)
def _trust_region(delta, max_step):
    """Scale ``delta`` down so that no angle (orientation or joint) moves more than ``max_step``."""
    largest = 0.0
    for d in range(3, delta.shape[0]):
        largest = max(largest, abs(delta[d]))
    if largest > max_step:
        scale = max_step / largest
        for d in range(delta.shape[0]):
            delta[d] *= scale


@numba.njit(cache=True)
def full_step(theta, H, g, lam, damping, mode, distal_mask, lower, upper, max_step, out):
    """Damped step in the full space into ``out``, clipped to the limits: angles at a limit whose
    descent direction (``g = -gradient``) leaves the range are held (the active set), and so
    are the posture angles (``RIGID``) or the distal ones (``BASE``) in the coarse rounds."""
    n = theta.shape[0]
    held = np.zeros(n, dtype=np.bool_)
    any_held = False
    for d in range(N_POSE, n):
        h = (theta[d] <= lower[d] and g[d] < 0) or (theta[d] >= upper[d] and g[d] > 0)
        if mode == RIGID:
            h = True
        elif mode == BASE:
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
    apply_step_into(theta, delta, out)
    for d in range(n):
        out[d] = min(max(out[d], lower[d]), upper[d])


@numba.njit(cache=True)
def subspace_step(theta, H, g, energy, lam, damping, mode, M, lower, upper, limit_weight, max_step, out):
    """Damped step ``M delta_alpha`` in the subspace of ``M`` (26, m) into ``out``, with the
    limit penalty as Gauss-Newton terms on the violated angles; in the rigid rounds only the
    six pose coefficients move. Returns the energy at ``theta`` including the penalty."""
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
    if mode == RIGID:
        delta_alpha = np.zeros(m)
        delta_alpha[:N_POSE] = np.linalg.solve(np.ascontiguousarray(Hs[:N_POSE, :N_POSE]), gs[:N_POSE])
    else:
        delta_alpha = np.linalg.solve(Hs, gs)
    delta = M @ delta_alpha
    _trust_region(delta, max_step)
    apply_step_into(theta, delta, out)
    return energy


def solve_loop(model, settings, targets, target_normals, theta0, basis, use_subspace, distal_mask, n_threads,
               theta_out, timings, sample_joints, sample_local, silhouette, prior_Q, prior_mean, sample_radii,
               free_depth, pairs, objects, checked):  # fmt: skip
    """Fit the hand to ``targets`` (k, 3) from ``theta0`` (26,), already clipped (full space) or
    projected onto the subspace of ``basis`` (26, m) (``use_subspace``).

    With ``settings.silhouette_weight > 0``, the model points ``sample_joints`` (n,),
    ``sample_local`` (n, 3) that project outside the hand mask ``silhouette`` (the arrays of
    :meth:`handik.solve.silhouette.SilhouetteMap.arrays`) are pulled towards it in each round
    (:func:`handik.solve.silhouette.silhouette_targets`); n = 0: no silhouette term. With
    ``settings.free_space_weight > 0`` the same samples (their capsules' radii ``sample_radii``
    (n,)) that lie in front of the depth ``free_depth`` (the map's cells, m) are pushed behind
    it (:func:`handik.solve.free_space.free_space_targets`). With ``settings.collision_weight >
    0`` the capsule pairs ``pairs`` (M, 2) that overlap are pushed apart
    (:func:`handik.solve.collisions.collision_targets`), and the hand's capsules (those
    ``checked`` (S,) bool) are kept out of the fixed capsules ``objects`` = ``(starts (O, 3),
    ends (O, 3), radii (O,))`` (an object held in the hand; O = 0: none;
    :func:`handik.solve.collisions.object_targets`). With ``settings.prior_weight > 0``, the
    quadratic prior :func:`prior_energy` of ``prior_Q`` (26, 26) and ``prior_mean`` (26,) is
    added to the energy (the soft prior of a full-space fit and the velocity prior, see
    :func:`handik.solve.ik._prior_arrays`).

    ``model`` is the :class:`handik.hand.model.KinematicArrays` of the hand; ``target_normals``
    (k, 3) is read only when ``settings.min_normal_cos > -1``; ``distal_mask`` (26,) marks the
    posture DoFs off the digits' base joints; ``n_threads`` splits the closest-point search.
    With ``timings`` of length 4 the seconds per stage (:data:`STAGES`) are added to it (about
    0.6 us per clock reading; length 0: no profiling). Writes the result into ``theta_out``
    and returns ``(iterations, energy, reason code, rounds, mean unsigned distance (m))``.
    """
    s = settings
    k = targets.shape[0]
    n_params = theta0.shape[0]
    n_joints = model.parents.shape[0]
    n_seg = model.segment_joints.shape[0]
    profile = timings.shape[0] > 0
    frames = np.empty((n_joints, 4, 4))
    axes_w = np.empty((n_params, 3))
    origins = np.empty((n_params, 3))
    starts = np.empty((n_seg, 3))
    ends = np.empty((n_seg, 3))
    seg = np.empty(k, dtype=np.int64)
    surface = np.empty((k, 3))
    dist = np.empty(k)
    normals = np.empty((k, 3))
    # the attached points: the k data correspondences, the n model samples (silhouette, free
    # space), two points per capsule pair (collisions), then one per capsule and held object
    n_samples = sample_joints.shape[0] if s.silhouette_weight > 0.0 or s.free_space_weight > 0.0 else 0
    n_pairs = pairs.shape[0] if s.collision_weight > 0.0 else 0
    o_starts, o_ends, o_radii = objects
    n_objects = o_radii.shape[0] if s.collision_weight > 0.0 else 0
    n_all = k + n_samples + 2 * n_pairs + n_objects * n_seg
    joints = np.zeros(n_all, dtype=np.int64)
    local = np.zeros((n_all, 3))  # (zero, not garbage: a slot of weight 0 must add 0, not 0 * nan)
    local_normals = np.zeros((n_all, 3))  # (the model terms' stay zero: point to point)
    weights = np.empty(n_all)
    if n_all > k:
        all_targets = np.zeros((n_all, 3))
        all_targets[:k] = targets
    else:
        all_targets = targets  # (no copy of the targets where there is no silhouette term)
    for i in range(n_samples):
        joints[k + i] = sample_joints[i]
        local[k + i] = sample_local[i]
    sil_inside, sil_v, sil_u, sil_grid = silhouette
    prior = s.prior_weight
    H = np.empty((n_params, n_params))
    g = np.empty(n_params)
    moments = np.empty((n_joints, N_MOMENTS))
    theta = theta0.copy()
    candidate = np.empty(n_params)
    query_normals = target_normals if s.min_normal_cos > -1.0 else normals

    lam = s.initial_lambda
    iterations = 0
    reason = MAX_ROUNDS
    energy_now = np.inf
    rounds = 0
    t0 = t1 = 0.0
    for r in range(1, s.max_rounds + 1):
        rounds = r
        if profile:
            t0 = _clock()
        # correspondences at theta
        joint_frames(theta, model.parents, model.offsets, model.rest_rotations, model.joint_dofs, model.dof_axes,
                     frames, axes_w, origins)  # fmt: skip
        world_capsules_into(frames, model.segment_joints, model.segment_starts, model.segment_ends, starts, ends)
        closest_points(targets, starts, ends, model.segment_radii, seg, surface, dist, normals, query_normals,
                       s.min_normal_cos, n_threads)  # fmt: skip
        if _attach(frames, model.segment_joints, seg, surface, normals, dist, s.max_distance_m, joints, local,
                   local_normals, weights) == 0.0:  # fmt: skip
            reason = NO_POINTS
            break
        if n_samples > 0:
            sample_targets, sample_weights = all_targets[k : k + n_samples], weights[k : k + n_samples]
            silhouette_targets(frames, sample_joints, sample_local, sil_inside, sil_v, sil_u, sil_grid,
                               s.silhouette_weight, sample_targets, sample_weights)  # fmt: skip
            if s.free_space_weight > 0.0:
                free_space_targets(frames, sample_joints, sample_local, sample_radii, sil_inside, free_depth,
                                   sil_grid, s.free_space_weight, s.free_space_margin_m, sample_targets,
                                   sample_weights)  # fmt: skip
        if n_pairs > 0:
            c = k + n_samples
            collision_targets(frames, model.segment_joints, starts, ends, model.segment_radii, pairs,
                              s.collision_weight, joints[c:], local[c:], all_targets[c:], weights[c:])  # fmt: skip
        if n_objects > 0:
            c = k + n_samples + 2 * n_pairs
            object_targets(frames, model.segment_joints, starts, ends, model.segment_radii, checked, o_starts,
                           o_ends, o_radii, s.collision_weight, joints[c:], local[c:], all_targets[c:],
                           weights[c:])  # fmt: skip
        start_energy = limit_energy(theta, model.lower, model.upper, s.limit_weight) + energy(
            frames, joints, local, all_targets, weights, local_normals, s.plane_weight
        )
        if prior > 0.0:
            start_energy += prior_energy(theta, prior_Q, prior_mean, prior)
        if profile:
            t1 = _clock()
            timings[0] += t1 - t0
        energy_now = start_energy
        largest_step = 0.0
        stalled = False
        mode = RIGID if r <= s.rigid_rounds else (BASE if r <= s.rigid_rounds + s.base_rounds else ALL)
        for _ in range(s.iterations_per_round):
            iterations += 1
            if profile:
                t0 = _clock()
            joint_frames(theta, model.parents, model.offsets, model.rest_rotations, model.joint_dofs,
                         model.dof_axes, frames, axes_w, origins)  # fmt: skip
            energy_now = normal_equations(frames, axes_w, origins, model.chain_dofs, joints, local, all_targets,
                                          weights, local_normals, s.plane_weight, moments, H, g)  # fmt: skip
            if prior > 0.0:
                energy_now += add_prior(theta, prior_Q, prior_mean, prior, H, g)
            if profile:
                t1 = _clock()
                timings[1] += t1 - t0
            if use_subspace:
                energy_now = subspace_step(theta, H, g, energy_now, lam, s.damping, mode, basis, model.lower,
                                           model.upper, s.limit_weight, s.max_step_rad, candidate)  # fmt: skip
            else:
                full_step(theta, H, g, lam, s.damping, mode, distal_mask, model.lower, model.upper, s.max_step_rad,
                          candidate)  # fmt: skip
            if profile:
                t0 = _clock()
                timings[2] += t0 - t1
            joint_frames(candidate, model.parents, model.offsets, model.rest_rotations, model.joint_dofs,
                         model.dof_axes, frames, axes_w, origins)  # fmt: skip
            new_energy = limit_energy(candidate, model.lower, model.upper, s.limit_weight) + energy(
                frames, joints, local, all_targets, weights, local_normals, s.plane_weight
            )
            if prior > 0.0:
                new_energy += prior_energy(candidate, prior_Q, prior_mean, prior)
            if profile:
                timings[3] += _clock() - t0
            if new_energy < energy_now:
                step = 0.0
                for d in range(n_params):
                    step = max(step, abs(candidate[d] - theta[d]))
                largest_step = max(largest_step, step)
                theta[:] = candidate
                energy_now = new_energy
                lam = max(lam / 3.0, s.min_lambda)
                if energy_now < s.min_energy:
                    break
            else:
                lam *= 5.0
                if lam > s.max_lambda:
                    stalled = True
                    break
        done = energy_now < s.min_energy or (
            largest_step < s.step_tolerance or start_energy - energy_now <= s.energy_tolerance * start_energy
        )
        if r <= s.rigid_rounds + s.base_rounds:
            continue  # the coarse start runs its rounds whatever happens
        if done:
            reason = CONVERGED
            break
        if stalled:
            reason = STALLED
            break
    theta_out[:] = theta
    distance = mean_distance_loop(model, targets, theta, n_threads, dist)
    return iterations, energy_now, reason, rounds, distance


def distances_loop(model, targets, theta, n_threads, out):
    """Signed distances (m) of ``targets`` (k, 3) to the surface of the hand at ``theta`` (26,),
    into ``out`` (k,)."""
    n_params = theta.shape[0]
    n_seg = model.segment_joints.shape[0]
    k = targets.shape[0]
    frames = np.empty((model.parents.shape[0], 4, 4))
    axes_w = np.empty((n_params, 3))
    origins = np.empty((n_params, 3))
    starts = np.empty((n_seg, 3))
    ends = np.empty((n_seg, 3))
    seg = np.empty(k, dtype=np.int64)
    surface = np.empty((k, 3))
    normals = np.empty((k, 3))
    joint_frames(theta, model.parents, model.offsets, model.rest_rotations, model.joint_dofs, model.dof_axes, frames,
                 axes_w, origins)  # fmt: skip
    world_capsules_into(frames, model.segment_joints, model.segment_starts, model.segment_ends, starts, ends)
    closest_points(targets, starts, ends, model.segment_radii, seg, surface, out, normals, normals, -2.0, n_threads)


def mean_distance_loop(model, targets, theta, n_threads, out):
    """Mean unsigned distance (m) of ``targets`` (k, 3) to the surface at ``theta`` (``out``
    (k,) receives the signed distances)."""
    distances_loop(model, targets, theta, n_threads, out)
    total = 0.0
    for i in range(targets.shape[0]):
        total += abs(out[i])
    return total / targets.shape[0]


# compiled callers (the solve loop) get these two compiled from the same source
@overload(distances_loop, jit_options={"cache": True})
def _distances_loop_compiled(model, targets, theta, n_threads, out):
    return distances_loop


@overload(mean_distance_loop, jit_options={"cache": True})
def _mean_distance_loop_compiled(model, targets, theta, n_threads, out):
    return mean_distance_loop


class Loop(NamedTuple):
    """One way to run the loop: its name, :func:`solve_loop` and :func:`distances_loop`."""

    name: str
    solve: Callable
    distances: Callable


def _distances(model, targets, theta, n_threads, out):
    # the compiled entry point; distances_loop itself must not be one too, or its cache entry
    # (the same function, the same name) would be shared with its compiled-in copy above
    distances_loop(model, targets, theta, n_threads, out)


COMPILED = Loop("compiled", numba.njit(cache=True, nogil=True)(solve_loop), numba.njit(cache=True)(_distances))
INTERPRETED = Loop("interpreted", solve_loop, distances_loop)
