"""What Ray buys and costs for ``handik batch track`` on this machine (issue 19; docs/batch.md).

Run: ``python benchmarks/batch_speedup.py [--recordings 8] [--frames 120] [--tiny 50] [--repeats 2]``
(prints; no asserts; needs Ray, ``pip install "handik[ray]"``; about 4 minutes on 2 cores).

1. Speed-up: ``--recordings`` rendered recordings of ``--frames`` frames each (the ``natural``
   scenario, default sensor noise), tracked with the default settings of ``handik track``, on
   one Ray started here, with 2 workers against 1, the two alternately ``--repeats`` times
   (the machine may be shared: alternating spreads what others do over both). The wall time
   of each batch, without Ray's start; the ratio of the means.
2. Overhead per task: ``--tiny`` recordings of one frame, tracked on Ray with one worker
   against the local process (``--ray off``), alternately: the wall time per recording and
   what is left of it after the time inside the tasks (scheduling, passing the task and its
   result, the batch's bookkeeping). Ray's start and each worker's first task (the imports,
   the compiled kernels loaded from numba's cache) are given apart: a batch pays them once.

Ray runs its workers at nice 15 (``RAY_worker_niceness``): on a machine that others use too,
they get what the others leave. ``--niceness 0`` starts them at the priority of everything else.
The load average is printed with each round.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from handik.batch.engine import LocalEngine, RayEngine
from handik.batch.track import TrackSettings, find_recordings, plan_batch, track_batch
from handik.hand.model import HandModel
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.synthetic.synth import synthesize


def make_recordings(root: Path, n: int, frames: int, prefix: str) -> list:
    model = HandModel.default()
    theta = scenario("natural", model).theta
    for i in range(n):
        start = (i * 37) % max(len(theta) - frames, 1)  # a different stretch of the scenario each
        synthesize(theta[start : start + frames], root / f"{prefix}{i:02d}", model=model, noise=SensorNoise(), seed=i)
    return find_recordings([str(root / f"{prefix}*")])


def timed_batch(recordings, root: Path, engine, settings: TrackSettings) -> tuple[float, float, float]:
    """(wall seconds, seconds inside the tasks, CPU seconds inside them) of one batch into a fresh folder."""
    out = Path(tempfile.mkdtemp(dir=root, prefix="out-"))
    try:
        start = time.perf_counter()
        run = track_batch(plan_batch(recordings, out, settings), engine)
        wall = time.perf_counter() - start
    finally:
        shutil.rmtree(out)
    if run.failed:
        raise RuntimeError(f"failed: {run.failed}")
    return wall, sum(o.seconds for o in run.outcomes), sum(o.cpu_seconds for o in run.outcomes)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--recordings", type=int, default=8)
    parser.add_argument("--frames", type=int, default=120)
    parser.add_argument("--tiny", type=int, default=50)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--niceness", type=int, default=None, help="Ray's worker niceness [Ray's own: 15]")
    args = parser.parse_args()
    if args.niceness is not None:  # read by the raylet this script starts, for the workers it starts
        os.environ["RAY_worker_niceness"] = str(args.niceness)
    settings = TrackSettings()  # handik track's defaults
    root = Path(tempfile.mkdtemp(prefix="handik-batch-bench-"))
    try:
        t0 = time.perf_counter()
        big = make_recordings(root, args.recordings, args.frames, "rec")
        tiny = make_recordings(root, args.tiny, 1, "tiny")
        print(f"{os.cpu_count()} CPUs; {args.recordings} recordings of {args.frames} frames and {args.tiny} of one "
              f"frame rendered in {time.perf_counter() - t0:.0f} s\n")  # fmt: skip

        t0 = time.perf_counter()
        engine = RayEngine(workers=2)
        started = time.perf_counter() - t0
        niceness = os.environ.get("RAY_worker_niceness", "15 (Ray's default)")
        print(f"Ray started in {started:.1f} s: {engine.description}; workers at nice {niceness}")
        t0 = time.perf_counter()
        warm = track_batch(plan_batch(tiny[:2], Path(tempfile.mkdtemp(dir=root)), settings), engine)
        first = [o.seconds for o in warm.outcomes]
        print(f"each worker's first task: {time.perf_counter() - t0:.1f} s for both, "
              f"{', '.join(f'{s:.2f}' for s in first)} s inside the tasks (kernels from numba's cache)\n")  # fmt: skip

        walls: dict[int, list[float]] = {1: [], 2: []}
        cpus: dict[int, list[float]] = {1: [], 2: []}
        for repeat in range(args.repeats):
            for workers in (1, 2):
                engine.workers = workers
                wall, inside, cpu = timed_batch(big, root, engine, settings)
                walls[workers].append(wall)
                cpus[workers].append(cpu)
                load = ", ".join(f"{x:.1f}" for x in os.getloadavg())
                print(f"  round {repeat + 1}: {workers} worker{'s' if workers > 1 else ' '} {wall:6.1f} s "
                      f"(in the tasks {inside:.1f} s, of CPU {cpu:.1f} s; load average after it {load})")  # fmt: skip
        one, two = np.mean(walls[1]), np.mean(walls[2])
        print(f"1. {args.recordings} recordings x {args.frames} frames: 1 worker {one:.1f} s, 2 workers {two:.1f} s, "
              f"speed-up {one / two:.2f}x")  # fmt: skip
        used = {w: sum(cpus[w]) / sum(walls[w]) for w in (1, 2)}
        print(f"   cores the batch had (CPU seconds in the tasks / wall seconds): 1 worker {used[1]:.2f}, "
              f"2 workers {used[2]:.2f}\n")  # fmt: skip

        engine.workers = 1
        local = LocalEngine()
        track_batch(plan_batch(tiny[:1], Path(tempfile.mkdtemp(dir=root)), settings), local)  # this process warm too
        per: dict[str, list[tuple[float, float]]] = {"ray": [], "local": []}
        for _ in range(args.repeats):
            for name, which in (("local", local), ("ray", engine)):
                wall, inside, _ = timed_batch(tiny, root, which, settings)
                per[name].append((wall / args.tiny, (wall - inside) / args.tiny))
        print(f"2. {args.tiny} recordings of one frame, one at a time: ms per recording [of it outside the task]")
        for name in ("local", "ray"):
            wall_ms = np.mean([w for w, _ in per[name]]) * 1e3
            outside_ms = np.mean([o for _, o in per[name]]) * 1e3
            print(f"   {name:<6} {wall_ms:7.1f}  [{outside_ms:6.1f}]")
        extra = np.mean([o for _, o in per["ray"]]) - np.mean([o for _, o in per["local"]])
        print(f"   Ray's overhead per task beyond the local process: {extra * 1e3:.1f} ms; once per batch: "
              f"{started:.1f} s to start, and each worker's first task")  # fmt: skip
        engine.close()
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
