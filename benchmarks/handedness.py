"""How often ``--hand auto`` picks the hand in view, and what a fixed wrong hand reports.

Run: ``python benchmarks/handedness.py [--scenarios single-finger,spread] [--starts 20]``
(prints; no asserts). Each scenario is rendered with a left and a right hand (sensor noise) and

1. tracked whole with ``hand=auto``, with the hand in view fixed and with the other hand fixed:
   per run the frames reported with the hand in view, the ``ok`` frames, the median
   joint-angle error against the truth (the hand's own theta), and the seconds of tracking;
2. (``--starts N``) tracked with ``hand=auto`` from scratch from every N-th frame until the
   first handedness window closes: how often its votes pick the hand in view, the other one,
   or neither (a tie: the model given, the right hand, is kept).

The real SR305 frames (``../shared/data/depth``, right hands) are tracked with ``hand=auto``
where they are found.
"""

from __future__ import annotations

import argparse
import time
from collections import Counter
from pathlib import Path

import numpy as np

from handik.evaluate.metrics import joint_angle_error_deg
from handik.hand.model import HandModel
from handik.preprocess.segment import SegmentConfig, segment_hand
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.recording import Recording
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import scenario
from handik.tracker import Status, Tracker, TrackerConfig
from handik.tracker.handedness import other_hand

SCENARIOS = "single-finger,spread,occlusion,thumb-touch,fast"
SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "depth"


def frames(name: str, hand: str, camera: CameraIntrinsics):
    """``(truth (n, 26), segmentations)`` of a scenario rendered with ``hand``."""
    model = HandModel.default(hand)
    truth = scenario(name, model).theta
    rng = np.random.default_rng(0)
    config = SegmentConfig()
    segs = [segment_hand(SensorNoise().apply(render_hand(model, t, camera), camera, rng), camera, config)
            for t in truth]  # fmt: skip
    return truth, segs


def whole(camera, truth, segs, hand_in_view: str, mode: str) -> str:
    tracker = Tracker(HandModel.default(), camera, config=TrackerConfig(hand=mode))
    t0 = time.perf_counter()
    results = list(tracker.track(segs))
    seconds = time.perf_counter() - t0
    right_hand = np.mean([r.hand == hand_in_view for r in results])
    ok = sum(r.status == Status.OK for r in results)
    error = np.median(joint_angle_error_deg(np.array([r.theta for r in results]), truth))
    checked = sum("hand" in r.timings_ms for r in results)
    return (f"{mode:>6}: hand in view on {right_hand:6.1%} of {len(results)} frames, {ok:3d} ok, "
            f"joint error median {error:5.1f} deg, {checked:3d} frames checked, {seconds:5.1f} s")  # fmt: skip


def first_window(camera, segs, start: int, max_frames: int) -> str | None:
    """The hand the first window's votes pick tracking from ``start`` (None: a tie)."""
    tracker = Tracker(HandModel.default(), camera, config=TrackerConfig(hand="auto"))
    for k, _ in enumerate(tracker.track(segs[start : start + max_frames])):
        if k and not tracker.hand_evidence.open:
            break
    return tracker.hand_evidence.leader()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenarios", default=SCENARIOS)
    parser.add_argument("--starts", type=int, default=20, help="Every N-th frame as a start (0: none).")
    parser.add_argument("--whole", action=argparse.BooleanOptionalAction, default=True)
    args = parser.parse_args()
    camera = CameraIntrinsics.default()
    picks: Counter = Counter()
    for name in args.scenarios.split(","):
        for hand in ("right", "left"):
            truth, segs = frames(name, hand, camera)
            print(f"\n{name}, a {hand} hand ({len(segs)} frames)", flush=True)
            if args.whole:
                for mode in ("auto", hand, other_hand(hand)):
                    print("  " + whole(camera, truth, segs, hand, mode), flush=True)
            if args.starts:
                found = Counter()
                for start in range(0, len(segs), args.starts):
                    pick = first_window(camera, segs, start, TrackerConfig().hand_window_frames)
                    found["tie" if pick is None else "in view" if pick == hand else "other"] += 1
                picks.update({(hand, k): v for k, v in found.items()})
                print(f"  first window from every {args.starts}th frame: {dict(found)}", flush=True)
    if picks:
        for hand in ("right", "left"):
            n = sum(v for (h, _), v in picks.items() if h == hand)
            if n:
                parts = ", ".join(f"{k} {picks[(hand, k)]}" for k in ("in view", "other", "tie"))
                print(f"\nfirst windows on a {hand} hand: {n} starts: {parts}")
    for folder in sorted(SHARED.glob("sr305-*")):
        rec = Recording(folder)
        segs = [segment_hand(rec.depth(i), rec.camera, SegmentConfig()) for i in range(len(rec))]
        tracker = Tracker(HandModel.default(), rec.camera, config=TrackerConfig(hand="auto"))
        results = list(tracker.track(segs))
        hands, statuses = Counter(r.hand for r in results), Counter(r.status.value for r in results)
        print(f"\n{folder.name} (right hand, {len(results)} frames): hands {dict(hands)}, "
              f"votes {tracker.hand_evidence.votes}, statuses {dict(statuses)}")  # fmt: skip


if __name__ == "__main__":
    main()
