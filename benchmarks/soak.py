"""A long synthetic stream through the tracker: NaNs, statuses and memory (RSS) over time.

Run: ``python benchmarks/soak.py [--frames 10000] [--method adaptive]``. Frames are rendered
on the fly (the benchmark scenario, looped), segmented and tracked; nothing is kept, so the
resident memory should stay flat.
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np

from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import scenario
from handik.tracker import Tracker, TrackerConfig


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=10_000)
    parser.add_argument("--method", default="adaptive")
    args = parser.parse_args()
    model = HandModel.default()
    camera = CameraIntrinsics.default()
    truth = scenario("benchmark", model).theta
    tracker = Tracker(model, camera, config=TrackerConfig(method=args.method, reinitialise=True))
    rng = np.random.default_rng(0)
    statuses: dict[str, int] = {}
    nans = 0
    start = time.perf_counter()
    print(f"{'frame':>7} {'RSS MB':>8} {'s':>7}")
    for i in range(args.frames):
        depth = SensorNoise().apply(render_hand(model, truth[i % len(truth)], camera), camera, rng)
        result = tracker.process(depth)
        statuses[str(result.status)] = statuses.get(str(result.status), 0) + 1
        nans += int(not np.all(np.isfinite(result.theta)))
        if i in (0, 99) or (i + 1) % 1000 == 0:
            print(f"{i + 1:7d} {rss_mb():8.1f} {time.perf_counter() - start:7.0f}", flush=True)
    print(f"statuses {statuses}, frames with non-finite theta {nans}")


if __name__ == "__main__":
    main()
