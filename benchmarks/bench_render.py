"""Rendering and segmentation speed on the benchmark scenario (medians; no asserts).

Run: ``python benchmarks/bench_render.py``.
"""

from __future__ import annotations

import time

import numpy as np

from handik.hand.model import HandModel
from handik.preprocess.segment import segment_hand
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import scenario


def median_ms(fn, items) -> float:
    fn(items[0])  # compile or load the kernels
    times = []
    for item in items:
        t0 = time.perf_counter()
        fn(item)
        times.append(time.perf_counter() - t0)
    return float(np.median(times) * 1e3)


def main() -> None:
    model = HandModel.default()
    poses = scenario("benchmark", model).theta[::5]
    rng = np.random.default_rng(0)
    print(f"{'step':<40} {'320x240':>10} {'640x480':>10}")
    for label, make in (
        ("ray-cast render (noiseless)", lambda cam: lambda pose: render_hand(model, pose, cam)),
        (
            "render + sensor noise",
            lambda cam: lambda pose: SensorNoise().apply(render_hand(model, pose, cam), cam, rng),
        ),
    ):
        cells = [median_ms(make(CameraIntrinsics.default(w, h)), poses) for w, h in ((320, 240), (640, 480))]
        print(f"{label:<40} {cells[0]:8.2f} ms {cells[1]:8.2f} ms")
    cells = []
    for w, h in ((320, 240), (640, 480)):
        cam = CameraIntrinsics.default(w, h)
        frames = [SensorNoise().apply(render_hand(model, pose, cam), cam, rng) for pose in poses[:60]]
        cells.append(median_ms(lambda depth, cam=cam: segment_hand(depth, cam), frames))
    print(f"{'segmentation + subsampling (k=512)':<40} {cells[0]:8.2f} ms {cells[1]:8.2f} ms")


if __name__ == "__main__":
    main()
