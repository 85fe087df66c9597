"""Warm-up: load (or compile) every numba kernel the tracker uses before a live stream starts.

numba compiles a kernel on its first call and caches the machine code on disk (``cache=True``),
so only the first run after installing handik compiles (about half a minute on 2 cores); later
runs load the cache. Loading still takes a few hundred milliseconds spread over the first
frames (the first fit from scratch, the first adaptive update), which would drop a live
camera's frames; :func:`warm_up` spends that time before the camera is opened.
"""

from __future__ import annotations

import time
from dataclasses import replace

from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import render_hand
from handik.tracker import FAST, METHODS, Backend, Tracker, TrackerConfig


def warm_up(
    model: HandModel | None = None,
    camera: CameraIntrinsics | None = None,
    config: TrackerConfig | None = None,
    backend: Backend = FAST,
) -> float:
    """Track three rendered frames with every method, from scratch (so the automatic
    initialisation, the IK, the refinement and the adaptive update all run once); returns the
    seconds it took. The kernels do not depend on the image size or the number of points."""
    t0 = time.perf_counter()
    model = model or HandModel.default()
    camera = camera or CameraIntrinsics.default()
    base = config or TrackerConfig()
    poses = [model.zero_pose(0.45)]
    poses.append(poses[0].copy())
    poses[1][8] += 0.3  # a little thumb flexion, so the adaptive model has a residual to learn from
    frames = [render_hand(model, pose, camera).depth_m for pose in (poses[0], poses[1], poses[0])]
    for method in METHODS:
        tracker = Tracker(model, camera, config=replace(base, method=method, n_points=64, buffer_size=2),
                          backend=backend)  # fmt: skip
        for _ in tracker.track(frames):
            pass
    return time.perf_counter() - t0
