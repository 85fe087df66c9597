"""The user's own hand: its proportions fitted to a few frames of a recording.

:func:`calibrate_proportions` fits the 17 factors of :mod:`handik.hand.proportions` (each
phalanx's length, the palm's length and width) to ``n`` frames at once, alternating two steps:

1. every frame refitted by full-DoF IK from its current pose, with the current proportions;
2. one damped Gauss-Newton step of the factors on the frames' point-to-surface distances and,
   with the frames' silhouettes, the model samples' distances outside them: the residuals'
   derivatives by central differences, points farther than ``gate_m`` left out (they are not
   this hand's), the poses following the factors (``coupled``, below), a prior
   ``prior_weight (f - 1)^2`` per factor (a phalanx no frame shows stays as it is) and
   ``chain_weight (f_a - f_b)^2`` per pair of neighbouring phalanges of a digit (a joint that
   never bends in the frames does not say where it is: the length is split as the model's),
   the factors kept within ``[low, high]``; the step is taken only where it lowers the
   objective (else the damping grows). It stops after ``rounds``, or once a round changes no
   factor by ``tolerance`` or more.

``coupled`` (variable projection): a length and the angles beside it trade off (a longer
proximal phalanx and a bent PIP joint cover the same points), which a step with the poses held
cannot see. Each frame's pose Jacobian ``A`` (forward differences, the joints at a limit left
out) is eliminated from the step: the factors' Jacobian becomes ``J - A A^+ J``, and the poses
move with the step by their least-squares change ``-A^+ J delta`` before the refit (not by
``-A^+ d`` as well: on real frames, where the refit's optimum is not this objective's, that
pose step alone raised the objective and no step of the factors was taken). Without it, on
synthetic hands 15 % off, pairs such as the little finger's proximal and middle phalanges came
out 5-6 mm off, one long by what the other was short.

The silhouette term penalises what the points alone do not: a finger longer than the user's
ends where the camera saw nothing, and no point objects to that (the data term goes from data
to model only). Without it a middle finger came out 9 mm too long on one synthetic hand.
A free-space term (``free_space_weight``, off by default) can be added the same way
(:class:`handik.solve.model_residuals.SampleResiduals`): it sees a digit too long that ends over
the hand, which the silhouette term does not; measured, it made the synthetic lengths worse.

Full DoF, because a posture the tracker's subspace cannot express would be absorbed by the
proportions. Frames should show the hand open and from several sides (a curled finger's length
is not seen), with many points each (about 1000: a fingertip holds few of them). Measured:
``docs/model_to_data.md``.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field, replace

import numpy as np

from handik.hand.model import HandModel
from handik.hand.proportions import N_PROPORTIONS, PHALANGES, PROPORTION_NAMES, with_proportions
from handik.solve import lm
from handik.solve.calibrate import calibration_frames, refit_config
from handik.solve.ik import IKConfig, IKSolver
from handik.solve.model_residuals import SampleResiduals
from handik.solve.silhouette import SilhouetteMap


@dataclass(frozen=True)
class ProportionConfig:
    """Settings of :func:`calibrate_proportions`.

    Attributes
    ----------
    rounds : int
        Alternations of the pose refit and the proportions step.
    low, high : float
        Bounds of every factor.
    prior_weight : float
        Weight of ``(f - 1)^2`` per factor against the mean squared distance (m^2): 1e-8 makes a
        factor 0.1 off cost as much as the points lying 0.01 mm farther (root mean square): it
        only holds what the frames do not show.
    gate_m : float
        Points farther than this from the model at the current fit do not count.
    step : float
        The central differences' step of a factor.
    silhouette_weight : float
        With the frames' silhouettes given: weight of the silhouette term, in the refits
        (:mod:`handik.solve.silhouette`) and in the proportions' objective (the mean squared
        distance (m^2) of the model samples outside the silhouette to it, against the points'
        mean squared distance). 0.2: at 1.0, without ``coupled``, lost edge pixels were taken
        for the ends of fingertips (they came out short on synthetic hands).
    free_space_weight : float
        With the frames' silhouettes (and their depth) given: weight of the free-space term
        (:mod:`handik.solve.free_space`), in the refits and in the objective as the silhouette
        term's (the model samples' distances to where their front surface would meet the
        measured depth, for samples more than ``free_space_margin_m`` in front of it). The
        silhouette term does not see a digit too long that ends over the hand (a thumb folded
        over the palm: its tip projects inside the mask, in front of the palm). Off by default:
        on the synthetic hands of ``benchmarks/calibration.py`` it made lengths worse (0.2:
        seeds 3, 4, 5 had 11, 16 and 15 of 17 lengths within 3 mm, against 17 each without;
        0.05: seed 3 15 of 17), its residuals switching on and off as the poses follow the
        factors. The scale fit uses it (:class:`handik.solve.calibrate.ScaleConfig`).
    free_space_margin_m : float
        The free-space term's margin (m; the tracker's, :class:`IKConfig`'s).
    ik : IKConfig
        The per-frame refit (its ``silhouette_weight`` and ``free_space_weight`` are set from
        the ones above).
    coupled : bool
        The poses follow the factors in each step (see the module docstring).
    pose_step : float
        The forward differences' step of a pose parameter (rad; m for the translation).
    tolerance : float
        Stop once a round changes no factor by this much or more.
    huber_m : float
        The points' distances count by the Huber loss with this knee (m; squared within it,
        linearly beyond: ``2 k |d| - k^2``), the step by iteratively reweighted least squares;
        0: squared. A real sensor's blurred, flaring fingertips and edges lie a few
        millimetres off the finger, and squared they pull it longer. 3 mm, about three times
        the sensor noise at arm's length, chosen on the synthetic hands (no worse there than
        squared, with either noise; a smaller knee was worse with Kinect-like noise); measured
        in ``docs/model_to_data.md``.
    chain_weight : float
        Weight of ``(f_a - f_b)^2`` per pair of neighbouring phalanges of a digit, against the
        mean squared distance (m^2): 3e-8 (``handik calibrate``'s, :data:`handik.run.calibrate.CHAIN_WEIGHT`)
        makes a pair 0.1 apart cost as much as the points lying about 0.02 mm farther (root mean
        square). Off by default: from the true poses without silhouettes it pulled short distal
        phalanges up to 8 % (1.6 mm) towards their neighbours; with the silhouettes a straight
        thumb split its length 8 mm wrongly without it.
    """

    rounds: int = 25
    low: float = 0.7
    high: float = 1.3
    prior_weight: float = 1e-8
    gate_m: float = 0.015
    step: float = 1e-3
    silhouette_weight: float = 0.2
    free_space_weight: float = 0.0
    free_space_margin_m: float = 0.005
    ik: IKConfig = field(default_factory=lambda: refit_config(rigid_rounds=0))
    coupled: bool = True
    pose_step: float = 1e-4
    tolerance: float = 1e-4
    chain_weight: float = 0.0
    huber_m: float = 0.003

    def __post_init__(self) -> None:
        if not 0 < self.low < 1 < self.high:
            raise ValueError(f"the factor bounds must satisfy 0 < low < 1 < high, got {self.low}..{self.high}")
        if self.rounds < 1:
            raise ValueError(f"rounds must be at least 1, got {self.rounds}")
        if self.pose_step <= 0 or self.step <= 0:
            raise ValueError(f"the difference steps must be positive, got {self.step} and {self.pose_step}")
        if self.huber_m < 0:
            raise ValueError(f"huber_m must be 0 (squared distances) or more, got {self.huber_m}")


@dataclass
class ProportionCalibration:
    """Outcome of :func:`calibrate_proportions`: the ``factors`` (17,), the ``model`` they make,
    the mean point-to-surface distance (m) over the frames before (``distance_before_m``) and
    after (``distance_m``), and each frame's pose refitted with it (``thetas`` (n, 26))."""

    factors: np.ndarray
    model: HandModel
    distance_m: float
    distance_before_m: float
    thetas: np.ndarray


def calibrate_proportions(
    model: HandModel,
    points: list,
    thetas: np.ndarray,
    config: ProportionConfig | None = None,
    loop: lm.Loop = lm.COMPILED,
    silhouettes: list[SilhouetteMap | None] | None = None,
) -> ProportionCalibration:
    """The proportions of ``model`` that fit the frames best.

    Parameters
    ----------
    model : HandModel
        The hand to start from (its own lengths are factor 1).
    points : list of ndarray, each shape (k_i, 3)
        Target points of each frame (camera frame, m).
    thetas : ndarray, shape (n, 26)
        A pose per frame to start from (for example the ones tracked with ``model``).
    silhouettes : list of SilhouetteMap or None, optional
        Each frame's (see ``config.silhouette_weight``).
    """
    config = config or ProportionConfig()
    points, thetas = calibration_frames(points, thetas)
    factors = np.ones(N_PROPORTIONS)
    mu = 1e-3
    maps = list(silhouettes) if silhouettes is not None else [None] * len(points)
    if len(maps) != len(points):
        raise ValueError(f"silhouettes: {len(maps)} for {len(points)} frames")
    weight = config.silhouette_weight if any(m is not None for m in maps) else 0.0
    free_weight = config.free_space_weight if any(m is not None and m.depth is not None for m in maps) else 0.0
    ik = replace(config.ik, silhouette_weight=weight, free_space_weight=free_weight,
                 free_space_margin_m=config.free_space_margin_m)  # fmt: skip
    n_points = sum(len(p) for p in points)
    n_maps = sum(m is not None for m in maps)
    built = {}

    def refit(f, poses):
        solver = IKSolver(with_proportions(model, f), ik, loop)
        return np.array([solver.solve(p, t, silhouette=m).theta for p, t, m in zip(points, poses, maps, strict=True)])

    def residuals(f, poses, frames=None):
        """Each frame's residuals (a list): its points' distances, then its samples' distances
        outside its silhouette and in front of its measured depth (scaled so that, over all
        frames, their mean squares weigh ``weight`` and ``free_weight`` against the points')."""
        key = np.asarray(f, dtype=np.float64).tobytes()
        if key not in built:  # (the pose derivatives take many residuals of one hand)
            built.clear()
            hand = with_proportions(model, f)
            samples = SampleResiduals(hand) if weight > 0 or free_weight > 0 else None
            built[key] = hand, IKSolver(hand, ik, loop), samples
        hand, solver, samples = built[key]
        out = []
        for i in range(len(points)) if frames is None else frames:
            r = solver.distances(poses[i], points[i])
            if samples is not None and maps[i] is not None:
                outside, in_front = samples.of(poses[i], maps[i], config.free_space_margin_m)
                scale = np.sqrt(n_points / (len(samples) * n_maps))
                if weight > 0:
                    r = np.concatenate([r, scale * np.sqrt(weight) * outside])
                if free_weight > 0:
                    r = np.concatenate([r, scale * np.sqrt(free_weight) * in_front])
            out.append(r)
        return out

    D = _chain_differences()

    def loss(d, used):
        """The residuals' squares, the points' Huber losses with ``huber_m`` (the samples'
        terms squared)."""
        out = d**2
        if config.huber_m > 0:
            k, a = config.huber_m, np.abs(d)
            out = np.where(is_point & (a > k), 2.0 * k * a - k * k, out)
        return out[used]

    def objective(d, used, f):
        prior = config.prior_weight * np.sum((f - 1.0) ** 2) + config.chain_weight * np.sum((D @ f) ** 2)
        return float(np.mean(loss(d, used)) + prior)

    def point_distances(f, poses):
        return np.concatenate([r[: len(p)] for r, p in zip(residuals(f, poses), points, strict=True)])

    thetas = refit(factors, thetas)
    before = float(np.mean(np.abs(point_distances(factors, thetas))))
    for _ in range(config.rounds):
        rows = residuals(factors, thetas)
        gates = []
        for r, p in zip(rows, points, strict=True):
            g = np.ones(len(r), dtype=bool)
            g[: len(p)] = np.abs(r[: len(p)]) < config.gate_m  # (the gate is for points that are not this hand's)
            gates.append(g)
        used = np.concatenate(gates)
        if not used.any():
            break
        d = np.concatenate(rows)
        is_point = np.concatenate([np.arange(len(r)) < len(p) for r, p in zip(rows, points, strict=True)])
        n = int(used.sum())
        J = np.empty((n, N_PROPORTIONS))
        for k in range(N_PROPORTIONS):
            e = np.zeros(N_PROPORTIONS)
            e[k] = config.step
            plus, minus = np.concatenate(residuals(factors + e, thetas)), np.concatenate(residuals(factors - e, thetas))
            J[:, k] = (plus[used] - minus[used]) / (2 * config.step)
        # with the poses following (variable projection): each frame's rows of J and d less
        # what a change of that frame's pose can do (their projection on its pose Jacobian's
        # columns), so that the factors' step counts a length that the posture can take up as
        # unseen; the poses then move with the step by that frame's least-squares change
        follow = [None] * len(points)
        if config.coupled:
            J, follow = _pose_projected(model, factors, thetas, residuals, rows, gates, J, config)
        d_used = d[used]  # (its projection would give the same step: J^T d = J^T (I - A A^+) d there)
        if config.huber_m > 0:  # (the Huber loss's Gauss-Newton step: rows weighted by min(1, k / |d|))
            knee = np.minimum(1.0, config.huber_m / np.maximum(np.abs(d_used), 1e-12))
            w = np.sqrt(np.where(is_point[used], knee, 1.0))
            J, d_used = J * w[:, None], d_used * w
        # the mean of d^2 and the prior: (J^T J / n + w I + mu diag) delta = -(J^T d / n + w (f - 1))
        H = J.T @ J / n + config.prior_weight * np.eye(N_PROPORTIONS) + config.chain_weight * D.T @ D
        g = J.T @ d_used / n + config.prior_weight * (factors - 1.0) + config.chain_weight * D.T @ (D @ factors)
        now, change = objective(d, used, factors), np.inf  # (no step taken: go on, the refit may find one)
        for _ in range(8):
            step = np.linalg.solve(H + mu * np.diag(np.diag(H) + 1e-12), -g)
            trial = np.clip(factors + step, config.low, config.high)
            poses = _moved(model, thetas, follow, trial - factors)
            if objective(np.concatenate(residuals(trial, poses)), used, trial) < now:
                change = float(np.abs(trial - factors).max())
                factors, thetas, mu = trial, poses, max(mu / 3.0, 1e-9)
                break
            mu *= 10.0
        thetas = refit(factors, thetas)
        if change < config.tolerance:
            break
    calibrated = with_proportions(model, factors)
    after = float(np.mean(np.abs(point_distances(factors, thetas))))
    return ProportionCalibration(factors, calibrated, after, before, thetas)


def _chain_differences() -> np.ndarray:
    """The differences of neighbouring phalanges' factors along each digit, (10, 17): a
    length that no frame tells from its neighbour's (a joint that never bends) is split as
    the model's is."""
    rows = []
    for a, b in itertools.pairwise(PHALANGES):
        if a.split("_")[0] == b.split("_")[0]:
            row = np.zeros(N_PROPORTIONS)
            row[PROPORTION_NAMES.index(a)], row[PROPORTION_NAMES.index(b)] = 1.0, -1.0
            rows.append(row)
    return np.array(rows)


def _pose_projected(model, factors, thetas, residuals, rows, gates, J, config):
    """The factors' Jacobian ``J`` (rows of the gated residuals, frame after frame) with each
    frame's pose eliminated: each frame's pose Jacobian ``A`` (its rows, 26 columns less the
    joints at a limit) by forward differences, then ``J - A A^+ J``. Also each frame's
    ``(columns, A^+ J)``: its pose's least-squares change for a change of the factors (see
    :func:`_moved`)."""
    hand = with_proportions(model, factors)
    lower, upper = hand.lower, hand.upper
    out_J, follow, at = np.empty_like(J), [], 0
    for i, (r, gate) in enumerate(zip(rows, gates, strict=True)):
        k = int(gate.sum())
        Ji = J[at : at + k]
        free = np.flatnonzero((thetas[i] > lower + 1e-6) & (thetas[i] < upper - 1e-6))
        A = np.empty((k, len(free)))
        for c, q in enumerate(free):  # (forward differences: the pose Jacobians cost the most)
            e = np.zeros_like(thetas)
            e[i, q] = config.pose_step
            A[:, c] = (residuals(factors, thetas + e, [i])[0][gate] - r[gate]) / config.pose_step
        pinv = np.linalg.pinv(A, rcond=1e-6)
        to_J = pinv @ Ji
        out_J[at : at + k] = Ji - A @ to_J
        follow.append((free, to_J))
        at += k
    return out_J, follow


def _moved(model, thetas, follow, delta):
    """The poses (n, 26) moved with a change ``delta`` (17,) of the factors: each frame's
    least-squares change ``-A^+ J delta`` (``follow`` of :func:`_pose_projected`;
    None: held), clipped into the joint limits."""
    out = thetas.copy()
    for i, f in enumerate(follow):
        if f is not None:
            free, to_J = f
            out[i, free] -= to_J @ delta
    return np.clip(out, model.lower, model.upper)
