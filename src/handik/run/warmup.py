"""Warm-up: load (or compile) every numba kernel the tracker uses before a live stream starts.

numba compiles a kernel on its first call and caches the machine code on disk (``cache=True``),
so only the first run after installing handik compiles (about half a minute on 2 cores); later
runs load the cache. Loading still takes a few hundred milliseconds spread over the first
frames (the first fit from scratch, the first adaptive update), which would drop a live
camera's frames; :func:`warm_up` spends that time before the camera is opened.

:func:`compile_kernels` is what the commands call first: where the kernels are not compiled yet
(:func:`kernels_need_compiling`), it says so ("compiling kernels, first run only") and compiles
them all by a warm-up, so that compilation is a step of its own, out of every progress bar's
ETA and every fps figure; otherwise it does nothing.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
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


def kernels_need_compiling() -> bool:
    """Whether numba would compile handik's IK loop rather than load it from its cache.

    The compiled loop (:data:`handik.solve.lm.COMPILED`, one kernel with every stage compiled
    in) is most of the compile time, tens of seconds; the other kernels compile in a few. It
    has an index file in numba's cache once compiled, valid while ``lm.py`` is unchanged: True
    where it is missing (a fresh install) or stale (a source edited).
    Only kernels called from Python have an index (one compiled into another never does, and one
    whose source changed keeps its stale index until it is called again), so the others say
    nothing reliable. False where numba's cache cannot be read (nothing to say)."""
    from handik.solve import lm

    try:
        index = lm.COMPILED.solve._cache._cache_file  # numba's own cache of the kernel (cache=True)
        if not os.path.exists(index._index_path) or not index._load_index():
            return True
    except Exception:  # another numba version's layout: say nothing
        return False
    return False


def compile_kernels(say: Callable[[str], None], model: HandModel | None = None,
                    camera: CameraIntrinsics | None = None) -> float | None:  # fmt: skip
    """Compile handik's kernels now where they are not yet (:func:`kernels_need_compiling`),
    saying so through ``say`` before and after; returns the seconds it took, None where
    nothing needed compiling."""
    if not kernels_need_compiling():
        return None
    say("compiling kernels, first run only (about a minute on 2 cores; later runs load them) ...")
    seconds = warm_up(model, camera)
    say(f"compiled the kernels in {seconds:.0f} s")
    return seconds
