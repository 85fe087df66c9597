"""The held-object test while tracking: how often the tracker looks, and what it gains.

Run: ``python benchmarks/held_tracked.py [--scenes grasp-cylinder,...]`` (prints; no asserts;
about 15 minutes for the default scenes on 2 cores). Each scene of
:mod:`handik.synthetic.scenes` is rendered with sensor noise and tracked by ``Tracker.track``
(the default method and monitor, one thread), once without the held-object test
(``SegmentConfig.held`` None, ``handik track --no-held``) and once as shipped: the test runs
where the tracker's fit of two frames before did not explain the hand or an object was held
then. Per scene: the frames whose segmentation, scored as in ``benchmarks/segmentation.py``,
is the hand; the frames the test ran on; the median segmentation time; the mean joint-angle
error (degrees, the frames with a hand) against the scene's truth.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from handik.evaluate.metrics import joint_angle_error_deg
from handik.evaluate.segmentation import hand_rate, score
from handik.hand.model import HandModel
from handik.synthetic.scenes import scene
from handik.tracker import Tracker, TrackerConfig

SCENES = ("grasp-cylinder,grasp-mug,grasp-sphere,scene-cylinder,scene-mug,scene-curled,scene-jumps,"
          "scene-arm-bottom")  # fmt: skip


def track_scene(sc, model: HandModel, held: bool):
    """``(segmentation scores, frames looked at, segmentation ms (n,), joint errors (n,) deg)``
    of one tracked run of the scene ``sc``."""
    config = TrackerConfig()
    if not held:
        config = replace(config, segment=replace(config.segment, held=None))
    tracker = Tracker(model, sc.camera, config=config)
    frames = list(sc.render(model, seed=0))
    segmentations, looked = [], []
    preprocess = tracker.preprocess

    def recording(depth_m, colour=None, mask=None, hand_hint=None, look_for_held=True):
        looked.append(look_for_held and held)
        out = preprocess(depth_m, colour, mask, hand_hint, look_for_held)
        segmentations.append(out)
        return out

    tracker.preprocess = recording  # (the tracker's own loop, each frame's segmentation seen)
    results = list(tracker.track([f.depth_m for f in frames], threads=1))
    scores = [score(seg, frame, sc.camera) for (seg, _), frame in zip(segmentations, frames, strict=True)]
    ms = np.array([t for _, t in segmentations])
    has = np.array([r.has_hand for r in results])
    theta = np.array([r.theta for r in results])
    errors = joint_angle_error_deg(theta[has], np.asarray(sc.theta)[has])
    return scores, int(np.sum(looked)), ms, errors


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=SCENES)
    args = parser.parse_args()
    model = HandModel.default()
    print(f"{'scene':<18}{'frames':>7}{'hand, no-held':>15}{'hand':>8}{'looked':>8}{'seg ms':>8}{'seg ms, no-held':>17}"
          f"{'joint, no-held':>16}{'joint':>8}")  # fmt: skip
    for name in args.scenes.split(","):
        sc = scene(name, model)
        off_scores, _, off_ms, off_err = track_scene(sc, model, held=False)
        scores, looked, ms, err = track_scene(sc, model, held=True)
        print(f"{name:<18}{len(scores):>7}{hand_rate(off_scores):>15.1%}{hand_rate(scores):>8.1%}{looked:>8}"
              f"{np.median(ms):>8.1f}{np.median(off_ms):>17.1f}{np.mean(off_err):>16.2f}{np.mean(err):>8.2f}",
              flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
