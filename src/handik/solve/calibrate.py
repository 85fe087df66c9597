"""Hand-size calibration: the model's global scale from the first frames of a recording.

Every length and radius of the capsule hand scales with one factor (``HandModel.scale``); the
joint angles do not, so a posture database, its mean and a tracked posture carry over to any
scale unchanged. :func:`calibrate_scale` fits that factor to a few frames at once: for a
candidate scale each frame is fitted again by full-DoF IK from its tracked pose, and the
objective is the mean point-to-surface distance over all of them. A grid over the search range
brackets the minimum, golden-section search refines it. Full DoF (not the tracker's subspace),
because a posture the subspace cannot express would otherwise be absorbed by the scale.

How well it finds a hand's size: ``docs/recovery.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from handik.hand.layout import N_PARAMS
from handik.hand.model import HandModel
from handik.solve import lm
from handik.solve.ik import IKConfig, IKSolver
from handik.solve.model_residuals import SampleResiduals

GOLDEN = (5.0**0.5 - 1.0) / 2.0


def refit_config(rigid_rounds: int = 2) -> IKConfig:
    """The per-frame refit of a calibration: from a tracked pose, correspondences gated at 5 cm."""
    return IKConfig(
        max_rounds=20, iterations_per_round=2, rigid_rounds=rigid_rounds, base_rounds=0, max_distance_m=0.05,
        step_tolerance=1e-6, energy_tolerance=1e-6,
    )  # fmt: skip


def calibration_frames(points, thetas) -> tuple[list[np.ndarray], np.ndarray]:
    """The frames of a calibration checked: ``(points, each (k_i, 3) float64 C-ordered; thetas
    (n, 26), a copy)``; ``ValueError`` for no frame or a pose per frame missing."""
    thetas = np.array(thetas, dtype=np.float64)
    if thetas.ndim != 2 or thetas.shape != (len(points), N_PARAMS):
        raise ValueError(f"thetas must have shape ({len(points)}, {N_PARAMS}), got {thetas.shape}")
    if len(points) == 0:
        raise ValueError("calibration needs at least one frame")
    return [np.ascontiguousarray(p, dtype=np.float64) for p in points], thetas


@dataclass(frozen=True)
class ScaleConfig:
    """Settings of :func:`calibrate_scale`.

    Attributes
    ----------
    low, high : float
        Search range of the model's scale factor (its unscaled lengths times it; for the
        default model, 1 is a hand of 0.185 m).
    grid : int
        Scales tried evenly over the range before the refinement.
    tolerance : float
        Golden-section search stops when the bracket is narrower than this.
    ik : IKConfig
        The per-frame refit at each scale.
    silhouette_weight, free_space_weight : float
        With the frames' silhouettes given (``calibrate_scale(silhouettes=...)``): the weights
        of the model samples' mean distance outside the silhouette and in front of the measured
        depth (:class:`handik.solve.model_residuals.SampleResiduals`) added to the mean point
        distance, and of the two terms in the refits. The points alone favour a hand too
        large: a larger hand explains more of the blurred edges and the stray points beside
        the hand, and its longer fingers cost nothing (on the SR305 frames 1.064, where a hand
        6 % smaller had fewer keypoints in free space). ``handik calibrate`` uses 0.2 for both
        (:class:`handik.solve.proportions.ProportionConfig`'s).
    free_space_margin_m : float
        The free-space term's margin (m).
    """

    low: float = 0.75
    high: float = 1.35
    grid: int = 13
    tolerance: float = 0.004
    ik: IKConfig = field(default_factory=refit_config)
    silhouette_weight: float = 0.2
    free_space_weight: float = 0.2
    free_space_margin_m: float = 0.005

    def __post_init__(self) -> None:
        if not 0 < self.low < self.high:
            raise ValueError(f"the scale range must satisfy 0 < low < high, got {self.low}..{self.high}")
        if self.grid < 3:
            raise ValueError(f"grid must be at least 3, got {self.grid}")
        if not self.tolerance > 0:
            raise ValueError(f"tolerance must be positive, got {self.tolerance}")


@dataclass
class ScaleCalibration:
    """Outcome of :func:`calibrate_scale`.

    Attributes
    ----------
    scale : float
        The scale whose fits explain the points best.
    distance_m : float
        The objective at ``scale`` (m): the mean point-to-surface distance over the frames
        (with silhouettes, plus the weighted model-to-data terms).
    thetas : ndarray, shape (n, 26)
        Each frame refitted at ``scale``.
    scales, distances_m : ndarray, shape (e,)
        Every scale evaluated and its objective, in evaluation order.
    """

    scale: float
    distance_m: float
    thetas: np.ndarray
    scales: np.ndarray = field(repr=False)
    distances_m: np.ndarray = field(repr=False)


def calibrate_scale(
    model: HandModel,
    points: list,
    thetas: np.ndarray,
    config: ScaleConfig | None = None,
    loop: lm.Loop = lm.COMPILED,
    silhouettes: list | None = None,
) -> ScaleCalibration:
    """The global scale of ``model`` that fits the frames best.

    Parameters
    ----------
    model : HandModel
        Its scale is replaced; everything else is kept.
    points : list of ndarray, each shape (k_i, 3)
        Target points of each frame (camera frame, m).
    thetas : ndarray, shape (n, 26)
        A pose per frame to start each refit from (for example the ones tracked with
        ``model``).
    loop : handik.solve.lm.Loop
        How the fits run (:data:`~handik.solve.lm.COMPILED` or ``INTERPRETED``).
    silhouettes : list of SilhouetteMap or None, optional
        Each frame's map (:meth:`handik.solve.silhouette.SilhouetteMap.around_hand`, with its
        depth): the objective and the refits get the model-to-data terms of ``config``
        (without: the mean point distance alone, as before).
    """
    config = config or ScaleConfig()
    points, thetas = calibration_frames(points, thetas)
    maps = list(silhouettes) if silhouettes is not None else [None] * len(points)
    if len(maps) != len(points):
        raise ValueError(f"silhouettes: {len(maps)} for {len(points)} frames")
    with_maps = any(m is not None for m in maps)
    ik = config.ik
    if with_maps:
        ik = replace(ik, silhouette_weight=config.silhouette_weight, free_space_weight=config.free_space_weight,
                     free_space_margin_m=config.free_space_margin_m)  # fmt: skip
    seen: dict[float, tuple[float, np.ndarray]] = {}

    def objective(scale: float) -> float:
        if scale not in seen:
            hand = model.with_scale(scale)
            solver = IKSolver(hand, ik, loop)
            fits = [solver.solve(p, theta, silhouette=m) for p, theta, m in zip(points, thetas, maps, strict=True)]
            value = float(np.mean([f.mean_distance_m for f in fits]))
            if with_maps:
                samples = SampleResiduals(hand)
                terms = [samples.of(f.theta, m, config.free_space_margin_m) for f, m in zip(fits, maps, strict=True)
                         if m is not None]  # fmt: skip
                value += config.silhouette_weight * float(np.mean([outside.mean() for outside, _ in terms]))
                value += config.free_space_weight * float(np.mean([front.mean() for _, front in terms]))
            seen[scale] = (value, np.array([f.theta for f in fits]))
        return seen[scale][0]

    grid = np.linspace(config.low, config.high, config.grid)
    values = [objective(float(s)) for s in grid]
    i = int(np.argmin(values))
    a, b = float(grid[max(i - 1, 0)]), float(grid[min(i + 1, len(grid) - 1)])
    c, d = b - GOLDEN * (b - a), a + GOLDEN * (b - a)
    while b - a > config.tolerance:
        if objective(c) < objective(d):
            b, d = d, c
            c = b - GOLDEN * (b - a)
        else:
            a, c = c, d
            d = a + GOLDEN * (b - a)
    best = min(seen, key=lambda s: seen[s][0])
    order = list(seen)
    return ScaleCalibration(
        scale=best,
        distance_m=seen[best][0],
        thetas=seen[best][1],
        scales=np.array(order),
        distances_m=np.array([seen[s][0] for s in order]),
    )
