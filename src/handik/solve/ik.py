"""Inverse kinematics on point correspondences: :class:`IKSolver` fits the hand to target points.

The solver is the loop of :mod:`handik.solve.lm` (damped Gauss-Newton with Levenberg-Marquardt
step control, joint limits, coarse-to-fine rounds) with its settings and checks around it. It
runs in the full 26-parameter space or in a :class:`handik.solve.subspace.Subspace`; ``loop``
picks how: :data:`handik.solve.lm.COMPILED` (numba) or :data:`handik.solve.lm.INTERPRETED`
(Python, every stage on its NumPy specification), which take the same decisions and agree to
rounding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from handik.hand.layout import N_JOINTS, N_PARAMS, N_POSE
from handik.hand.model import HandModel
from handik.solve import lm
from handik.solve.collisions import checked_segments, collision_pairs
from handik.solve.silhouette import NO_DEPTH, NO_MAP, SilhouetteMap, model_sample_radii, model_samples
from handik.solve.subspace import Subspace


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
        Converged when a round's largest accepted step is below this (m or rad) ...
    energy_tolerance : float
        ... or when a round lowers the energy by less than this fraction ...
    min_energy : float
        ... or when the energy (m^2, mean 0.5 |r|^2) is below this.
    max_distance_m : float or None
        Correspondences farther than this are dropped (robustness to outliers); None keeps all.
    plane_weight : float
        Weight of a point-to-plane term added to the point-to-point energy (0: pure
        point-to-point, as in the paper); it lets points slide along the surface in a few
        Gauss-Newton steps instead of many linear ones.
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
    silhouette_weight : float
        Weight of the silhouette term (:mod:`handik.solve.silhouette`) where a solve is given
        the hand mask: the model's samples outside it, each pulled to the nearest mask pixel,
        weigh ``silhouette_weight / n`` each against the data term's total of one (0: the
        paper's energy, data to model only).
    free_space_weight : float
        Weight of the free-space term (:mod:`handik.solve.free_space`) where a solve is given
        a map with depth: model samples whose front lies more than ``free_space_margin_m``
        in front of the measured depth are pushed behind it, ``free_space_weight / n`` each
        (0: off).
    free_space_margin_m : float
        How far in front of the measurement (m) a model surface may lie before it counts as in
        free space (the sensor's noise and the capsules' rounder shape than a real finger's).
    collision_weight : float
        Weight of the collision term (:mod:`handik.solve.collisions`): each of the two points
        of a pair of overlapping capsules weighs this much against the data term's total of
        one (0: off); so does each capsule that overlaps an object held in the hand, where a
        solve is given one (``objects``).
    prior_weight : float
        Weight of the soft prior where a full-space solve is given one (``prior``): ``0.5 w d^2``
        for the posture's distance ``d`` (rad) from a subspace (m^2 per rad^2, as ``damping``).
    velocity_weight : float
        Weight of the velocity prior where a solve is given the previous frame's parameters
        (``previous``): ``0.5 w |phi - phi_prev|^2`` over the 20 posture angles ``phi`` (rad;
        m^2 per rad^2, as ``damping``). Unlike the damping, which only slows each step of one
        fit, it holds what the data leave free (a hidden finger) at its last pose.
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
    rigid_rounds: int = 3
    base_rounds: int = 3
    min_normal_cos: float = 0.0
    max_step_rad: float = 0.05
    limit_weight: float = 0.1
    silhouette_weight: float = 0.0
    free_space_weight: float = 0.0
    free_space_margin_m: float = 0.005
    collision_weight: float = 0.0
    prior_weight: float = 0.0
    velocity_weight: float = 0.0

    def settings(self, with_normals: bool) -> lm.Settings:
        """The loop's settings (a fit without target normals has no normal test)."""
        return lm.Settings(
            int(self.max_rounds), int(self.iterations_per_round), int(self.rigid_rounds), int(self.base_rounds),
            float(self.damping), float(self.initial_lambda), float(self.min_lambda), float(self.max_lambda),
            float(self.step_tolerance), float(self.energy_tolerance), float(self.min_energy),
            np.inf if self.max_distance_m is None else float(self.max_distance_m), float(self.plane_weight),
            float(self.max_step_rad), float(self.limit_weight), float(self.min_normal_cos) if with_normals else -2.0,
            float(self.silhouette_weight), float(self.free_space_weight), float(self.free_space_margin_m),
            float(self.collision_weight), 1.0 if self.prior_weight > 0 or self.velocity_weight > 0 else 0.0,
        )  # fmt: skip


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
        Final mean ``0.5 |t - p|^2`` over the used correspondences (m^2), limit penalty included.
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


