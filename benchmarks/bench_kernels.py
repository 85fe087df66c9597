"""Median timings of the numerical kernels and of one full-DoF IK solve.

Run: ``python benchmarks/bench_kernels.py`` (prints a table; no asserts). The first call of each
numba kernel is excluded (compilation, or loading it from numba's cache).
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np

from handik.geometry.capsules import closest_points, closest_points_reference, sample_capsule_surface
from handik.hand.collision import random_posture
from handik.hand.jacobian import normal_equations
from handik.hand.kinematics import capsules, forward_kinematics, forward_kinematics_reference, kinematics
from handik.hand.model import HandModel
from handik.solve import ik_kernel
from handik.solve.benchmark import perturbed_start
from handik.solve.ik import IKSolver


def median_us(fn, repeat: int = 200) -> float:
    fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e6)


def cpu_name() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    model = HandModel.default()
    rng = np.random.default_rng(0)
    theta = random_posture(model, rng)
    caps = capsules(model, theta)
    print(f"machine: {cpu_name()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print(f"{'kernel':<44} {'median':>12}")
    rows = [
        ("forward kinematics, 1 pose (numba)", lambda: forward_kinematics(model, theta)),
        ("forward kinematics, 1 pose (NumPy reference)", lambda: forward_kinematics_reference(model, theta)),
    ]
    H, g, moments = np.empty((26, 26)), np.empty(26), np.empty((16, ik_kernel.N_MOMENTS))  # shared workspace
    for k in (256, 512, 1024):
        targets, _, normals = sample_capsule_surface(*caps, k, rng)
        rows.append((f"closest points, k={k} (numba)", lambda t=targets: closest_points(t, *caps)))
        rows.append((f"closest points, k={k} (NumPy reference)", lambda t=targets: closest_points_reference(t, *caps)))
        out = (np.empty(k, dtype=np.int64), np.empty((k, 3)), np.empty(k), np.empty((k, 3)))
        rows.append(
            (
                f"closest points, k={k} (IK kernel, 1 thread)",
                lambda t=targets, o=out: ik_kernel._closest(t, *caps, *o, o[3], -2.0, 1),
            )
        )
        seg, surface, _, _ = closest_points(targets, *caps)
        joints = model.arrays.segment_joints[seg]
        frames = forward_kinematics(model, theta)[joints]
        local = np.einsum("kji,kj->ki", frames[:, :3, :3], surface - frames[:, :3, 3])
        state = kinematics(model, theta)
        rows.append(
            (
                f"normal equations, k={k} (numba)",
                lambda j=joints, q=local, t=targets, s=state: normal_equations(model, theta, j, q, t, state=s),
            )
        )
        weights, zeros = np.full(k, 1.0 / k), np.zeros((k, 3))
        rows.append(
            (
                f"normal equations, k={k} (IK kernel, moments)",
                lambda j=joints, q=local, t=targets, s=state, w=weights, z=zeros: ik_kernel.normal_equations_moments(
                    *s, model.arrays.chain_dofs, j, q, t, w, z, 0.0, moments, H, g
                ),
            )
        )
    for name, fn in rows:
        print(f"{name:<44} {median_us(fn):10.1f} us")

    solver = IKSolver(model)
    durations, iterations = [], []
    for _ in range(30):
        truth = random_posture(model, rng)
        targets, _, normals = sample_capsule_surface(*capsules(model, truth), 512, rng)
        start = perturbed_start(model, truth, rng, 15.0, 0.02)
        t0 = time.perf_counter()
        result = solver.solve(targets, start, normals)
        durations.append(time.perf_counter() - t0)
        iterations.append(result.iterations)
    print(
        f"{'IK solve from 15 deg / 2 cm, k=512':<44} {np.median(durations) * 1e3:10.1f} ms "
        f"(median {np.median(iterations):.0f} iterations, "
        f"{np.median(np.array(durations) / np.array(iterations)) * 1e6:.0f} us each)"
    )


if __name__ == "__main__":
    main()
