"""Tracking speed on the real-like scenes: the arm entering from a border, a body behind, a
table, an object in the hand (``handik bench track`` renders the hand alone).

Run: ``python benchmarks/scene_speed.py [--scenes scene-arm-bottom,...] [--frames 200]``
(prints; no asserts; about half a minute per scene on 2 cores). Each scene of
:mod:`handik.synthetic.scenes` is rendered with its own camera and sensor noise (the frames
held in memory: no file is read) and tracked by ``Tracker.track`` with the default method and
monitor, on one thread and on two (the segmentation of the next frame in a worker process).
Per scene and thread count: frames per second (``1000 /`` the median time between results,
after 10 warm-up frames), the median segmentation time, the mean time of the tracker's own
stages (IK, monitor, the handedness check, and the search where it ran: what a median hides),
the share of frames the search ran on (a doubtful fit is searched too, and stays ``ok`` where
the search finds nothing better), and the mean joint-angle error against the truth (degrees).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from handik.evaluate.metrics import joint_angle_error_deg
from handik.hand.model import HandModel
from handik.synthetic.scenes import scene
from handik.tracker import Tracker, TrackerConfig
from handik.tracker.result import Status

SCENES = "scene-arm-bottom,scene-body,scene-table,scene-close,grasp-mug"
WARMUP = 10
SEARCHED = (Status.REINITIALISED, Status.SUSPECT, Status.INITIALISED, Status.LOST)


def time_scene(sc, model: HandModel, frames: list, threads: int) -> dict:
    """One tracked run of ``frames`` (depth images of the scene ``sc``): its figures."""
    tracker = Tracker(model, sc.camera, config=TrackerConfig())
    stamps, results = [], []
    for result in tracker.track(frames, threads=threads):
        stamps.append(time.perf_counter())
        results.append(result)
    gaps = np.diff(stamps)[WARMUP:] * 1e3
    segment = [r.timings_ms.get("segment", 0.0) for r in results[WARMUP:]]
    own = [sum(v for k, v in r.timings_ms.items() if k != "segment") for r in results[WARMUP:]]
    searched = [r.status in SEARCHED or r.timings_ms.get("recover", 0.0) > 1.0 for r in results[WARMUP:]]
    has = np.array([r.has_hand for r in results])
    theta = np.array([r.theta for r in results])
    error = joint_angle_error_deg(theta[has], np.asarray(sc.theta)[: len(results)][has])
    return {"fps": 1e3 / float(np.median(gaps)), "segment_ms": float(np.median(segment)),
            "tracker_ms": float(np.mean(own)), "searched": float(np.mean(searched)),
            "joint_deg": float(np.mean(error))}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default=SCENES)
    parser.add_argument("--frames", type=int, default=200, help="At most this many frames of each scene.")
    args = parser.parse_args()
    model = HandModel.default()
    print(f"{'scene':<18}{'camera':>10}{'threads':>8}{'fps':>7}{'segment ms':>12}{'tracker ms':>12}"
          f"{'searched':>10}{'joint':>8}")  # fmt: skip
    for name in args.scenes.split(","):
        sc = scene(name, model)
        frames = [frame.depth_m for _, frame in zip(range(args.frames), sc.render(model, seed=0), strict=False)]
        for threads in (1, 2):
            r = time_scene(sc, model, frames, threads)
            cam = f"{sc.camera.width}x{sc.camera.height}"
            print(f"{name:<18}{cam:>10}{threads:>8}{r['fps']:>7.1f}{r['segment_ms']:>12.1f}{r['tracker_ms']:>12.1f}"
                  f"{r['searched']:>10.1%}{r['joint_deg']:>8.2f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
