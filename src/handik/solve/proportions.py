"""The user's own hand: its proportions fitted to a few frames of a recording.

:func:`calibrate_proportions` fits the 17 factors of :mod:`handik.hand.proportions` (each
phalanx's length, the palm's length and width) to ``n`` frames at once, alternating two steps:

1. every frame refitted by full-DoF IK from its current pose, with the current proportions;
2. one damped Gauss-Newton step of the factors on the frames' point-to-surface distances, the
   poses held: the distances' derivatives by central differences (the factors change the
   model, not the pose), points farther than ``gate_m`` left out (they are not this hand's),
   a prior ``prior_weight (f - 1)^2`` per factor (a phalanx no frame shows stays as it is),
   the factors kept within ``[low, high]``; the step is taken only where it lowers the
   objective (else the damping grows).

Full DoF, because a posture the tracker's subspace cannot express would be absorbed by the
proportions. Frames should show the hand open and from several sides (a curled finger's length
is not seen), with many points each (about 1000: a fingertip holds few of them). Measured:
``docs/model_to_data.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from handik.hand.kinematics import kinematics
from handik.hand.model import HandModel
from handik.hand.proportions import N_PROPORTIONS, with_proportions
from handik.solve import lm
from handik.solve.calibrate import calibration_frames, refit_config
from handik.solve.ik import IKConfig, IKSolver
from handik.solve.silhouette import SilhouetteMap, model_samples, silhouette_targets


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
        mean squared distance). On the real SR305 frames, without it, the fingers came out at
        the 1.3 bound; with it, on synthetic hands, the fingertips came out 25 % short (lost
        edge pixels taken for the end of the finger): ``handik calibrate`` does not pass them.
    ik : IKConfig
        The per-frame refit (its ``silhouette_weight`` is set from the one above).
    """

    rounds: int = 25
    low: float = 0.7
    high: float = 1.3
    prior_weight: float = 1e-8
    gate_m: float = 0.015
    step: float = 1e-3
    silhouette_weight: float = 1.0
    ik: IKConfig = field(default_factory=lambda: refit_config(rigid_rounds=0))

    def __post_init__(self) -> None:
        if not 0 < self.low < 1 < self.high:
            raise ValueError(f"the factor bounds must satisfy 0 < low < 1 < high, got {self.low}..{self.high}")
        if self.rounds < 1:
            raise ValueError(f"rounds must be at least 1, got {self.rounds}")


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
    ik = replace(config.ik, silhouette_weight=weight)

    def refit(f):
        solver = IKSolver(with_proportions(model, f), ik, loop)
        return np.array([solver.solve(p, t, silhouette=m).theta for p, t, m in zip(points, thetas, maps, strict=True)])

    def distances(f, poses):
        """The points' distances, then each frame's samples' distances outside its silhouette
        (scaled so that their mean square weighs ``weight`` against the points')."""
        hand = with_proportions(model, f)
        solver = IKSolver(hand, ik, loop)
        out = [solver.distances(t, p) for p, t in zip(points, poses, strict=True)]
        if weight > 0:
            joints, local = model_samples(hand)
            n_samples = len(joints) * sum(m is not None for m in maps)
            scale = np.sqrt(weight * n_points / n_samples)
            targets, weights = np.empty((len(joints), 3)), np.empty(len(joints))
            for t, m in zip(poses, maps, strict=True):
                if m is None:
                    continue
                frames = kinematics(hand, t).frames
                silhouette_targets(frames, joints, local, *m.arrays(), 1.0, targets, weights)
                at = frames[joints, :3, :3] @ local[..., None] + frames[joints, :3, 3:]
                out.append(scale * np.where(weights > 0, np.linalg.norm(targets - at[..., 0], axis=1), 0.0))
        return np.concatenate(out)

    def objective(d, used, f):
        return float(np.mean(d[used] ** 2) + config.prior_weight * np.sum((f - 1.0) ** 2))

    n_points = sum(len(p) for p in points)  # (the first n_points residuals are the points')
    thetas = refit(factors)
    before = float(np.mean(np.abs(distances(factors, thetas)[:n_points])))
    for _ in range(config.rounds):
        d = distances(factors, thetas)
        used = np.abs(d) < config.gate_m
        used[n_points:] = True  # (the gate is for points that are not this hand's)
        if not used.any():
            break
        n = int(used.sum())
        J = np.empty((n, N_PROPORTIONS))
        for k in range(N_PROPORTIONS):
            e = np.zeros(N_PROPORTIONS)
            e[k] = config.step
            J[:, k] = (distances(factors + e, thetas)[used] - distances(factors - e, thetas)[used]) / (2 * config.step)
        # the mean of d^2 and the prior: (J^T J / n + w I + mu diag) delta = -(J^T d / n + w (f - 1))
        H = J.T @ J / n + config.prior_weight * np.eye(N_PROPORTIONS)
        g = J.T @ d[used] / n + config.prior_weight * (factors - 1.0)
        now = objective(d, used, factors)
        for _ in range(8):
            step = np.linalg.solve(H + mu * np.diag(np.diag(H) + 1e-12), -g)
            trial = np.clip(factors + step, config.low, config.high)
            if objective(distances(trial, thetas), used, trial) < now:
                factors, mu = trial, max(mu / 3.0, 1e-9)
                break
            mu *= 10.0
        thetas = refit(factors)
    calibrated = with_proportions(model, factors)
    after = float(np.mean(np.abs(distances(factors, thetas)[:n_points])))
    return ProportionCalibration(factors, calibrated, after, before, thetas)
