"""How much of the hand the segmentation keeps on the scenarios' renders (the hand and the model's
forearm stub, no arm beyond it): frames that keep less than 60 % of the visible hand.

Run: ``python benchmarks/hand_kept.py [--scenarios benchmark,natural,...] [--step 2] [--hint]`` (prints; no
asserts; about a minute). Each scenario is rendered with the default sensor noise (one generator,
seed 0, over its frames) and every ``step``-th frame segmented (256 points); the hand is every
capsule but the forearm stub. A frame that keeps less than 60 % of it was, before the forearm
fix of issue 15, mostly one where the stub was taken for the palm and the hand cut off.
"""

from __future__ import annotations

import argparse

import numpy as np

from handik.hand.keypoints import hand_hint
from handik.hand.model import HandModel
from handik.preprocess.segment import SegmentConfig, segment_hand
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import scenario

SCENARIOS = "benchmark,natural,occlusion,single-finger,spread,thumb-touch,fast"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default=SCENARIOS)
    parser.add_argument("--step", type=int, default=2)
    parser.add_argument("--hint", action="store_true",
                        help="Give each frame the true palm centre and wrist of 2 frames before (of the "
                             "scenario's 30 fps frames) as the hand hint, as the tracker gives its fit's.")  # fmt: skip
    args = parser.parse_args()
    model, camera = HandModel.default(), CameraIntrinsics.default()
    forearm = model.segment_names.index("forearm")
    print(f"{'scenario':<15}{'frames':>7}{'< 60 % kept':>12}{'none kept':>10}")
    for name in args.scenarios.split(","):
        rng, noise = np.random.default_rng(0), SensorNoise()
        kept = []
        poses = scenario(name, model).theta
        for i in range(0, len(poses), args.step):
            frame = render_hand(model, poses[i], camera)
            depth = noise.apply(frame, camera, rng)
            hand = (frame.segment >= 0) & (frame.segment != forearm) & (depth > 0)
            hint = hand_hint(model, poses[i - 2]) if args.hint and i >= 2 else None
            mask = segment_hand(depth, camera, SegmentConfig(n_points=256), hand_hint_m=hint).mask
            kept.append((mask & hand).sum() / max(hand.sum(), 1))
        kept = np.array(kept)
        print(f"{name:<15}{len(kept):>7}{int(np.sum(kept < 0.6)):>12}{int(np.sum(kept == 0)):>10}")


if __name__ == "__main__":
    main()
