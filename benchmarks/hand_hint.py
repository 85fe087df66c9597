"""The tracker with and without the hand hint (where the hand was two frames before decides which
end of a blob is the palm; ``SegmentConfig.palm_hint_radius_m``).

Run: ``python benchmarks/hand_hint.py [--frames 400] [--scenarios benchmark,natural]`` (prints;
no asserts; about a minute per scenario on 2 cores). Each scenario's first frames are rendered
with the default sensor noise at 320x240 and tracked by ``Tracker.track`` with the default
method and monitor, 512 points, from the first true pose, once with the hint (the default) and
once without (radius 0). Printed: mean and median joint-angle error (degrees), mean joint-position
error (mm), frames not ``ok``.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from handik.evaluate.metrics import joint_angle_error_deg, keypoint_errors_mm
from handik.hand.model import HandModel
from handik.preprocess.segment import SegmentConfig
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import scenario
from handik.tracker import Status, Tracker, TrackerConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=400)
    parser.add_argument("--scenarios", default="benchmark,natural")
    args = parser.parse_args()
    model, camera = HandModel.default(), CameraIntrinsics.default(320, 240)
    print(f"{'scenario':<12}{'hint':>6}{'frames':>8}{'mean deg':>10}{'median deg':>12}{'mean mm':>9}{'not ok':>8}")
    for name in args.scenarios.split(","):
        truth = scenario(name, model).theta[: args.frames]
        rng = np.random.default_rng(0)
        depth = [SensorNoise().apply(render_hand(model, t, camera), camera, rng) for t in truth]
        for radius in (SegmentConfig.palm_hint_radius_m, 0.0):
            config = TrackerConfig(n_points=512)
            config = replace(config, segment=replace(config.segment, palm_hint_radius_m=radius))
            results = list(Tracker(model, camera, config=config, initial_theta=truth[0]).track(depth))
            theta = np.array([r.theta for r in results])
            angle = joint_angle_error_deg(theta, truth)
            position = keypoint_errors_mm(model, theta, truth).mean(axis=1)
            not_ok = sum(r.status != Status.OK for r in results)
            print(f"{name:<12}{'on' if radius else 'off':>6}{len(truth):>8}{angle.mean():10.2f}"
                  f"{np.median(angle):12.2f}{position.mean():9.1f}{not_ok:8d}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
