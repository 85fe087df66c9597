"""Tracking speed: frames per second and milliseconds per stage (``handik bench track``).

Every configuration (method x target points ``k`` x resolution x backend) tracks the same
rendered frames of the ``benchmark`` scenario (sensor noise included) from the first frame's
true pose, through the whole per-frame pipeline (:meth:`handik.tracker.Tracker.track`):
segmentation of the depth image, IK, refinement and adaptation. The fast and the reference
backend run in the same process, one after the other, so their ratio is measured side by side.

- ``fps`` is ``1000 / median`` of the per-frame wall time after the warm-up frames (with two
  threads, the time between consecutive results: segmentation of the next frame overlaps the
  tracking of the current one).
- ``ms_per_stage`` holds the median milliseconds of the tracker's stages (``preprocess``,
  ``track``, ``refine``, ``adapt``) and, inside the IK, the mean per frame of
  ``correspondences``, ``normal_equations``, ``solve`` and ``energy``, from a second,
  instrumented pass over the same frames (its clock readings cost about 0.6 us each, so they
  are not taken during the timed pass).
"""

from __future__ import annotations

import gc
import itertools
import time
from dataclasses import asdict, dataclass, replace

import numba
import numpy as np

from handik.evaluate.metrics import joint_angle_error_deg
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.solve.lm import STAGES
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import scenario
from handik.tracker import BACKENDS, Tracker, TrackerConfig

METHOD_CONFIGS: dict[str, TrackerConfig] = {
    "full": TrackerConfig(method="full"),
    "pca": TrackerConfig(method="pca", n_components=6),
    "pca-refine": TrackerConfig(method="pca-refine", n_components=6),
    "adaptive": TrackerConfig(method="adaptive", n_components=3, n_correctives=3),
    "adaptive-soft": TrackerConfig(method="adaptive-soft", n_components=3, n_correctives=3),  # (the default)
}
TRACKER_STAGES = ("preprocess", "track", "refine", "adapt", "monitor", "recover")


@dataclass(frozen=True)
class TrackTiming:
    """Speed of one configuration; see the module docstring for the definitions."""

    method: str
    k: int
    resolution: str
    backend: str
    threads: int
    monitor: bool
    fps: float
    ms_per_frame: float
    ms_per_stage: dict
    frames: int
    joint_error_deg: float
    searched_frames: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


def benchmark_frames(camera: CameraIntrinsics, n_frames: int, model: HandModel | None = None, seed: int = 0):
    """``(truth (n, 26), depth frames)`` of the first ``n_frames`` of the ``benchmark``
    scenario (every frame, repeated if needed), rendered with the default sensor noise."""
    model = model or HandModel.default()
    truth = scenario("benchmark", model).theta
    truth = truth[np.arange(n_frames) % len(truth)]
    rng = np.random.default_rng(seed)
    noise = SensorNoise()
    return truth, [noise.apply(render_hand(model, pose, camera), camera, rng) for pose in truth]


def _run(config, backend, model, camera, truth, frames, warmup, threads, profile):
    tracker = Tracker(model, camera, config=config, initial_theta=truth[0], backend=backend)
    timings = np.zeros(len(STAGES))
    if profile:
        for solver in (tracker.solver, tracker.refiner, tracker.initialiser):
            solver.profile = timings
    stamps, results = [], []
    gc.collect()
    for result in tracker.track(frames, threads):
        stamps.append(time.perf_counter())
        results.append(result)
        if len(results) == warmup:
            timings[:] = 0.0
    return results, np.diff(stamps)[warmup:] * 1e3, timings / max(len(results) - warmup, 1) * 1e3


def bench_track(
    methods=("adaptive",),
    ks=(256, 512, 1024),
    resolutions=((320, 240), (640, 480)),
    backends=("fast", "reference"),
    n_frames: int = 300,
    reference_frames: int | None = None,
    warmup: int = 10,
    threads: int = 1,
    monitors=(True,),
    progress=None,
    working_width: int = 0,
) -> list[TrackTiming]:
    """Time the tracker for every combination; see the module docstring.

    ``n_frames`` frames are timed after ``warmup`` untimed ones (``reference_frames`` on the
    reference backend, default the same). ``threads``: 1 runs everything on one core (numba set
    to one thread too), 2 overlaps segmentation with tracking. ``monitors``: with the fit
    monitor on (True) and/or off (False), each in the same run. ``working_width``: the
    segmentation's (:class:`handik.preprocess.segment.SegmentConfig`). ``progress(label)`` is
    called before each configuration.
    """
    for method, k in itertools.product(methods, ks):  # every configuration checked before any is rendered or run
        replace(METHOD_CONFIGS[method], n_points=k, segment=replace(METHOD_CONFIGS[method].segment,
                                                                    working_width=working_width))  # fmt: skip
    model = HandModel.default()
    out = []
    previous = numba.get_num_threads()
    numba.set_num_threads(1)  # one core: the sequential run; two: Tracker.track's two threads
    try:
        for width, height in resolutions:
            camera = CameraIntrinsics.default(width, height)
            longest = max(n_frames, reference_frames or n_frames) + warmup + 1
            truth, frames = benchmark_frames(camera, longest, model)
            for method in methods:
                for k in ks:
                    for name, monitor in itertools.product(backends, monitors):
                        count = ((reference_frames or n_frames) if name == "reference" else n_frames) + warmup + 1
                        config = replace(METHOD_CONFIGS[method], n_points=k)
                        config = replace(config, segment=replace(config.segment, working_width=working_width))
                        if not monitor:
                            config = replace(config, monitor=None)
                        if progress is not None:
                            progress(f"{method} k={k} {width}x{height} {name} monitor {'on' if monitor else 'off'}")
                        timing = _time_one(config, BACKENDS[name], model, camera, truth[:count], frames[:count],
                                           warmup, threads)  # fmt: skip
                        out.append(replace(timing, method=method, resolution=f"{width}x{height}"))
    finally:
        numba.set_num_threads(previous)
    return out


def _time_one(config, backend, model, camera, truth, frames, warmup, threads) -> TrackTiming:
    """A timed pass and an instrumented pass of one configuration over the same frames."""
    results, ms, _ = _run(config, backend, model, camera, truth, frames, warmup, threads, False)
    _, _, inner = _run(config, backend, model, camera, truth, frames, warmup, threads, True)
    later = results[warmup:]
    stages = {
        name: float(np.median([r.timings_ms.get(key, 0.0) for r in later]))
        for name, key in zip(TRACKER_STAGES, ("segment", "track", "refine", "adapt", "monitor", "recover"), strict=True)
    }
    searched = sum(r.status != "ok" for r in later)
    stages.update(zip(STAGES, inner.tolist(), strict=True))
    error = float(np.mean(joint_angle_error_deg(np.array([r.theta for r in later]), truth[warmup:])))
    median = float(np.median(ms))
    stages = {name: float(v) for name, v in stages.items()}
    return TrackTiming(config.method, config.n_points, "", backend.name, threads, config.monitor is not None,
                       1e3 / median, median, stages, len(ms), error, searched)  # fmt: skip
