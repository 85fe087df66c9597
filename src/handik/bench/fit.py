"""Recovery trials for the full-DoF IK: fit from a perturbed start to exact surface points.

This is the acceptance experiment of the IK (and what ``handik demo`` prints for now): a
random physically valid ground-truth pose, points sampled on its surface (with normals), a
start that is off by ``start_error_deg`` on every joint angle (random sign, clipped into the
limits), by the same angle in orientation about a random axis, and by ``start_offset_m`` in
position in a random direction.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from handik.geometry.capsules import sample_capsule_surface
from handik.geometry.rotations import compose_rotvec
from handik.hand.collision import random_posture
from handik.hand.kinematics import capsules
from handik.hand.layout import N_POSE
from handik.hand.model import HandModel
from handik.solve.ik import IKConfig, IKSolver


@dataclass(frozen=True)
class FitTrial:
    """One recovery trial: errors at the fitted theta (mm and degrees) and solver figures."""

    trial: int
    surface_error_mm: float
    joint_error_deg: float
    iterations: int
    reason: str
    seconds: float

    @property
    def recovered(self) -> bool:
        return self.surface_error_mm < 0.1 and self.joint_error_deg < 0.5


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def perturbed_start(
    model: HandModel, theta: np.ndarray, rng: np.random.Generator, error_deg: float, offset_m: float
) -> np.ndarray:
    """``theta`` (26,) moved by ``error_deg`` on every angle and ``offset_m`` in position."""
    start = theta.copy()
    error = np.deg2rad(error_deg)
    start[N_POSE:] += error * rng.choice([-1.0, 1.0], size=theta.size - N_POSE)
    start[0:3] += offset_m * _unit(rng)
    start[3:6] = compose_rotvec(error * _unit(rng), start[3:6])
    return model.clip_to_limits(start)


def fit_trials(
    trials: int,
    points: int = 1000,
    start_error_deg: float = 15.0,
    start_offset_m: float = 0.02,
    seed: int = 0,
    model: HandModel | None = None,
    config: IKConfig | None = None,
    use_normals: bool = True,
) -> list[FitTrial]:
    """Run ``trials`` seeded recovery trials; see the module docstring."""
    model = model or HandModel.default()
    solver = IKSolver(model, config)
    rng = np.random.default_rng(seed)
    results = []
    for trial in range(trials):
        base = model.zero_pose()
        base[3:6] = compose_rotvec(0.5 * rng.normal(size=3), base[3:6])
        truth = random_posture(model, rng, base=base)
        targets, _, normals = sample_capsule_surface(*capsules(model, truth), points, rng)
        start = perturbed_start(model, truth, rng, start_error_deg, start_offset_m)
        t0 = time.perf_counter()
        fit = solver.solve(targets, start, normals if use_normals else None)
        seconds = time.perf_counter() - t0
        results.append(
            FitTrial(
                trial=trial,
                surface_error_mm=fit.mean_distance_m * 1e3,
                joint_error_deg=float(np.rad2deg(np.abs(fit.theta[N_POSE:] - truth[N_POSE:])).mean()),
                iterations=fit.iterations,
                reason=fit.reason,
                seconds=seconds,
            )
        )
    return results
