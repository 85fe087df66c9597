"""Which tracked keypoints lie in free space on a recording, and why.

Run: ``python benchmarks/free_space_keypoints.py RECORDING [--method full] [--hand-model H.json]
[--set FIELD=VALUE ...] [--all]`` (prints; no asserts; ``--set``: any other numeric
:class:`~handik.tracker.TrackerConfig` setting, e.g. ``free_space_weight=0.3``). The recording
is tracked as ``tests/test_real_frames.py`` does (the fit monitor on); each keypoint is judged by
:func:`handik.tracker.monitor.inconsistent_keypoints` (nothing measured within 3 px, or only
surfaces more than 20 mm behind it). For every inconsistent keypoint one line: the frame, the
keypoint, the reason (``nothing`` measured within 3 px, or the surface ``behind`` by how much),
and how far it lies outside the measured hand: the image distance (px) from its projection to
the nearest pixel of the frame's hand mask, and the same in millimetres at the keypoint's depth.
Then the totals per keypoint and per digit.
"""

from __future__ import annotations

import argparse
from collections import Counter
from pathlib import Path

import numpy as np

from handik.hand.keypoints import keypoints
from handik.hand.layout import KEYPOINT_NAMES
from handik.hand.model import HandModel
from handik.preprocess.morphology import distance_transform
from handik.sensor.recording import Recording
from handik.tracker import Tracker, TrackerConfig
from handik.tracker.monitor import inconsistent_keypoints


def explain(points: np.ndarray, depth_m: np.ndarray, mask: np.ndarray, camera, radius_px: int = 3) -> list[dict]:
    """One row per keypoint of ``points`` (21, 3) (camera frame, m): ``inconsistent``, the
    ``reason`` (``nothing`` / ``behind`` / ``""``), ``behind_mm`` (the nearest measured surface
    within ``radius_px`` behind the keypoint, mm; nan where none), ``outside_px`` and
    ``outside_mm``: the distance from the projection to the hand mask (H, W) bool (0 inside)."""
    bad = inconsistent_keypoints(points, depth_m, camera)
    outside = distance_transform(~mask) if mask.any() else np.full(mask.shape, np.inf)
    uv = camera.project(points)
    H, W = depth_m.shape
    rows = []
    for k, ((u, v), z) in enumerate(zip(uv, points[:, 2], strict=True)):
        u, v = round(float(u)), round(float(v))
        row = {"keypoint": KEYPOINT_NAMES[k], "inconsistent": bool(bad[k]), "reason": "", "behind_mm": np.nan,
               "outside_px": np.nan, "outside_mm": np.nan}  # fmt: skip
        if 0 <= u < W and 0 <= v < H:
            window = depth_m[max(v - radius_px, 0) : v + radius_px + 1, max(u - radius_px, 0) : u + radius_px + 1]
            seen = window[window > 0]
            if len(seen):
                row["behind_mm"] = 1e3 * (seen.min() - z)
            row["outside_px"] = float(outside[v, u])
            row["outside_mm"] = 1e3 * row["outside_px"] * z / camera.fx
        if bad[k]:
            row["reason"] = "nothing" if np.isnan(row["behind_mm"]) else "behind"
        rows.append(row)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", type=Path)
    parser.add_argument("--method", default="full")
    parser.add_argument("--hand-model", type=Path)
    parser.add_argument("--silhouette-weight", type=float)
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="Another TrackerConfig setting (a number), e.g. free_space_weight=0.3; repeatable.",
    )
    parser.add_argument("--all", action="store_true", help="Print every keypoint, not only the inconsistent ones.")
    args = parser.parse_args()
    model = HandModel.load_json(args.hand_model) if args.hand_model else HandModel.default()
    rec = Recording(args.recording)
    extra = {} if args.silhouette_weight is None else {"silhouette_weight": args.silhouette_weight}
    for item in args.set:
        key, _, value = item.partition("=")
        extra[key] = float(value)
    tracker = Tracker(model, rec.camera, config=TrackerConfig(method=args.method, **extra))
    per_keypoint, per_reason, n, n_bad = Counter(), Counter(), 0, 0
    print(f"{'frame':>5} {'status':<8} {'keypoint':<14} {'reason':<8} {'behind mm':>9} {'outside px':>10} {'mm':>6}")
    for frame, result in enumerate(tracker.track(rec.depth(i) for i in range(len(rec)))):
        depth = rec.depth(frame)
        seg, _ = tracker.preprocess(depth)  # the mask, segmented again without the tracker's hint
        rows = explain(keypoints(model, result.theta), depth, seg.mask, rec.camera)
        for row in rows:
            n += 1
            if row["inconsistent"]:
                n_bad += 1
                per_keypoint[row["keypoint"]] += 1
                per_reason[row["reason"]] += 1
            if row["inconsistent"] or args.all:
                print(f"{frame:>5} {result.status.value:<8} {row['keypoint']:<14} {row['reason']:<8} "
                      f"{row['behind_mm']:>9.1f} {row['outside_px']:>10.1f} {row['outside_mm']:>6.1f}")  # fmt: skip
    print(f"\n{args.recording.name}: {n_bad} of {n} keypoints inconsistent,"
          f" {1 - n_bad / n:.1%} consistent; by reason: {dict(per_reason)}")  # fmt: skip
    digits = Counter()
    for name, count in per_keypoint.items():
        digits[name.split("_")[0]] += count
    print("by keypoint:", dict(per_keypoint.most_common()))
    print("by digit:", dict(digits.most_common()))


if __name__ == "__main__":
    main()
