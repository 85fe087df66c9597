"""Where a tracked frame's time goes: adaptive method, k = 512, 320x240 (the speed target).

Run: ``python benchmarks/profile_frame.py [--frames 300]`` (prints; no asserts). Two views of
the same frames of the ``benchmark`` scenario, after 10 warm-up frames, on one thread:

1. the Python side with ``cProfile`` (the standard library's deterministic profiler): which
   functions the frame spends its time in, by own time;
2. inside the compiled IK (one numba call per solve, which cProfile sees as one line): the
   kernel's own stage clock (``IKSolver.profile``), milliseconds per frame per stage.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import time
from dataclasses import replace

import numba
import numpy as np

from handik.bench.track import METHOD_CONFIGS, benchmark_frames
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.solve.lm import STAGES
from handik.tracker import Tracker


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--method", default="adaptive", choices=sorted(METHOD_CONFIGS))
    parser.add_argument("--k", type=int, default=512)
    args = parser.parse_args()
    numba.set_num_threads(1)
    model, camera = HandModel.default(), CameraIntrinsics.default()
    truth, frames = benchmark_frames(camera, args.frames + 10, model)
    config = replace(METHOD_CONFIGS[args.method], n_points=args.k)

    tracker = Tracker(model, camera, config=config, initial_theta=truth[0])
    for depth in frames[:10]:
        tracker.process(depth)
    profiler = cProfile.Profile()
    t0 = time.perf_counter()
    profiler.enable()
    for depth in frames[10:]:
        tracker.process(depth)
    profiler.disable()
    seconds = time.perf_counter() - t0
    print(f"{args.method}, k = {args.k}, {camera.width}x{camera.height}: {args.frames} frames, "
          f"{1e3 * seconds / args.frames:.2f} ms per frame under cProfile")  # fmt: skip
    text = io.StringIO()
    pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(15)
    lines = [line for line in text.getvalue().splitlines() if line.strip()]
    start = next(i for i, line in enumerate(lines) if line.lstrip().startswith("ncalls"))
    print("\n".join(lines[start:]))

    tracker = Tracker(model, camera, config=config, initial_theta=truth[0])
    timings = np.zeros(len(STAGES))
    for solver in (tracker.solver, tracker.refiner):
        solver.profile = timings
    for i, depth in enumerate(frames):
        if i == 10:
            timings[:] = 0.0
        tracker.process(depth)
    print("\nInside the compiled IK (the kernel's stage clock), ms per frame:")
    for name, value in zip(STAGES, timings / args.frames * 1e3, strict=True):
        print(f"  {name:<18}{value:7.3f}")


if __name__ == "__main__":
    main()
