"""What the silhouette term (model to data) changes: every method's error per term weight.

Run: ``python benchmarks/model_to_data.py [--weights 0,1,3] [--scenarios benchmark,natural,occlusion]
[--methods full,adaptive-3+3] [--step 2] [--noisy]`` (prints; no asserts; about 5 s per scenario,
method and weight on 2 cores). Each scenario is rendered once with sensor noise (Kinect-like with
``--noisy``: 6 mm at 1 m, 5 % dropout) and segmented; every method of the paper tracks the same
frames from the first true pose, the fit monitor off (the paper's protocol), with
``TrackerConfig.silhouette_weight`` set to each weight (0: the paper's energy). The table gives
the mean joint-angle error (degrees), the mean keypoint error (mm), the mean data distance (mm)
and the share of keypoints in space the camera saw as empty
(:func:`handik.tracker.monitor.inconsistent_keypoints`), per scenario, method and weight.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from handik.evaluate.experiments import PAPER_METHODS, prepare_synthetic, run_method
from handik.hand.keypoints import keypoints
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.tracker.monitor import inconsistent_keypoints


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default="0,1,3")
    parser.add_argument("--scenarios", default="benchmark,natural,occlusion")
    parser.add_argument("--methods", default="full,adaptive-3+3")
    parser.add_argument("--step", type=int, default=2, help="Every n-th frame of each scenario.")
    parser.add_argument("--noisy", action="store_true")
    args = parser.parse_args()
    model, camera = HandModel.default(), CameraIntrinsics.default()
    noise = SensorNoise(axial_sigma_m_at_1m=0.006, dropout=0.05) if args.noisy else SensorNoise()
    weights = [float(w) for w in args.weights.split(",")]
    print(f"{'scenario':<12}{'method':<14}{'weight':>7}{'joint deg':>10}{'keypt mm':>9}{'data mm':>8}"
          f"{'free-space kp':>14}{'s':>6}")  # fmt: skip
    for name in args.scenarios.split(","):
        truth = scenario(name, model).theta[:: args.step]
        frames = prepare_synthetic(truth, model, camera, noise, n_points=64 if args.noisy else 256)
        true_keypoints = keypoints(model, truth)
        for method in args.methods.split(","):
            for weight in weights:
                config = replace(PAPER_METHODS[method], silhouette_weight=weight)
                t0 = time.perf_counter()
                run = run_method(method, config, frames, model)
                seconds = time.perf_counter() - t0
                fitted = keypoints(model, run.theta)
                keypoint_mm = 1e3 * np.linalg.norm(fitted - true_keypoints, axis=-1).mean()
                data_mm = np.mean([r.constraint_error_mm for r in run.results if r.has_hand])
                inconsistent = np.mean(
                    [inconsistent_keypoints(k, d, camera).mean() for k, d in zip(fitted, frames.depth, strict=True)]
                )
                print(f"{name:<12}{method:<14}{weight:>7g}{np.mean(run.joint_error_deg):>10.2f}{keypoint_mm:>9.2f}"
                      f"{data_mm:>8.2f}{100 * inconsistent:>13.1f}%{seconds:>6.1f}")  # fmt: skip


if __name__ == "__main__":
    main()
