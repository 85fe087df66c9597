"""The held-object test on bare hands: how much of a hand without an object it cuts.

Run: ``python benchmarks/held_bare.py [--step 3] [--time]`` (prints; no asserts; a few
minutes). A held-out set of bare hands harder than the scenes' (none of it was used to build
:mod:`handik.preprocess.held`): hands with capsules 1.2-1.4 times as thick and a rounded palm
(a real palm is a dome, the model's a row of thin capsules), in cupped, curled and fist
postures (the grasp motions without their object), seen from the front, the sides and the
back, with forearms ending in mid-air at several lengths (their round end is no ball), some
with a body behind; then the real SR305 frames (``../shared/data``, where present). For each
frame the segmentation with ``SegmentConfig.held`` and without: the share of the mask without
it that is kept with it. ``--time``: the ratio of the segmentation's time with the test to
without on the 640x480 bare hands (interleaved, medians of the per-frame ratios).
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from handik.hand.kinematics import capsules
from handik.hand.model import HandModel
from handik.preprocess.held import HeldConfig
from handik.preprocess.segment import SegmentConfig, segment_hand
from handik.synthetic.scenarios import scenario
from handik.synthetic.scenes import HAND, _grasp_motion, _grasp_turn, arm, camera, capsule_objects, torso

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "depth"


def fat(model: HandModel, factor: float) -> HandModel:
    """The hand with every capsule ``factor`` times as thick."""
    return replace(model, segment_radii=model.segment_radii * factor)


def bare_hands(model: HandModel):
    """``(name, camera, hand model, theta (n, 26), objects(i, theta), palm pad radius m)``."""

    def stump(lengths, body=False):
        def objects(i, t):
            out = arm(t, lengths[i % len(lengths)])
            return out.plus(torso(0.03, 0.0, 0.85)) if body else out

        return objects

    grasp = _grasp_motion
    return [
        ("cup-turn-x1.3", "sr305-320", fat(model, 1.3), _grasp_turn(model, 21), stump([0.4]), 0.022),
        ("cup-front-x1.2", "d405-640", fat(model, 1.2), grasp(model, "front", 22), stump([0.12, 0.2]), 0.02),
        ("cup-ulnar-x1.4", "sr305-640", fat(model, 1.4), grasp(model, "ulnar", 23), stump([0.1, 0.3], True), 0.024),
        ("cup-radial-x1.3", "sr305-320", fat(model, 1.3), grasp(model, "radial", 24), stump([0.15]), 0.022),
        ("fists-x1.4", "sr305-640", fat(model, 1.4), scenario("occlusion", model, 25).theta[::2],
         stump([0.08, 0.14, 0.22]), 0.024),
        ("natural-x1.2", "d435-848", fat(model, 1.2), scenario("natural", model, 26).theta[::3],
         stump([0.1, 0.18, 0.3], True), 0.02),
        ("spread-x1.0", "sr305-320", model, scenario("spread", model, 27).theta, stump([0.06, 0.1, 0.16, 0.25]), 0.0),
        ("spread-x1.3", "d405-640", fat(model, 1.3), scenario("spread", model, 28).theta,
         stump([0.08, 0.12, 0.2], True), 0.022),
    ]  # fmt: skip


def render(cam, model: HandModel, theta, objects, pad_m: float, rng):
    """The frame of a bare hand, with a rounded palm: a capsule of ``pad_m`` (0: none) along
    the middle of the palm, labelled hand."""
    from handik.synthetic.scenes import render_scene

    if pad_m > 0:
        s, e, _ = capsules(model, theta)
        k = model.segment_names.index("palm_middle")
        objects = objects.plus(capsule_objects((s[k], e[k], pad_m), label=HAND))
    return render_scene(cam, model, theta, objects, rng)


def kept(depth, cam, config) -> tuple[float, float, int]:
    """The share of the mask without the held-object test kept with it, the share of it that
    the mask with the test adds (the forearm cut skipped: a limb's end taken for a ball), and
    the size of the mask without."""
    without = segment_hand(depth, cam, replace(config, held=None))
    with_held = segment_hand(depth, cam, config)
    n = int(without.mask.sum())
    if n == 0:
        return 1.0, 0.0, 0
    return float((with_held.mask & without.mask).sum()) / n, float((with_held.mask & ~without.mask).sum()) / n, n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--step", type=int, default=3, help="Every n-th frame.")
    parser.add_argument("--time", action="store_true", help="The cost ratio on the 640x480 bare hands.")
    args = parser.parse_args()
    model = HandModel.default()
    config = SegmentConfig(held=HeldConfig())
    worst, lost, frames, most, grown = 1.0, 0, 0, 0.0, 0
    print(f"{'set':<18}{'camera':>10}{'frames':>7}{'min kept':>9}{'> 5 % cut':>10}{'max added':>10}{'> 5 % added':>12}")
    ratios = []
    for name, cam_name, hand, theta, objects, pad in bare_hands(model):
        cam = camera(cam_name)
        rng = np.random.default_rng(7)
        shares, added = [], []
        for i in range(0, len(theta), args.step):
            frame = render(cam, hand, theta[i], objects(i, theta[i]), pad, rng)
            share, more, n = kept(frame.depth_m, cam, config)
            if n:
                shares.append(share)
                added.append(more)
            if args.time and cam.width == 640:
                t = []
                for cfg in (replace(config, held=None), config, replace(config, held=None), config):
                    t0 = time.perf_counter()
                    segment_hand(frame.depth_m, cam, cfg)
                    t.append(time.perf_counter() - t0)
                ratios.append((t[1] + t[3]) / (t[0] + t[2]))
        shares, added = np.array(shares), np.array(added)
        print(f"{name:<18}{cam.width}x{cam.height:<4}{len(shares):>7}{shares.min():>9.3f}{np.sum(shares < 0.95):>10}"
              f"{added.max():>10.3f}{np.sum(added > 0.05):>12}")  # fmt: skip
        worst, lost, frames = min(worst, shares.min()), lost + int(np.sum(shares < 0.95)), frames + len(shares)
        most, grown = max(most, added.max()), grown + int(np.sum(added > 0.05))
    print(f"\nbare hands: {frames} frames, min kept {worst:.3f}, {lost} lose more than 5 %; most added {most:.3f}, "
          f"{grown} add more than 5 %")  # fmt: skip
    if ratios:
        print(
            f"cost with / without the test, 640x480 bare hands: median {np.median(ratios):.3f} ({len(ratios)} frames)"
        )
    if DATA.is_dir():
        from handik.sensor.recording import Recording

        for name in ("sr305-open-hand", "sr305-spread-fingers"):
            rec = Recording(DATA / name)
            got = [kept(rec.depth(i), rec.camera, config) for i in range(len(rec))]
            bad = [(rec.depth_files[i].name, round(s, 3)) for i, (s, _, _) in enumerate(got) if s < 0.95]
            more = max(a for _, a, _ in got)
            print(f"{name}: {len(got)} frames, min kept {min(s for s, _, _ in got):.3f}, below 95 %: {bad}; "
                  f"most added {more:.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
