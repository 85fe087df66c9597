"""The adaptive soft prior (``adaptive-soft``) against full DoF and the adaptive subspace.

Run: ``python benchmarks/soft_prior.py [--weights 1e-5,3e-5,1e-4] [--scenarios benchmark,natural,occlusion]
[--seeds 0] [--noisy] [--step 2]`` (prints; no asserts; about 5 s per scenario, method and seed on
2 cores). Each scenario is rendered with sensor noise (Kinect-like with ``--noisy``: 6 mm at 1 m,
5 % dropout, 64 points) and segmented once per noise seed; ``full``, ``adaptive-3+3`` and
``adaptive-soft-3+3`` at each prior weight (the soft prior alone: issue 16's other terms off)
track the same frames from the first true pose, the
fit monitor off (the paper's protocol). The table gives the mean joint-angle error (degrees) and
mean keypoint error (mm) per scenario and method, averaged over the seeds.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from handik.evaluate.experiments import PAPER_METHODS, prepare_synthetic, run_method
from handik.hand.keypoints import keypoints
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.tracker import TrackerConfig
from handik.tracker.config import TERMS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--weights", default="1e-5,3e-5,1e-4")
    parser.add_argument("--scenarios", default="benchmark,natural,occlusion")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--step", type=int, default=2, help="Every n-th frame of each scenario.")
    parser.add_argument("--noisy", action="store_true")
    args = parser.parse_args()
    model, camera = HandModel.default(), CameraIntrinsics.default()
    noise = SensorNoise(axial_sigma_m_at_1m=0.006, dropout=0.05) if args.noisy else SensorNoise()
    methods = {"full": PAPER_METHODS["full"], "adaptive-3+3": PAPER_METHODS["adaptive-3+3"]}
    for w in args.weights.split(","):
        methods[f"soft w={w}"] = TrackerConfig(method="adaptive-soft", n_components=3, n_correctives=3, monitor=None,
                                               soft_prior_weight=float(w), **dict.fromkeys(TERMS, 0.0))  # fmt: skip
    seeds = [int(s) for s in args.seeds.split(",")]
    print(f"{'scenario':<12}{'method':<18}{'joint deg':>10}{'keypoint mm':>12}")
    for name in args.scenarios.split(","):
        truth = scenario(name, model).theta[:: args.step]
        true_keypoints = keypoints(model, truth)
        errors = {label: [] for label in methods}
        for seed in seeds:
            frames = prepare_synthetic(truth, model, camera, noise, n_points=64 if args.noisy else 256, seed=seed)
            for label, config in methods.items():
                run = run_method(label, replace(config, n_points=64 if args.noisy else 256), frames, model)
                keypoint_mm = 1e3 * np.linalg.norm(keypoints(model, run.theta) - true_keypoints, axis=-1).mean()
                errors[label].append((np.mean(run.joint_error_deg), keypoint_mm))
        for label, values in errors.items():
            joint, keypoint = np.mean(values, axis=0)
            print(f"{name:<12}{label:<18}{joint:>10.2f}{keypoint:>12.2f}")


if __name__ == "__main__":
    main()
