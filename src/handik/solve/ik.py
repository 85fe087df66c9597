"""Full-DoF inverse kinematics: damped Gauss-Newton (Levenberg-Marquardt) on point
correspondences between target points and their closest points on the capsule hand.

Each *round* matches every target ``t_i`` to its closest model surface point ``p_i`` and
attaches ``p_i`` to its segment; then up to ``iterations_per_round`` damped Gauss-Newton
iterations move those attached points towards their targets (paper eqs. 1-2):

    (J^T W Q J + D + lambda diag(J^T W Q J)) delta = J^T W Q (t - p(theta))

``Q = I + plane_weight n n^T`` adds a point-to-plane term to the paper's point-to-point
energy: point-to-point ICP slides points along the surface only linearly (a median of 135
iterations on the acceptance test below, against 50 with ``plane_weight=10``), while the plane
term gives those directions Gauss-Newton convergence.

``D`` is the paper's diagonal damping; ``lambda`` is the Levenberg-Marquardt factor, lowered
after a step that decreases the energy and raised (the step rejected) otherwise; a trust
region caps the largest angle change per step. Joint limits are kept by projection with an
active set: an angle at a limit whose descent direction points out of the range is held for
that step, the others are solved for, and the result is clipped. The orientation
``theta[3:6]`` is updated through a left rotation increment (no gimbal lock).

Robustness to a poor start comes from going coarse to fine: a few rigid rounds (pose only,
the paper's rigid ICP), then rounds with the digits' base joints free, then everything; and,
when target normals are given, from matching a target only to model points whose normal
agrees with its own, which keeps points off the back of a neighbouring finger.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np
import scipy.spatial

from handik.geometry.capsules import closest_points_into, closest_points_reference, signed_distances
from handik.geometry.rotations import compose_rotvec_into
from handik.hand.jacobian import (
    attached_energy,
    attached_energy_reference,
    normal_equations_into,
    normal_equations_reference,
)
from handik.hand.kinematics import fk_into, kinematics_reference
from handik.hand.layout import N_JOINTS, N_PARAMS, N_POSE
from handik.hand.model import HandModel
from handik.hand.surface import surface_samples
from handik.solve.ik_kernel import REASONS, STAGES, solve_kernel
from handik.solve.subspace import Subspace

PATHS = ("fast", "reference")


@dataclass(frozen=True)
class IKConfig:
    """Settings of :class:`IKSolver`.

    Attributes
    ----------
    max_rounds : int
        Correspondence rounds at most (closest points recomputed at the start of each).
    iterations_per_round : int
        Gauss-Newton iterations per round (the paper: converges in 5-10).
    damping : float
        The paper's diagonal damping ``D`` (per parameter, in the energy's units: m^2 per unit
        of the parameter squared, the energy being a mean over points).
    initial_lambda, min_lambda, max_lambda : float
        Levenberg-Marquardt factor on ``diag(J^T W J)``: start, floor and give-up value.
    step_tolerance : float
        Converged when a round's largest accepted step is below this (m or rad).
    energy_tolerance : float
        ... or when a round lowers the energy by less than this fraction ...
    min_energy : float
        ... or when the energy (m^2, mean 0.5 |r|^2) is below this.
    max_distance_m : float or None
        Correspondences farther than this are dropped (robustness to outliers); None keeps all.
    plane_weight : float
        Weight of a point-to-plane term added to the point-to-point energy (0: pure
        point-to-point, as in the paper).
    model_to_data : str
        Also pull fixed samples of the model surface to their nearest targets, so that a part
        of the hand that no target is matched to cannot drift into empty space: ``"all"``
        samples (data covering the whole hand), ``"visible"`` (only samples facing the camera
        at the origin: single-view depth data) or ``"none"`` (data-to-model only).
    model_to_data_weight : float
        Weight of the model-to-data mean energy relative to the data-to-model one.
    model_samples : int
        Number of model surface samples.
    model_gap_spacings : float
        After those rounds, a model sample is still pulled if its nearest target is more than
        this many median target spacings away (a part of the hand where there is no data).
    min_normal_cos : float
        With target normals: the smallest cosine between a target's normal and the normal of
        the model point it may be matched to.
    rigid_rounds : int
        Rounds at the start that move only the six pose parameters (rigid ICP).
    base_rounds : int
        Then rounds that move the pose and the digits' base joints only (MCP, thumb CMC), so
        that distal joints are not fitted to correspondences that a proximal error spoiled.
    max_step_rad : float
        Trust region: a step whose largest angle change exceeds this is scaled down to it.
    limit_weight : float
        In a subspace, weight of the penalty ``0.5 w (theta - clip(theta))^2`` that keeps the
        angles in their limits (m^2 per rad^2: 0.1 makes a 1 degree violation cost as much as
        a mean point error of about 5 mm).
    model_to_data_rounds : int
        Rounds that pull every model sample to its nearest target; later rounds pull only
        samples in a gap of the data, because a sample's nearest target lies up to about half
        the target spacing away, which would bias the final fit.
    """

    max_rounds: int = 100
    iterations_per_round: int = 2
    damping: float = 1e-9
    initial_lambda: float = 1e-3
    min_lambda: float = 1e-7
    max_lambda: float = 1e6
    step_tolerance: float = 1e-7
    energy_tolerance: float = 1e-9
    min_energy: float = 1e-16
    max_distance_m: float | None = None
    plane_weight: float = 10.0
    model_to_data: str = "none"
    model_to_data_weight: float = 1.0
    model_samples: int = 400
    model_to_data_rounds: int = 10
    rigid_rounds: int = 3
    base_rounds: int = 3
    min_normal_cos: float = 0.0
    model_gap_spacings: float = 4.0
    max_step_rad: float = 0.05
    limit_weight: float = 0.1


@dataclass
class IKResult:
    """Outcome of :meth:`IKSolver.solve`.

    Attributes
    ----------
    theta : ndarray, shape (26,)
    converged : bool
    iterations : int
        Gauss-Newton iterations run (accepted and rejected).
    energy : float
        Final mean ``0.5 |t - p|^2`` over the used correspondences (m^2).
    reason : str
        ``"converged"``, ``"max_rounds"``, ``"stalled"`` (no step lowers the energy even at
        maximum damping) or ``"no_points"``.
    rounds : int
        Correspondence rounds run.
    mean_distance_m : float
        Mean unsigned distance from the targets to the model surface at ``theta`` (m).
    """

    theta: np.ndarray
    converged: bool
    iterations: int
    energy: float
    reason: str
    rounds: int = 0
    mean_distance_m: float = float("nan")
    history: list[float] = field(default_factory=list, repr=False)


def apply_step(theta: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``theta`` moved by a solver step: translation and angles add, orientation composes.

    Parameters
    ----------
    theta, delta : ndarray, shape (26,)
        ``delta[3:6]`` is a rotation increment applied on the left (camera frame).
    """
    out = theta + delta
    compose_rotvec_into(delta[3:6], theta[3:6], out[3:6])
    return out


