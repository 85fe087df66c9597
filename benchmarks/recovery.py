"""Recovery and hand size: the figures of ``docs/recovery.md``.

Run: ``python benchmarks/recovery.py [--initialise] [--reacquire [--methods adaptive,full]] [--scale]
[--quick]`` (all three without a flag; ``--quick``: fewer frames and cases).

- ``--initialise``: single frames fitted from scratch, every 20th frame of five scenarios:
  how often the pose is found (wrist within 15 mm, orientation within 15 degrees), the four
  principal-axis frames alone against the search of :func:`handik.solve.initialise.initialise`,
  and the search keeping the fit the fit monitor scores best (as the tracker does).
- ``--reacquire``: the hand leaves the view for 30 frames and comes back 6 cm away and turned
  by 33 degrees (:func:`handik.evaluate.recovery.leave_and_return`); frames after the return
  until the joint-angle error stays within max(1 degree, 10%) and the joint-position error
  within max(2 mm, 10%) of a run that saw the same motion without the gap, with re-acquisition
  on and off.
- ``--scale``: scenarios rendered with a hand 15% larger than the default: joint-angle error
  of the default-size case, of the large hand tracked with the default model, after
  calibrating the scale on the first 10 frames, and with the true (1.15) model from the start;
  the scale recovered from the default-size and from the large hand.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from handik.evaluate.experiments import prepare_synthetic
from handik.evaluate.metrics import joint_angle_error_deg, keypoint_errors_mm
from handik.evaluate.recovery import frames_to_reacquire, leave_and_return, track_prepared
from handik.geometry.rotations import angle_between
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.solve.initialise import AXES_ONLY, SearchConfig, initialise
from handik.synergy.pca import SynergyModel
from handik.synthetic.scenarios import scenario
from handik.tracker import Tracker, TrackerConfig

SCENARIOS = ("single-finger", "spread", "thumb-touch", "natural", "occlusion")
GAP = 30


def rotation_error_deg(theta: np.ndarray, truth: np.ndarray) -> float:
    return float(np.degrees(angle_between(theta[3:6], truth[3:6])))


def bench_initialise(model, camera, quick: bool) -> None:
    print("\n## Fits from scratch (256 points; starting postures: database mean, flat, posture 30 frames earlier)")
    print(f"{'scenario':14s} {'starts':>12s} {'pose found':>11s} {'joint error (deg)':>18s} {'ms':>6s}")
    mean = SynergyModel.default().mean_
    tracker = Tracker(model, camera, config=TrackerConfig(method="full"))
    plain = Tracker(model, camera, config=TrackerConfig(method="full", search=AXES_ONLY)).initialiser
    for name in SCENARIOS[:2] if quick else SCENARIOS:
        truth = scenario(name, model).theta
        frames = list(range(30, len(truth), 40 if quick else 20))
        prepared = prepare_synthetic(truth[frames], model, camera, n_points=256)
        searches = (
            ("axes only", AXES_ONLY, False),
            ("axes + view", replace(AXES_ONLY, view_cos=SearchConfig().view_cos), False),
            ("search", SearchConfig(), False),
            ("+ monitor", SearchConfig(), True),  # the fit kept by the fit monitor's score (the tracker's)
        )
        for label, search, scored in searches:
            found, errors, seconds = 0, [], 0.0
            for j, i in enumerate(frames):
                postures = np.array([mean, np.zeros(20), truth[i - 30, 6:]])
                t0 = time.perf_counter()
                solver = tracker.initialiser if search.view_cos is not None else plain
                seg = prepared.segmentations[j]
                score = (lambda t, s=seg: tracker.monitor.check(model, t, s.depth_m, s.mask).score) if scored else None
                fit = initialise(solver, prepared.points[j], postures, search=search, score=score).fit
                seconds += time.perf_counter() - t0
                position_m = np.linalg.norm(fit.theta[:3] - truth[i, :3])
                found += int(position_m < 0.015 and rotation_error_deg(fit.theta, truth[i]) < 15.0)
                errors.append(float(joint_angle_error_deg(fit.theta, truth[i])))
            n = len(frames)
            print(f"{name:14s} {label:>12s} {found:>5d} of {n:<3d} {np.mean(errors):>18.1f} {seconds / n * 1e3:>6.0f}")


def bench_reacquire(model, camera, quick: bool, methods=("adaptive", "full")) -> None:
    print(f"\n## Leaving the view for {GAP} frames and coming back elsewhere (256 points)")
    print("frames to re-acquire: until the joint-angle error stays within max(1 deg, 10%) and the joint-position")
    print("error within max(2 mm, 10%) of the run without the gap (-: not within the 40 frames after the return);")
    print("errors: mean joint-angle (deg) / joint-position (mm) error of frames 5-39 after the return")
    print(
        f"{'scenario':14s} {'leaves':>6s} {'method':>9s} {'no gap':>12s} | {'re-acquisition off':>24s} | "
        f"{'re-acquisition on':>24s} | statuses at the return"
    )
    methods = methods if not quick else methods[:1]
    within, cases = 0, 0
    for name in SCENARIOS[:2] if quick else SCENARIOS:
        for leave in (40, 100):
            base = scenario(name, model).theta[: leave + GAP + 40]
            truth, visible = leave_and_return(base, leave, GAP)
            prepared = prepare_synthetic(truth, model, camera, n_points=256)
            back = leave + GAP
            for method in methods:
                config = TrackerConfig(method=method)
                runs = {}
                for label, cfg, seen in (
                    ("no gap", config, None),
                    ("off", replace(config, reacquire=False, monitor=None), visible),
                    ("on", config, visible),
                ):
                    results = track_prepared(Tracker(model, camera, config=cfg, initial_theta=truth[0]), prepared, seen)
                    theta = np.array([r.theta for r in results])
                    angle = joint_angle_error_deg(theta, truth)
                    position = keypoint_errors_mm(model, theta, truth).mean(axis=-1)
                    runs[label] = (angle, position, results)
                ref_angle, ref_position, _ = runs["no gap"]
                cells = []
                for label in ("off", "on"):
                    angle, position, results = runs[label]
                    counts = (
                        frames_to_reacquire(angle, ref_angle, back, 1.0),
                        frames_to_reacquire(position, ref_position, back, 2.0),
                    )
                    k = None if None in counts else max(counts)
                    if label == "on":
                        within, cases = within + (k is not None and k <= 5), cases + 1
                    after = f"{angle[back + 5 :].mean():.1f} / {position[back + 5 :].mean():.0f}"
                    cells.append(f"{'-' if k is None else k:>3} frames, {after:>11s}")
                statuses = [r.status for r in runs["on"][2]]
                gap_ok = set(statuses[leave:back]) == {"no-hand"}
                after = "ok" if set(statuses[back + 1 :]) == {"ok"} else ",".join(sorted(set(statuses[back + 1 :])))
                no_gap = f"{ref_angle[back + 5 :].mean():.1f} / {ref_position[back + 5 :].mean():.0f}"
                print(
                    f"{name:14s} {leave:>6d} {method:>9s} {no_gap:>12s} | {cells[0]:>24s} | {cells[1]:>24s} | "
                    f"gap {'no-hand' if gap_ok else '??'}, {statuses[back]}, then {after}",
                    flush=True,
                )
    print(f"re-acquired within 5 frames (re-acquisition and the fit monitor on): {within} of {cases} cases")


def bench_scale(model, camera, quick: bool) -> None:
    print("\n## Hand 15% larger than the default (256 points; calibration on the first 10 frames)")
    print("joint-angle error (deg) over all frames (the first 10 are reported as tracked with the default model)")
    print("and, in brackets, over the frames after them; 'true': tracked with the 1.15 model from the start")
    print(
        f"{'scenario':22s} {'method':>9s} {'1.0':>13s} {'1.15':>13s} {'1.15 calib':>13s} {'1.15 true':>13s} "
        f"{'within 10%':>10s} {'scale (1.0, 1.15 data)':>23s} {'ms':>5s}"
    )
    cases = [("single-finger", 1, False), ("thumb-touch", 1, False), ("natural", 1, False), ("benchmark", 2, False)]
    cases += [("benchmark", 2, True)]
    for name, step, reinitialise in cases[:1] if quick else cases:
        truth = scenario(name, model).theta[::step]
        prepared = {s: prepare_synthetic(truth, model.with_scale(s), camera, n_points=256) for s in (1.0, 1.15)}
        label = name + (f" /{step}" if step > 1 else "") + (" reinit" if reinitialise else "")
        for method in ("full", "adaptive") if not quick else ("full",):
            errors, scales, ms = {}, [], []
            for key, s, options in (
                ("1.0", 1.0, {}),
                ("1.0 calib", 1.0, {"calibrate_frames": 10}),
                ("1.15", 1.15, {}),
                ("1.15 calib", 1.15, {"calibrate_frames": 10}),
                ("1.15 true", 1.15, {"hand_scale": 1.15}),
            ):
                config = TrackerConfig(method=method, reinitialise=reinitialise, **options)
                tracker = Tracker(model, camera, config=config, initial_theta=truth[0])
                results = track_prepared(tracker, prepared[s])
                errors[key] = joint_angle_error_deg(np.array([r.theta for r in results]), truth)
                if tracker.calibration is not None:
                    scales.append(tracker.calibration.scale)
                    ms.append(results[9].timings_ms["calibrate"])
            within = errors["1.15 calib"][10:].mean() <= 1.1 * errors["1.0"][10:].mean()
            shown = ("1.0", "1.15", "1.15 calib", "1.15 true")
            cells = " ".join(f"{errors[k].mean():>5.2f} ({errors[k][10:].mean():>5.2f})" for k in shown)
            print(
                f"{label:22s} {method:>9s} {cells} {'yes' if within else 'no':>10s} "
                f"{scales[0]:>14.3f}, {scales[1]:.3f} {np.mean(ms):>5.0f}",
                flush=True,
            )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--initialise", action="store_true")
    parser.add_argument("--reacquire", action="store_true")
    parser.add_argument("--scale", action="store_true")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--methods", default="adaptive,full", help="--reacquire: the methods, comma-separated.")
    args = parser.parse_args()
    every = not (args.initialise or args.reacquire or args.scale)
    model, camera = HandModel.default(), CameraIntrinsics.default()
    if every or args.initialise:
        bench_initialise(model, camera, args.quick)
    if every or args.reacquire:
        bench_reacquire(model, camera, args.quick, tuple(args.methods.split(",")))
    if every or args.scale:
        bench_scale(model, camera, args.quick)


if __name__ == "__main__":
    main()
