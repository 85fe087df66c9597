"""Segmentation on the real-like scenes: how often the hand is found, and why not.

Run: ``python benchmarks/segmentation.py [--scenes scene-body,...] [--step 1] [--colour]
[--no-held] [--held-out]`` (prints; no asserts; a few minutes for every scene). Each scene of
:mod:`handik.synthetic.scenes` is rendered with sensor noise and segmented frame by frame on
its own (no previous frame); the outcomes are those of :mod:`handik.evaluate.segmentation`;
``other %``, the mean share of the mask that is not hand over the frames scored "hand".
``--held-out``: instead, held objects the named scenes do not have (other sizes, grasp motions
of other seeds, other cameras, a real mug's handle, another noise seed), to check the
held-object test (:mod:`handik.preprocess.held`) on what it was not developed on.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np

from handik.evaluate.segmentation import OUTCOMES, hand_rate, outcome_counts, score
from handik.hand.model import HandModel
from handik.preprocess.segment import SegmentConfig, segment_hand
from handik.synthetic.scenes import (
    SCENE_NAMES,
    Scene,
    _grasp_motion,
    _grasp_turn,
    arm,
    camera,
    held_cylinder,
    held_sphere,
    holding,
    scene,
    torso,
)  # fmt: skip


def held_out(model: HandModel) -> list[Scene]:
    """Held objects unlike the named scenes': (name, camera, motion, object) variants."""

    def grasp(name, cam, theta, obj, body=False):
        theta, held = holding(model, theta, obj)  # (the hand closed on the object, not through it)

        def objects(i, t):
            out = arm(t, 0.4, to=(0.15, 0.25, 0.9) if body else None).plus(held(i, t))
            return out.plus(torso(0.05, 0.02, 0.92)) if body else out

        return Scene(name, name, camera(cam), theta, len(theta), objects)

    return [
        grasp("held-cylinder-3cm", "sr305-640", _grasp_turn(model, 11), lambda t: held_cylinder(t, 0.03, 0.18)),
        grasp("held-cylinder-4.5cm", "d435-848", _grasp_turn(model, 12), lambda t: held_cylinder(t, 0.045, 0.12)),
        grasp("held-ball-3.3cm", "sr305-320", _grasp_turn(model, 13), lambda t: held_sphere(t, 0.033)),
        grasp("held-ball-5cm", "d405-640", _grasp_turn(model, 14), lambda t: held_sphere(t, 0.05)),
        grasp("held-mug-4.5cm", "sr305-320", _grasp_turn(model, 15),
              lambda t: held_cylinder(t, 0.045, 0.11, mug=True), body=True),
        grasp("held-front-4cm", "d405-640", _grasp_motion(model, "front", 16), lambda t: held_cylinder(t, 0.04, 0.15)),
        grasp("held-ulnar-3.5cm", "sr305-320", _grasp_motion(model, "ulnar", 17),
              lambda t: held_cylinder(t, 0.035, 0.14), body=True),
        # a real mug's handle, attached to its side (the named scenes' floats off it)
        grasp("held-mug-handle", "d405-640", _grasp_turn(model, 18),
              lambda t: held_cylinder(t, 0.04, 0.1, mug=True, attached=True)),
    ]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=",".join(SCENE_NAMES))
    parser.add_argument("--step", type=int, default=1, help="Every n-th frame.")
    parser.add_argument("--points", type=int, default=256)
    parser.add_argument("--colour", action="store_true",
                        help="Give the segmentation a colour image (hand and arm skin, the rest not).")  # fmt: skip
    parser.add_argument("--no-held", dest="held", action="store_false",
                        help="Look for no object held in the hand (SegmentConfig.held, on by default).")  # fmt: skip
    parser.add_argument("--held-out", action="store_true",
                        help="Held objects the named scenes do not have (another noise seed too).")  # fmt: skip
    parser.add_argument("--working-width", type=int, default=SegmentConfig().working_width,
                        help="Segment wider images on every f-th pixel (0: full resolution).")  # fmt: skip
    args = parser.parse_args()
    model = HandModel.default()
    config = SegmentConfig(n_points=args.points, working_width=args.working_width,
                           held=SegmentConfig().held if args.held else None)  # fmt: skip
    all_scores, failures = [], Counter()
    print(f"{'scene':<18}{'camera':>10}{'frames':>7}{'hand %':>8}  {'ms':>5}{'other %':>8}  outcomes")
    chosen = held_out(model) if args.held_out else [scene(name, model) for name in args.scenes.split(",")]
    for sc in chosen:
        name = sc.name
        scores, ms = [], []
        for i, frame in enumerate(sc.render(model, seed=1 if args.held_out else 0)):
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
        hands = [s.other_share for s in scores if s.outcome == "hand"]
        other = f"{100 * np.mean(hands):.1f}" if hands else "-"
        print(f"{name:<18}{cam:>10}{len(scores):>7}{rate_text:>8}  {np.median(ms):5.1f}{other:>8}  "
              f"{outcome_counts(scores)}")  # fmt: skip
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