class IKSolver:
    """Fits the hand to target points in the full 26-parameter space.

    Holds the model, the configuration and per-solve workspace (allocated once per size of the
    target set, not per iteration). The attached points are the ``k`` data-to-model
    correspondences followed by the ``m`` model-to-data ones.

    ``path`` picks the implementation: ``"fast"`` runs a whole solve in one numba kernel
    (:mod:`handik.solve.ik_kernel`; with ``model_to_data`` on, this loop on numba kernels);
    ``"reference"`` runs this loop on plain NumPy kernels (no target normals). Both take the
    same decisions and agree to rounding (the tests: 1e-9 in theta).
    """

    def __init__(self, model: HandModel, config: IKConfig | None = None, path: str = "fast") -> None:
        if path not in PATHS:
            raise ValueError(f"path must be one of {', '.join(PATHS)}, got {path!r}")
        self.model = model
        self.path = path
        self.profile: np.ndarray | None = None  # set to zeros(4) to add seconds per STAGES (fast path)
        # threads of the closest-point search (fast path). One by default: two gained 7% on an
        # idle machine (k = 512) and lost 10-100x whenever another process held the other core,
        # as every parallel loop then waits for a descheduled thread.
        self.threads = 1
        self._compiled = path == "fast"  # False: the Python loop on numba kernels (tests)
        self.config = config or IKConfig()
        self._arrays = model.arrays
        self._frames = np.empty((N_JOINTS, 4, 4))
        self._axes = np.empty((N_PARAMS, 3))
        self._origins = np.empty((N_PARAMS, 3))
        self._JtJ = np.empty((N_PARAMS, N_PARAMS))
        self._Jtr = np.empty(N_PARAMS)
        cfg = self.config
        if cfg.model_to_data not in ("none", "all", "visible"):
            raise ValueError(f"model_to_data must be 'none', 'all' or 'visible', got {cfg.model_to_data!r}")
        m = 0 if cfg.model_to_data == "none" else cfg.model_samples
        self._samples = surface_samples(model, m) if m else None
        self._m = m
        self._k = -1
        self._target_normals: np.ndarray | None = None
        # posture DoFs not on a digit's base joint (the joint attached to the palm)
        base = {int(d) for j in range(N_JOINTS) if model.parents[j] == 0 for d in model.joint_dofs[j] if d >= 0}
        self._distal_mask = np.array([d >= N_POSE and d not in base for d in range(N_PARAMS)])

    # -- pieces ---------------------------------------------------------------------------------

    def _fk(self, theta: np.ndarray) -> None:
        a = self._arrays
        if self.path == "reference":
            self._frames[:], self._axes[:], self._origins[:] = kinematics_reference(self.model, theta)
            return
        fk_into(theta, a.parents, a.offsets, a.rest_rotations, a.joint_dofs, a.dof_axes,
                self._frames, self._axes, self._origins)  # fmt: skip

    def _closest(self, targets, capsules, query_normals, min_cos) -> None:
        """Closest points of ``targets`` at the current capsules into the workspace."""
        if self.path == "reference":
            if min_cos > -1.0:
                raise ValueError("the reference path does not match with target normals")
            self._seg[:], self._surface[:], self._dist[:], self._normals[:] = closest_points_reference(
                targets, *capsules
            )
            return
        closest_points_into(targets, *capsules, self._seg, self._surface, self._dist, self._normals, query_normals,
                            min_cos)  # fmt: skip

    def _allocate(self, k: int) -> None:
        if k != self._k:
            self._k = k
            n = k + self._m
            self._seg = np.empty(k, dtype=np.int64)
            self._surface = np.empty((k, 3))
            self._dist = np.empty(k)
            self._normals = np.empty((k, 3))
            self._joints = np.empty(n, dtype=np.int64)
            self._local = np.empty((n, 3))
            self._local_normals = np.empty((n, 3))
            self._weights = np.empty(n)
            self._targets = np.empty((n, 3))
            if self._m:
                self._joints[k:] = self._samples.joints
                self._local[k:] = self._samples.points
                self._local_normals[k:] = self._samples.normals

    def _world_capsules(self):
        a = self._arrays
        F = self._frames[a.segment_joints]
        starts = np.einsum("sij,sj->si", F[:, :3, :3], a.segment_starts) + F[:, :3, 3]
        ends = np.einsum("sij,sj->si", F[:, :3, :3], a.segment_ends) + F[:, :3, 3]
        return starts, ends, a.segment_radii

    def distances(self, theta: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Signed distances (m) from ``targets`` (k, 3) to the model surface at ``theta``."""
        self._allocate(len(targets))
        self._fk(theta)
        self._closest(targets, self._world_capsules(), self._normals, -2.0)
        return self._dist.copy()

    def correspond(self, theta: np.ndarray, targets: np.ndarray, tree=None, model_gap_m: float | None = 0.0) -> None:
        """Match targets and model samples at ``theta`` and attach the model points.

        Data to model: each target to its closest point on the capsules. Model to data: each
        surface sample that lies on the union's boundary (and faces the camera, with
        ``model_to_data="visible"``) to its nearest target, found in ``tree`` (a
        ``scipy.spatial.cKDTree`` of the targets), if that target is farther than
        ``model_gap_m``; ``None`` turns the model-to-data term off.
        """
        cfg = self.config
        k = self._k
        self._fk(theta)
        capsules = self._world_capsules()
        normals = self._target_normals if self._target_normals is not None else self._normals
        self._closest(targets, capsules, normals, -2.0 if self._target_normals is None else cfg.min_normal_cos)
        joints = self._joints[:k]
        np.take(self._arrays.segment_joints, self._seg, out=joints)
        Fj = self._frames[joints]
        # local = R^T (p - o)
        self._local[:k] = np.einsum("kji,kj->ki", Fj[:, :3, :3], self._surface - Fj[:, :3, 3])
        self._local_normals[:k] = np.einsum("kji,kj->ki", Fj[:, :3, :3], self._normals)
        self._targets[:k] = targets
        w = self._weights[:k]
        w[:] = 1.0
        if cfg.max_distance_m is not None:
            w[np.abs(self._dist) > cfg.max_distance_m] = 0.0
        if w.sum() > 0:
            w /= w.sum()  # each energy term is a mean over its points
        if self._m:
            if model_gap_m is not None:
                self._correspond_model_to_data(capsules, tree, model_gap_m)
            else:
                self._weights[k:] = 0.0

    def _correspond_model_to_data(self, capsules, tree, gap_m: float) -> None:
        cfg = self.config
        k = self._k
        Fs = self._frames[self._joints[k:]]
        world = np.einsum("mij,mj->mi", Fs[:, :3, :3], self._local[k:]) + Fs[:, :3, 3]
        normals = np.einsum("mij,mj->mi", Fs[:, :3, :3], self._local_normals[k:])
        keep = signed_distances(world, *capsules) > -1e-7  # not buried inside another capsule at this posture
        if cfg.model_to_data == "visible":  # the camera sits at the origin of the camera frame
            keep &= np.einsum("mi,mi->m", normals, world) < 0.0
        candidates = max(int(keep.sum()), 1)
        distance, nearest = tree.query(world)
        keep &= distance >= gap_m
        if cfg.max_distance_m is not None:
            keep &= distance <= cfg.max_distance_m
        self._targets[k:] = tree.data[nearest]
        # normalised by the candidates, not the kept ones: the term is the unexplained share
        self._weights[k:] = keep * (cfg.model_to_data_weight / candidates)

    def energy(self, theta: np.ndarray) -> float:
        """Energy of the current attached correspondences at ``theta`` (plus the limit penalty)."""
        self._fk(theta)
        kernel = attached_energy_reference if self.path == "reference" else attached_energy
        return self._limit_energy(theta) + kernel(
            self._frames, self._joints, self._local, self._targets, self._weights, self._local_normals,
            self.config.plane_weight,
        )  # fmt: skip

    def step(
        self, theta: np.ndarray, lam: float, frozen: np.ndarray | None = None, subspace: Subspace | None = None
    ) -> tuple[np.ndarray, float]:
        """One damped Gauss-Newton step from ``theta``: ``(theta_new, energy at theta)``.

        In the full space ``theta_new`` is projected into the joint limits. In a subspace
        (``theta = M alpha + mu``) the step is ``M delta_alpha`` from the reduced system
        ``M^T H M``, and the limits act as penalty terms (clipping would leave the subspace).
        ``frozen`` (26,) holds parameters still (in a subspace only all-or-nothing: the rigid
        rounds hold every posture coefficient). The caller decides acceptance.
        """
        self._fk(theta)
        H, g = self._JtJ, self._Jtr
        args = (self._frames, self._axes, self._origins, self._arrays.chain_dofs, self._joints, self._local,
                self._targets, self._weights, self._local_normals, self.config.plane_weight)  # fmt: skip
        if self.path == "reference":
            H[:], g[:], energy = normal_equations_reference(*args)
        else:
            energy = normal_equations_into(*args, H, g)
        if subspace is not None and not subspace.is_full:
            return self._subspace_step(theta, lam, frozen, subspace, H, g, energy)
        A = H + np.diag(self.config.damping + lam * np.diag(H))
        lower, upper = self.model.lower, self.model.upper
        # active set: angles at a limit whose descent direction (g = -gradient) leaves the range
        held = ((theta <= lower) & (g < 0)) | ((theta >= upper) & (g > 0))
        held[:N_POSE] = False
        if frozen is not None:
            held |= frozen
        if held.any():
            free = ~held
            delta = np.zeros(N_PARAMS)
            delta[free] = np.linalg.solve(A[np.ix_(free, free)], g[free])
        else:
            delta = np.linalg.solve(A, g)
        # trust region: no angle moves more than max_step_rad in one iteration
        largest = np.max(np.abs(delta[3:]))
        if largest > self.config.max_step_rad:
            delta *= self.config.max_step_rad / largest
        return np.clip(apply_step(theta, delta), lower, upper), energy

    def _subspace_step(self, theta, lam, frozen, subspace, H, g, energy):
        cfg = self.config
        lower, upper = self.model.lower, self.model.upper
        # limit penalty 0.5 w |theta - clip(theta)|^2: Gauss-Newton terms on the violated angles
        violation = theta - np.clip(theta, lower, upper)
        active = violation != 0
        H = H.copy()
        g = g.copy()
        H[active, active] += cfg.limit_weight
        g[active] -= cfg.limit_weight * violation[active]
        energy += 0.5 * cfg.limit_weight * float(violation @ violation)
        M = subspace.basis
        Hs = M.T @ H @ M
        gs = M.T @ g
        A = Hs + np.diag(cfg.damping + lam * np.diag(Hs))
        m = subspace.dim
        if frozen is not None and frozen[N_POSE:].all():  # the rigid rounds; the others move all of alpha
            delta_alpha = np.zeros(m)
            delta_alpha[:N_POSE] = np.linalg.solve(A[:N_POSE, :N_POSE], gs[:N_POSE])
        else:
            delta_alpha = np.linalg.solve(A, gs)
        delta = M @ delta_alpha
        largest = np.max(np.abs(delta[3:]))
        if largest > cfg.max_step_rad:
            delta *= cfg.max_step_rad / largest
        return apply_step(theta, delta), energy

    def _limit_energy(self, theta: np.ndarray) -> float:
        violation = theta - np.clip(theta, self.model.lower, self.model.upper)
        return 0.5 * self.config.limit_weight * float(violation @ violation)

    # -- the loop -------------------------------------------------------------------------------

    def solve(
        self,
        targets: np.ndarray,
        theta0: np.ndarray,
        target_normals: np.ndarray | None = None,
        subspace: Subspace | None = None,
    ) -> IKResult:
        """Fit the hand to ``targets``.

        Parameters
        ----------
        targets : ndarray, shape (k, 3)
            Target points in the camera frame (m).
        theta0 : ndarray, shape (26,)
            Initial parameters; clipped into the joint limits first.
        target_normals : ndarray, shape (k, 3), optional
            Unit outward surface normals at the targets (for example estimated from a depth
            image); a target is then matched only to model points whose normal agrees within
            ``min_normal_cos``, which keeps it off the back of a neighbouring finger.
        subspace : Subspace, optional
            Optimise ``theta = M alpha + mu`` (default: the full space). ``theta0`` is first
            moved to the nearest point of the subspace, which is also how an estimate made in
            one basis is carried into another.
        """
        targets = np.ascontiguousarray(targets, dtype=np.float64)
        if targets.ndim != 2 or targets.shape[1] != 3:
            raise ValueError(f"targets must have shape (k, 3), got {targets.shape}")
        theta0 = np.asarray(theta0, dtype=np.float64)
        if theta0.shape != (N_PARAMS,):
            raise ValueError(f"theta0 must have shape ({N_PARAMS},), got {theta0.shape}")
        if not (np.all(np.isfinite(targets)) and np.all(np.isfinite(theta0))):
            raise ValueError("targets and theta0 must be finite")
        if target_normals is not None:
            target_normals = np.ascontiguousarray(target_normals, dtype=np.float64)
            if target_normals.shape != targets.shape:
                raise ValueError(f"target_normals must have shape {targets.shape}, got {target_normals.shape}")
        self._target_normals = target_normals
        cfg = self.config
        if subspace is not None and subspace.is_full:
            subspace = None
        theta = self.model.clip_to_limits(theta0.copy()) if subspace is None else subspace.project(theta0)
        if len(targets) == 0:
            return IKResult(theta, False, 0, 0.0, "no_points")
        if self._compiled and not self._m:
            return self._solve_compiled(targets, theta, target_normals, subspace)
        self._allocate(len(targets))
        tree = scipy.spatial.cKDTree(targets) if self._m else None
        lam = cfg.initial_lambda
        iterations = 0
        history: list[float] = []
        reason = "max_rounds"
        energy = np.inf
        rounds = 0
        # Phase 1 (if model samples are used) includes the model-to-data term; phase 2 drops it
        # and runs to convergence on the unbiased data-to-model energy.
        two_way = self._m > 0
        gap = None
        if self._m:
            # later, only model samples in a gap of the data (no target within a few target
            # spacings) are pulled: none are at the true fit, so the fit stays unbiased
            spacing = np.median(tree.query(targets, k=2)[0][:, 1]) if len(targets) > 1 else 0.0
            gap = cfg.model_gap_spacings * spacing
        for rounds in range(1, cfg.max_rounds + 1):
            if two_way and rounds > cfg.model_to_data_rounds + cfg.rigid_rounds + cfg.base_rounds:
                two_way = False
            self.correspond(theta, targets, tree, model_gap_m=0.0 if two_way else gap)
            if self._weights[: self._k].sum() == 0:
                reason = "no_points"
                break
            start_energy = self.energy(theta)
            energy = start_energy
            largest_step = 0.0
            stalled = False
            for _ in range(cfg.iterations_per_round):
                iterations += 1
                candidate, energy = self.step(theta, lam, frozen=self._frozen(rounds), subspace=subspace)
                new_energy = self.energy(candidate)
                if new_energy < energy:
                    largest_step = max(largest_step, _step_size(theta, candidate))
                    theta, energy = candidate, new_energy
                    lam = max(lam / 3.0, cfg.min_lambda)
                    if energy < cfg.min_energy:
                        break
                else:
                    lam *= 5.0
                    if lam > cfg.max_lambda:
                        stalled = True
                        break
            history.append(energy)
            done = energy < cfg.min_energy or (
                largest_step < cfg.step_tolerance or start_energy - energy <= cfg.energy_tolerance * start_energy
            )
            if rounds <= cfg.rigid_rounds + cfg.base_rounds:
                continue  # the coarse start runs its rounds whatever happens
            if two_way and (done or stalled):
                two_way, lam = False, cfg.initial_lambda  # on to phase 2
                continue
            if done:
                reason = "converged"
                break
            if stalled:
                reason = "stalled"
                break
        distance = self.mean_distance(theta, targets)
        return IKResult(
            theta=theta,
            converged=reason == "converged",
            iterations=iterations,
            energy=float(energy),
            reason=reason,
            rounds=rounds,
            mean_distance_m=distance,
            history=history,
        )

    def _solve_compiled(self, targets, theta, target_normals, subspace) -> IKResult:
        """The loop above in one numba call (data-to-model energy only)."""
        cfg, a = self.config, self._arrays
        normals = target_normals if target_normals is not None else targets
        min_cos = cfg.min_normal_cos if target_normals is not None else -2.0
        basis = _IDENTITY if subspace is None else subspace.basis
        out = np.empty(N_PARAMS)
        iterations, energy, reason, rounds, distance = solve_kernel(
            targets, normals, float(min_cos), theta,
            a.parents, a.offsets, a.rest_rotations, a.joint_dofs, a.dof_axes, a.chain_dofs,
            a.segment_joints, a.segment_starts, a.segment_ends, a.segment_radii, a.lower, a.upper, self._distal_mask,
            np.ascontiguousarray(basis), subspace is not None,
            cfg.max_rounds, cfg.iterations_per_round, cfg.damping, cfg.initial_lambda, cfg.min_lambda, cfg.max_lambda,
            cfg.step_tolerance, cfg.energy_tolerance, cfg.min_energy,
            np.inf if cfg.max_distance_m is None else float(cfg.max_distance_m), cfg.plane_weight,
            cfg.rigid_rounds, cfg.base_rounds, cfg.max_step_rad, cfg.limit_weight,
            min(self.threads, numba.get_num_threads()), out,
            self.profile is not None, self.profile if self.profile is not None else _NO_TIMINGS,
        )  # fmt: skip
        return IKResult(
            theta=out,
            converged=reason == 0,
            iterations=int(iterations),
            energy=float(energy),
            reason=REASONS[reason],
            rounds=int(rounds),
            mean_distance_m=float(distance),
        )

    def _frozen(self, round_number: int) -> np.ndarray | None:
        """Parameters held still in a round: coarse to fine along the kinematic tree."""
        cfg = self.config
        if round_number <= cfg.rigid_rounds:
            return _POSTURE_MASK
        if round_number <= cfg.rigid_rounds + cfg.base_rounds:
            return self._distal_mask
        return None

    def mean_distance(self, theta: np.ndarray, targets: np.ndarray) -> float:
        """Mean unsigned distance (m) from ``targets`` (k, 3) to the model surface at ``theta``."""
        return float(np.mean(np.abs(self.distances(theta, targets))))


_POSTURE_MASK = np.arange(N_PARAMS) >= N_POSE
_IDENTITY = np.eye(N_PARAMS)
_IDENTITY.setflags(write=False)  # read-only like every Subspace basis: one compiled signature
_NO_TIMINGS = np.zeros(len(STAGES))


def _step_size(theta: np.ndarray, new: np.ndarray) -> float:
    return float(np.max(np.abs(new - theta)))


def solve_ik(model: HandModel, targets: np.ndarray, theta0: np.ndarray, config: IKConfig | None = None) -> IKResult:
    """Fit ``model`` to ``targets`` (k, 3) from ``theta0`` (26,); see :class:`IKSolver`."""
    return IKSolver(model, config).solve(targets, theta0)


__all__ = ["IKConfig", "IKResult", "IKSolver", "apply_step", "solve_ik"]
