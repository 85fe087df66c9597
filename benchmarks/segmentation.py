"""Segmentation on the real-like scenes: how often the hand is found, and why not.

Run: ``python benchmarks/segmentation.py [--scenes scene-body,...] [--step 1] [--colour]`` (prints; no
asserts; a few minutes for every scene). Each scene of :mod:`handik.synthetic.scenes` is
rendered with sensor noise and segmented frame by frame on its own (no previous frame); the
outcomes are those of :mod:`handik.evaluate.segmentation`.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from handik.evaluate.segmentation import OUTCOMES, hand_rate, outcome_counts, score
from handik.hand.model import HandModel
from handik.preprocess.segment import SegmentConfig, segment_hand
from handik.synthetic.scenes import SCENE_NAMES, scene


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=",".join(SCENE_NAMES))
    parser.add_argument("--step", type=int, default=1, help="Every n-th frame.")
    parser.add_argument("--points", type=int, default=256)
    parser.add_argument("--colour", action="store_true",
                        help="Give the segmentation a colour image (hand and arm skin, the rest not).")  # fmt: skip
    parser.add_argument("--working-width", type=int, default=SegmentConfig().working_width,
                        help="Segment wider images on every f-th pixel (0: full resolution).")  # fmt: skip
    args = parser.parse_args()
    model = HandModel.default()
    config = SegmentConfig(n_points=args.points, working_width=args.working_width)
    all_scores, failures = [], Counter()
    print(f"{'scene':<18}{'camera':>10}{'frames':>7}{'hand %':>8}  {'ms':>5}  outcomes")
    for name in args.scenes.split(","):
        sc = scene(name, model)
        scores, ms = [], []
        for i, frame in enumerate(sc.render()):
            if i % args.step:
                continue
            t0 = time.perf_counter()
            seg = segment_hand(frame.depth_m, sc.camera, config, frame.colour(i) if args.colour else None)
            ms.append((time.perf_counter() - t0) * 1e3)
            s = score(seg, frame, sc.camera)
            scores.append(s)
            if s.outcome not in ("hand", "none", "too little hand"):
                failures[(s.outcome, s.reason)] += 1
        rate = hand_rate(scores)
        rate_text = "-" if np.isnan(rate) else f"{100 * rate:.1f}"
        cam = f"{sc.camera.width}x{sc.camera.height}"
        print(f"{name:<18}{cam:>10}{len(scores):>7}{rate_text:>8}  {np.median(ms):5.1f}  {outcome_counts(scores)}")
        all_scores += scores
    scored = sum(s.outcome in OUTCOMES[:5] for s in all_scores)
    empty = sum(s.outcome in ("none", "false hand") for s in all_scores)
    false_hands = sum(s.outcome == "false hand" for s in all_scores)
    print(f"\nall scenes: hand in {100 * hand_rate(all_scores):.2f} % of the {scored} frames showing >= 20 cm2 of "
          f"hand; false hands {false_hands} of {empty} frames without one")  # fmt: skip
    print("failures by cause (outcome, the segmentation's reason): count")
    for (outcome, reason), n in failures.most_common():
        print(f"  {outcome:<14} {reason or '-':<18} {n}")


if __name__ == "__main__":
    main()
