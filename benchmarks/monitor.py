"""Calibrate the fit monitor on scenes with ground truth, and check it on scenes held out.

Run: ``python benchmarks/monitor.py [--step 12] [--scales 0.95,1,1.05] [--edge 1] [--seen 1]`` (prints; no
asserts; about a minute per scale at step 12). Fits of every ``step``-th frame of the
calibration scenes (:func:`handik.evaluate.monitor.monitor_examples`: from the truth, from
perturbed starts, by the from-scratch search) are judged at a range of free-space thresholds;
the smallest threshold whose false alarms stay within ``--max-false`` on the calibration scenes
is chosen and then measured on the held-out scenes. Each scene is rendered with hands of the
``--scales`` given and fitted with the default hand: a user's hand is never exactly the model.

The depth the model may reach into a held object (``MonitorConfig.max_inside_m``) is calibrated
the same way on ``--held-calibration``, the grasp scenes (the calibration scenes hold nothing,
and the held-out ones are not looked at before it is chosen): the smallest of
:data:`INSIDE` that adds at most ``--max-false`` false alarms there to those of the free space
chosen before (the grasp scenes' edge-on views have more of them than the calibration scenes).

"wrong": the fit's worst keypoint is more than 30 mm off the truth; "right": within 10 mm.
Precision depends on the mix of fits (here the perturbations make most of them wrong).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from handik.evaluate.monitor import RIGHT_MM, WRONG_MM, MonitorExamples, flag_rates, monitor_examples
from handik.hand.model import HandModel
from handik.synthetic.scenes import scene
from handik.tracker.monitor import MonitorConfig

CALIBRATION = "scene-body,scene-arm-left,scene-curled,scene-jumps,scene-table,scene-close"
HELD_OUT = "scene-arm-bottom,scene-arm-top,scene-arm-right,scene-specks,scene-partial,scene-cylinder,scene-mug"
HELD_CALIBRATION = "grasp-cylinder,grasp-mug,grasp-sphere"
INSIDE = (0.005, 0.0075, 0.01, 0.015, 0.02, 0.03)
THRESHOLDS = (0.01, 0.015, 0.02, 0.025, 0.03, 0.04, 0.06, 0.08, 0.1, 0.12, 0.15, 0.2)


def examples(names: str, scales: list[float], step: int, config: MonitorConfig, search: bool) -> MonitorExamples:
    model = HandModel.default()
    out = MonitorExamples.empty()
    for name in names.split(","):
        for s in scales:
            out.extend(monitor_examples(scene(name, model.with_scale(s)), model.with_scale(s), step=step,
                                        search=search, fit_model=model, config=config))  # fmt: skip
    return out


def table(title: str, ex: MonitorExamples, thresholds, max_unexplained: float, max_inside: float = 0.0) -> list:
    worst, free, unexplained = ex.arrays()
    inside = np.array(ex.inside_m)
    print(f"\n{title}: {len(worst)} fits, {(worst > WRONG_MM).sum()} wrong (> {WRONG_MM:.0f} mm), "
          f"{(worst <= RIGHT_MM).sum()} right (<= {RIGHT_MM:.0f} mm)")  # fmt: skip
    print(f"{'free space >':>14}{'recall':>9}{'false alarms':>14}{'precision':>11}")
    rows = []
    for t in thresholds:
        r = flag_rates(worst, free, unexplained, t, max_unexplained, inside, max_inside)
        rows.append((t, r))
        print(f"{t:>14.3f}{r.recall:>9.1%}{r.false_alarms:>14.1%}{r.precision:>11.1%}")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calibration", default=CALIBRATION)
    parser.add_argument("--held-out", default=HELD_OUT)
    parser.add_argument("--held-calibration", default=HELD_CALIBRATION,
                        help="Held-object scenes for the inside threshold ('': not judged).")  # fmt: skip
    parser.add_argument("--step", type=int, default=12)
    parser.add_argument("--scales", default="0.95,1,1.05", help="Scales of the rendered hands.")
    parser.add_argument("--edge", type=int, default=MonitorConfig().edge_cells)
    parser.add_argument("--max-unexplained", type=float, default=MonitorConfig().max_unexplained)
    parser.add_argument("--max-false", type=float, default=0.02, help="False alarms allowed in calibration.")
    parser.add_argument("--no-search", action="store_true", help="Leave out the from-scratch search's fits.")
    parser.add_argument("--not-behind", action="store_true", help="Do not count the model behind the hand's surface.")
    parser.add_argument("--seen", type=int, default=MonitorConfig().seen_cells,
                        help="MonitorConfig.seen_cells (0: each cell by its own pixel).")  # fmt: skip
    args = parser.parse_args()
    scales = [float(s) for s in args.scales.split(",")]
    config = MonitorConfig(edge_cells=args.edge, max_unexplained=args.max_unexplained, behind_hand=not args.not_behind,
                           seen_cells=args.seen)  # fmt: skip
    t0 = time.perf_counter()
    calibration = examples(args.calibration, scales, args.step, config, not args.no_search)
    rows = table(f"calibration ({args.calibration})", calibration, THRESHOLDS, args.max_unexplained)
    chosen = next((t for t, r in rows if r.false_alarms <= args.max_false), THRESHOLDS[-1])
    max_inside = 0.0
    if args.held_calibration:
        grasps = examples(args.held_calibration, scales, args.step, config, not args.no_search)
        worst, free, unexplained = grasps.arrays()
        print(f"\nheld-object calibration ({args.held_calibration}), free space > {chosen:.3f}: {len(worst)} fits")
        print(f"{'inside >':>14}{'recall':>9}{'false alarms':>14}{'precision':>11}")
        base = flag_rates(worst, free, unexplained, chosen, args.max_unexplained).false_alarms
        for t in (0.0, *INSIDE):
            r = flag_rates(worst, free, unexplained, chosen, args.max_unexplained, grasps.inside_m, t)
            label = f"{t * 1e3:.1f} mm" if t else "off"
            print(f"{label:>14}{r.recall:>9.1%}{r.false_alarms:>14.1%}{r.precision:>11.1%}")
            if t > 0 and not max_inside and r.false_alarms <= base + args.max_false:
                max_inside = t
    held = examples(args.held_out, scales, args.step, config, not args.no_search)
    table(f"held out ({args.held_out})", held, THRESHOLDS, args.max_unexplained, max_inside)
    worst, free, unexplained = held.arrays()
    inside = np.array(held.inside_m)
    without = flag_rates(worst, free, unexplained, chosen, args.max_unexplained)
    r = flag_rates(worst, free, unexplained, chosen, args.max_unexplained, inside, max_inside)
    print(f"\nchosen on calibration: free space > {chosen:.3f} (edge {args.edge} cells, unexplained > "
          f"{args.max_unexplained:.2f}), inside a held object > {max_inside * 1e3:.1f} mm (0: not judged); held "
          f"out: recall {r.recall:.1%} of {r.n_wrong} wrong fits, false alarms {r.false_alarms:.1%} of {r.n_right} "
          f"right fits, precision {r.precision:.1%} (without the held object: recall {without.recall:.1%}, false "
          f"alarms {without.false_alarms:.1%})")  # fmt: skip
    view = np.array(held.worst_in_view)
    seen, unseen = (flag_rates(worst[k], free[k], unexplained[k], chosen, args.max_unexplained, inside[k], max_inside)
                    for k in (view, ~view))  # fmt: skip
    print(f"held out, by where the worst keypoint truly is: in the image, recall {seen.recall:.1%} of {seen.n_wrong} "
          f"wrong fits; outside it, {unseen.recall:.1%} of {unseen.n_wrong}")  # fmt: skip
    scene_names = np.array(held.scene)
    print("held out by scene (wrong / flagged of the wrong, right / flagged of the right):")
    for name in args.held_out.split(","):
        k = scene_names == name
        s = flag_rates(worst[k], free[k], unexplained[k], chosen, args.max_unexplained, inside[k], max_inside)
        print(f"  {name:>16}: {s.n_wrong:4d} wrong, recall {s.recall:6.1%};  {s.n_right:4d} right, "
              f"false alarms {s.false_alarms:5.1%}")  # fmt: skip
    how = np.array(held.how)
    flagged = (free > chosen) | (unexplained > args.max_unexplained)
    if max_inside:
        flagged |= inside > max_inside
    print("held out by kind of fit (wrong / flagged of the wrong, right / flagged of the right):")
    for kind in sorted(set(held.how)):
        k = how == kind
        w, g = k & (worst > WRONG_MM), k & (worst <= RIGHT_MM)
        print(f"  {kind:>7}: {w.sum():4d} / {(flagged & w).sum():4d}   {g.sum():4d} / {(flagged & g).sum():4d}")
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
