"""The paper's experiments (section 6): track synthetic sequences with every method and compare.

Frames are rendered and segmented once; every method then tracks the same target points from
the same first-frame pose (the ground truth of frame 0, as in the paper's synthetic runs), so
the methods differ only in their optimisation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from handik.evaluate.metrics import ErrorSummary, joint_angle_error_deg, summarise
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.render import SensorNoise, render_hand
from handik.sensor.segment import SegmentConfig, segment_hand
from handik.tracker import FrameResult, Tracker, TrackerConfig

# The paper's comparison (section 6.1 and 6.2): label -> tracker settings.
PAPER_METHODS: dict[str, TrackerConfig] = {
    "full": TrackerConfig(method="full"),
    "pca-6": TrackerConfig(method="pca", n_components=6),
    "pca-refine": TrackerConfig(method="pca-refine", n_components=6),
    "adaptive-3+3": TrackerConfig(method="adaptive", n_components=3, n_correctives=3),
    "adaptive-3+6": TrackerConfig(method="adaptive", n_components=3, n_correctives=6),
}


@dataclass
class PreparedFrames:
    """Target points per frame of a sequence, with what produced them."""

    truth: np.ndarray  # (n, 26)
    points: list  # of (k, 3)
    normals: list  # of (k, 3)
    depth: list  # of (H, W) metric depth (kept for figures)
    camera: CameraIntrinsics
    status: list  # segmentation status per frame


def prepare_synthetic(
    truth: np.ndarray,
    model: HandModel,
    camera: CameraIntrinsics,
    noise: SensorNoise | None = None,
    n_points: int = 256,
    seed: int = 0,
) -> PreparedFrames:
    """Render ``truth`` (n, 26) with sensor noise and segment every frame."""
    noise = SensorNoise() if noise is None else noise
    rng = np.random.default_rng(seed)
    config = SegmentConfig(n_points=n_points, seed=seed)
    out = PreparedFrames(np.asarray(truth), [], [], [], camera, [])
    for pose in out.truth:
        depth = noise.apply(render_hand(model, pose, camera), camera, rng)
        seg = segment_hand(depth, camera, config)
        out.points.append(seg.points)
        out.normals.append(seg.normals)
        out.depth.append(depth)
        out.status.append(seg.status)
    return out


def prepare_recording(recording, truth: np.ndarray, n_points: int = 256, seed: int = 0) -> PreparedFrames:
    """Segment every frame of a :class:`handik.sensor.recording.Recording` against its ground
    truth ``truth`` (n, 26). A frame that cannot be read counts as one without a hand (status
    ``skipped: ...``), so the methods still see every other frame."""
    truth = np.asarray(truth, dtype=np.float64)
    if truth.ndim != 2 or truth.shape != (len(recording), 26):
        raise ValueError(
            f"{recording.path}: ground truth has shape {truth.shape}, the recording {len(recording)} frames"
        )
    config = SegmentConfig(n_points=n_points, seed=seed)
    out = PreparedFrames(truth, [], [], [], recording.camera, [])
    for i in range(len(recording)):
        try:
            depth, colour = recording.depth(i), recording.color(i)
        except ValueError as exc:
            out.points.append(np.zeros((0, 3)))
            out.normals.append(np.zeros((0, 3)))
            out.depth.append(np.zeros((recording.camera.height, recording.camera.width)))
            out.status.append(f"skipped: {exc}")
            continue
        seg = segment_hand(depth, recording.camera, config, colour)
        out.points.append(seg.points)
        out.normals.append(seg.normals)
        out.depth.append(depth)
        out.status.append(seg.status)
    return out


@dataclass
class MethodRun:
    """One method's run over a sequence."""

    label: str
    config: TrackerConfig
    results: list[FrameResult]
    seconds: float
    summary: ErrorSummary
    joint_error_deg: np.ndarray = field(repr=False)  # per frame

    @property
    def theta(self) -> np.ndarray:
        return np.array([r.theta for r in self.results])

    @property
    def fps(self) -> float:
        return len(self.results) / self.seconds if self.seconds > 0 else float("inf")

    def stage_ms(self) -> dict:
        """Median milliseconds per tracking stage."""
        keys = sorted({k for r in self.results for k in r.timings_ms})
        return {k: float(np.median([r.timings_ms.get(k, 0.0) for r in self.results])) for k in keys}


def run_method(
    label: str,
    config: TrackerConfig,
    frames: PreparedFrames,
    model: HandModel,
    anchor: np.ndarray,
    posture_mean: np.ndarray,
) -> MethodRun:
    """Track prepared frames with one method, from the first frame's true pose."""
    tracker = Tracker(model, frames.camera, anchor, posture_mean, config, initial_theta=frames.truth[0])
    results = []
    t0 = time.perf_counter()
    for points, normals, status in zip(frames.points, frames.normals, frames.status, strict=True):
        if status != "ok" or len(points) == 0:
            results.append(tracker.no_hand("segmentation"))  # the tracker re-acquires after it
            continue
        results.append(tracker.track_points(points, normals))
    seconds = time.perf_counter() - t0
    theta = np.array([r.theta for r in results])
    constraint = np.array([r.constraint_error_mm for r in results])
    ok = np.array([r.has_hand for r in results])
    summary = summarise(model, theta[ok], frames.truth[ok], constraint[ok])
    return MethodRun(label, config, results, seconds, summary, joint_angle_error_deg(theta, frames.truth))


def run_experiment(
    frames: PreparedFrames,
    model: HandModel,
    anchor: np.ndarray,
    posture_mean: np.ndarray,
    methods: dict[str, TrackerConfig] | None = None,
    n_points: int | None = None,
    path: str | None = None,
) -> dict[str, MethodRun]:
    """Every method of ``methods`` (default :data:`PAPER_METHODS`) on the same frames
    (``path``: the trackers' kernels, ``"fast"`` or ``"reference"``)."""
    methods = PAPER_METHODS if methods is None else methods
    runs = {}
    for label, config in methods.items():
        if n_points is not None:
            config = replace(config, n_points=n_points)
        if path is not None:
            config = replace(config, path=path)
        runs[label] = run_method(label, config, frames, model, anchor, posture_mean)
    return runs