def apply_step(theta: np.ndarray, delta: np.ndarray) -> np.ndarray:
    """``theta`` (26,) moved by a solver step ``delta`` (26,): translation and angles add, the
    orientation composes (``delta[3:6]`` is a rotation increment on the left, camera frame)."""
    out = np.empty(N_PARAMS)
    lm.apply_step_into(np.asarray(theta, dtype=np.float64), np.asarray(delta, dtype=np.float64), out)
    return out


class IKSolver:
    """Fits the hand to target points, in the full space or a subspace.

    Parameters
    ----------
    model : HandModel
    config : IKConfig, optional
    loop : handik.solve.lm.Loop
        :data:`~handik.solve.lm.COMPILED` (default) or :data:`~handik.solve.lm.INTERPRETED`.

    Attributes
    ----------
    profile : ndarray, shape (4,), or None
        Set to zeros to add the seconds of each stage (:data:`handik.solve.lm.STAGES`) of every
        later solve.
    threads : int
        Threads of the closest-point search: one by default, which is robust to a busy second
        core (``docs/speed.md``).
    """

    def __init__(self, model: HandModel, config: IKConfig | None = None, loop: lm.Loop = lm.COMPILED) -> None:
        if not isinstance(loop, lm.Loop):
            raise ValueError(f"loop must be handik.solve.lm.COMPILED or INTERPRETED, got {loop!r}")
        self.model = model
        self.config = config or IKConfig()
        self.loop = loop
        self.profile: np.ndarray | None = None
        self.threads = 1
        self._settings = {normals: self.config.settings(normals) for normals in (False, True)}
        # posture DoFs not on a digit's base joint (the joint attached to the palm)
        base = {int(d) for j in range(N_JOINTS) if model.parents[j] == 0 for d in model.joint_dofs[j] if d >= 0}
        self._distal_mask = np.array([d >= N_POSE and d not in base for d in range(N_PARAMS)])
        self._samples = model_samples(model)
        self._sample_radii = model_sample_radii(model)
        self._pairs = collision_pairs(model)
        self._checked = checked_segments(model)

    def solve(
        self,
        targets: np.ndarray,
        theta0: np.ndarray,
        target_normals: np.ndarray | None = None,
        subspace: Subspace | None = None,
        silhouette: SilhouetteMap | None = None,
        prior: Subspace | None = None,
        previous: np.ndarray | None = None,
        objects: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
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
        silhouette : SilhouetteMap, optional
            The sensor's hand mask: with ``config.silhouette_weight > 0`` the model is also
            pulled inside it (:mod:`handik.solve.silhouette`).
        prior : Subspace, optional
            A soft prior for a full-space solve (with ``config.prior_weight > 0``): the
            posture's squared distance from this subspace is penalised (see
            :func:`handik.solve.lm.prior_energy`); a subspace solve ignores it.
        previous : ndarray, shape (26,), optional
            The previous frame's parameters, for the velocity prior (with
            ``config.velocity_weight > 0``), in the full space and in a subspace.
        objects : tuple of ndarray, optional
            Capsules the hand may not enter (with ``config.collision_weight > 0``; an object
            held in the hand): ``(starts (O, 3), ends (O, 3), radii (O,))``, camera frame (m).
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
        if subspace is not None and subspace.is_full:
            subspace = None
        theta = self.model.clip_to_limits(theta0.copy()) if subspace is None else subspace.project(theta0)
        if len(targets) == 0:
            return IKResult(theta, False, 0, 0.0, "no_points")
        out = np.empty(N_PARAMS)
        config = self.config
        pulled = silhouette is not None and (config.silhouette_weight > 0 or config.free_space_weight > 0)
        sample_joints, sample_local = self._samples if pulled else _NO_SAMPLES
        free_depth = silhouette.depth_grid() if pulled and config.free_space_weight > 0 else NO_DEPTH
        soft = prior if subspace is None and self.config.prior_weight > 0 else None
        if previous is not None and self.config.velocity_weight <= 0:
            previous = None
        settings = self._settings[target_normals is not None]
        if soft is None and previous is None:
            settings, quadratic = settings._replace(prior_weight=0.0), _NO_PRIOR
        elif previous is None:  # the soft prior alone: its weight scales it in the loop, as it always has
            settings, quadratic = settings._replace(prior_weight=config.prior_weight), _prior_arrays(soft)
        else:
            quadratic = _prior_arrays(soft, config.prior_weight, previous, config.velocity_weight)
        iterations, energy, reason, rounds, distance = self.loop.solve(
            self.model.arrays, settings, targets,
            targets if target_normals is None else target_normals, theta,
            _IDENTITY if subspace is None else subspace.basis, subspace is not None, self._distal_mask,
            self._threads(), out, _NO_TIMINGS if self.profile is None else self.profile, sample_joints, sample_local,
            silhouette.arrays() if pulled else NO_MAP,
            *quadratic, self._sample_radii if pulled else _NO_RADII, free_depth, self._pairs,
            _NO_OBJECTS if objects is None else _object_arrays(objects), self._checked,
        )  # fmt: skip
        return IKResult(
            theta=out,
            converged=reason == lm.CONVERGED,
            iterations=int(iterations),
            energy=float(energy),
            reason=lm.REASONS[reason],
            rounds=int(rounds),
            mean_distance_m=float(distance),
        )

    def distances(self, theta: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Signed distances (m), shape (k,), from ``targets`` (k, 3) to the model surface at ``theta`` (26,)."""
        targets = np.ascontiguousarray(targets, dtype=np.float64)
        out = np.empty(len(targets))
        self.loop.distances(self.model.arrays, targets, np.asarray(theta, dtype=np.float64), self._threads(), out)
        return out

    def mean_distance(self, theta: np.ndarray, targets: np.ndarray) -> float:
        """Mean unsigned distance (m) from ``targets`` (k, 3) to the model surface at ``theta``."""
        return float(np.mean(np.abs(self.distances(theta, targets))))

    def _threads(self) -> int:
        return min(self.threads, numba.get_num_threads())


_IDENTITY = np.eye(N_PARAMS)
_IDENTITY.setflags(write=False)  # read-only like every Subspace basis: one compiled signature
_NO_TIMINGS = np.zeros(0)
_NO_SAMPLES = (np.zeros(0, dtype=np.int64), np.zeros((0, 3)))
_NO_RADII = np.zeros(0)
_NO_PRIOR = (np.zeros((N_PARAMS, N_PARAMS)), np.zeros(N_PARAMS))
_NO_OBJECTS = (np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))


def _object_arrays(objects) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``objects`` as the loop's contiguous float arrays, checked: (O, 3), (O, 3), (O,)."""
    starts, ends, radii = (np.ascontiguousarray(x, dtype=np.float64) for x in objects)
    starts, ends, radii = starts.reshape(-1, 3), ends.reshape(-1, 3), radii.reshape(-1)
    if not (len(starts) == len(ends) == len(radii)) or not all(np.all(np.isfinite(x)) for x in (starts, ends, radii)):
        raise ValueError("objects must be finite (O, 3) starts and ends and (O,) radii")
    return starts, ends, radii


def _prior_arrays(
    prior: Subspace | None, weight: float = 1.0, previous: np.ndarray | None = None, velocity_weight: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """``(Q, mean)`` of the loop's quadratic prior ``0.5 (theta - mean)^T Q (theta - mean)``,
    the sum of the soft prior and the velocity prior up to a constant (zero on the pose).

    The soft prior ``prior`` alone: ``Q = weight (I - B B^T)`` on the posture block (B the
    subspace's orthonormal posture directions), ``mean`` the subspace's. The velocity prior
    alone: ``Q = velocity_weight I`` on the posture, ``mean = previous`` (26,). Both: ``Q`` the
    sum, ``mean`` the minimiser of the sum on the posture (``Q`` is then positive definite)."""
    n = N_PARAMS - N_POSE
    Q = np.zeros((N_PARAMS, N_PARAMS))
    mean = np.zeros(N_PARAMS)
    pull = np.zeros(n)  # sum of Q_i mean_i on the posture
    if prior is not None:
        B = prior.basis[N_POSE:, N_POSE:]
        Q[N_POSE:, N_POSE:] = weight * (np.eye(n) - B @ B.T)
        mean[:] = prior.mean
        pull += Q[N_POSE:, N_POSE:] @ prior.mean[N_POSE:]
    if previous is not None:
        Q[N_POSE:, N_POSE:] += velocity_weight * np.eye(n)
        pull += velocity_weight * np.asarray(previous, dtype=np.float64)[N_POSE:]
        mean[N_POSE:] = np.linalg.solve(Q[N_POSE:, N_POSE:], pull)
    return Q, mean


def solve_ik(model: HandModel, targets: np.ndarray, theta0: np.ndarray, config: IKConfig | None = None) -> IKResult:
    """Fit ``model`` to ``targets`` (k, 3) from ``theta0`` (26,); see :class:`IKSolver`."""
    return IKSolver(model, config).solve(targets, theta0)
