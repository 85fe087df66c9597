"""Median timings of the numerical kernels and of one full-DoF IK fit (``handik bench kernels``).

Each kernel beside its NumPy specification, on a random valid posture of the default hand and
points sampled on its surface; the first call of each is excluded (compilation, or loading it
from numba's cache).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from handik.bench.fit import perturbed_start
from handik.geometry.capsules import (
    closest_points,
    closest_points_blocked,
    closest_points_reference,
    sample_capsule_surface,
)
from handik.hand.collision import random_posture
from handik.hand.jacobian import N_MOMENTS, normal_equations, normal_equations_moments, normal_equations_reference
from handik.hand.kinematics import capsules, forward_kinematics, kinematics, kinematics_reference
from handik.hand.layout import N_JOINTS, N_PARAMS
from handik.hand.model import HandModel
from handik.solve.ik import IKSolver


@dataclass(frozen=True)
class KernelTiming:
    """Median microseconds of one call of ``kernel`` (over ``calls`` calls)."""

    kernel: str
    us: float
    calls: int


def median_us(fn: Callable[[], object], repeat: int) -> float:
    """Median microseconds of ``fn()`` over ``repeat`` calls after one untimed call."""
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def bench_kernels(ks=(256, 512, 1024), repeat: int = 200, fits: int = 30, seed: int = 0) -> list[KernelTiming]:
    """Timings of forward kinematics, closest points and the normal equations (each kernel and
    its specification) for every ``k``, and of ``fits`` IK fits from 15 degrees and 2 cm off at
    k = 512 (one row, ``us`` per fit)."""
    model = HandModel.default()
    rng = np.random.default_rng(seed)
    theta = random_posture(model, rng)
    caps = capsules(model, theta)
    rows = [
        ("forward kinematics, 1 pose (numba)", lambda: forward_kinematics(model, theta)),
        ("forward kinematics, 1 pose (NumPy specification)", lambda: kinematics_reference(model, theta)),
    ]
    H, g = np.empty((N_PARAMS, N_PARAMS)), np.empty(N_PARAMS)  # shared workspace
    moments = np.empty((N_JOINTS, N_MOMENTS))
    for k in ks:
        targets, _, _ = sample_capsule_surface(*caps, k, rng)
        out = (np.empty(k, dtype=np.int64), np.empty((k, 3)), np.empty(k), np.empty((k, 3)))
        rows += [
            (f"closest points, k={k} (numba, parallel)", lambda t=targets: closest_points(t, *caps)),
            (f"closest points, k={k} (IK kernel, 1 thread)",
             lambda t=targets, o=out: closest_points_blocked(t, *caps, *o, o[3], -2.0, 1)),
            (f"closest points, k={k} (NumPy specification)", lambda t=targets: closest_points_reference(t, *caps)),
        ]  # fmt: skip
        seg, surface, _, _ = closest_points(targets, *caps)
        joints = model.arrays.segment_joints[seg]
        frames = forward_kinematics(model, theta)[joints]
        local = np.einsum("kji,kj->ki", frames[:, :3, :3], surface - frames[:, :3, 3])
        state = kinematics(model, theta)
        weights, zeros = np.full(k, 1.0 / k), np.zeros((k, 3))
        args = (*state, model.arrays.chain_dofs, joints, local, targets, weights, zeros, 0.0)
        rows += [
            (f"normal equations, k={k} (numba, point by point)",
             lambda j=joints, q=local, t=targets, s=state: normal_equations(model, theta, j, q, t, state=s)),
            (f"normal equations, k={k} (IK kernel, moments)",
             lambda a=args: normal_equations_moments(*a, moments, H, g)),
            (f"normal equations, k={k} (NumPy specification)", lambda a=args: normal_equations_reference(*a)),
        ]  # fmt: skip
    out = [KernelTiming(name, median_us(fn, repeat), repeat) for name, fn in rows]
    solver = IKSolver(model)
    durations = []
    for _ in range(fits):
        truth = random_posture(model, rng)
        targets, _, normals = sample_capsule_surface(*capsules(model, truth), 512, rng)
        start = perturbed_start(model, truth, rng, 15.0, 0.02)
        t0 = time.perf_counter()
        solver.solve(targets, start, normals)
        durations.append(time.perf_counter() - t0)
    out.append(KernelTiming("IK fit from 15 deg / 2 cm, k=512", float(np.median(durations) * 1e6), fits))
    return out
