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
from handik.hand.layout import N_PARAMS
from handik.hand.model import HandModel
from handik.preprocess.segment import Segmentation, SegmentConfig, segment_hand
from handik.sensor.camera import CameraIntrinsics
from handik.synergy.pca import SynergyModel
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import scenario
from handik.tracker import FAST, Backend, FrameResult, Tracker, TrackerConfig

# The paper's comparison (section 6.1 and 6.2): label -> tracker settings. The fit monitor is
# off: its recovery reports a full-DoF pose where a subspace estimate fails it, and the
# comparison is of the paper's methods as they are. The per-part visibility is off too: an
# output the comparison does not use.
PAPER_METHODS: dict[str, TrackerConfig] = {
    "full": TrackerConfig(method="full", monitor=None, visibility=False),
    "pca-6": TrackerConfig(method="pca", n_components=6, monitor=None, visibility=False),
    "pca-refine": TrackerConfig(method="pca-refine", n_components=6, monitor=None, visibility=False),
    "adaptive-3+3": TrackerConfig(method="adaptive", n_components=3, n_correctives=3, monitor=None, visibility=False),
    "adaptive-3+6": TrackerConfig(method="adaptive", n_components=3, n_correctives=6, monitor=None, visibility=False),
}
# ... and beyond it: full-DoF IK with a soft prior on the adaptive subspace (issue 16)
COMPARED_METHODS: dict[str, TrackerConfig] = {
    **PAPER_METHODS,
    "adaptive-soft-3+3": TrackerConfig(
        method="adaptive-soft", n_components=3, n_correctives=3, monitor=None, visibility=False
    ),
}


@dataclass
class PreparedFrames:
    """A sequence segmented once, for every method to track.

    Attributes
    ----------
    truth : ndarray, shape (n, 26)
    segmentations : list of Segmentation
        One per frame (``found`` false where there is no hand, or the frame was unreadable).
    depth : list of ndarray, each (H, W)
        The metric depth images (kept for figures).
    camera : CameraIntrinsics
    source_frames : ndarray of int, shape (n,), optional
        Each frame's number in the source (a scenario or recording used every n-th frame);
        default 0, 1, 2, ...
    """

    truth: np.ndarray
    segmentations: list[Segmentation]
    depth: list
    camera: CameraIntrinsics
    source_frames: np.ndarray | None = None

    @property
    def frame_numbers(self) -> np.ndarray:
        """:attr:`source_frames`, or 0, 1, 2, ... where it is not given."""
        return np.arange(len(self.truth)) if self.source_frames is None else np.asarray(self.source_frames)

    @property
    def points(self) -> list[np.ndarray]:
        """The target points (k, 3) of each frame (none where no hand was found)."""
        return [s.points for s in self.segmentations]

    def every(self, step: int) -> PreparedFrames:
        """Every ``step``-th frame."""
        if step < 1:
            raise ValueError(f"frame step {step}: use every n-th frame with n at least 1")
        return PreparedFrames(self.truth[::step], self.segmentations[::step], self.depth[::step], self.camera,
                              self.frame_numbers[::step])  # fmt: skip


def scenario_truth(name: str, model: HandModel, step: int = 1, scenario_seed: int = 0) -> np.ndarray:
    """The ground truth (n, 26) of the built-in scenario ``name`` every ``step``-th frame
    (``scenario_seed``: which postures a drawn scenario, ``natural``, draws), as ``handik
    evaluate`` and ``handik sweep`` track it."""
    if step < 1:
        raise ValueError(f"step must be 1 or more, got {step}")
    return scenario(name, model, scenario_seed).theta[::step]


def comparison_segmentation(n_points: int, seed: int) -> SegmentConfig:
    """How the comparison segments its frames: each once, on its own, for every method (they
    differ only in their optimisation), with ``n_points`` target points drawn with ``seed``,
    and without the held-object test (``SegmentConfig.held``). The tracker looks for a held
    object only where its fit of two frames before did not explain the hand; a frame
    segmented on its own would be looked at every time, and on the bare hands of the paper's
    scenarios that only adds the test's false alarms (1 of the benchmark's 619 frames, which
    moves the tracked error by a tenth of a degree; docs/recovery.md)."""
    return SegmentConfig(n_points=n_points, seed=seed, held=None)


def prepare_synthetic(
    truth: np.ndarray,
    model: HandModel,
    camera: CameraIntrinsics,
    noise: SensorNoise | None = None,
    n_points: int = 256,
    seed: int = 0,
    source_frames: np.ndarray | None = None,
    progress=None,
) -> PreparedFrames:
    """Render ``truth`` (n, 26) with sensor noise and segment every frame (``source_frames``:
    their numbers in the scenario, :class:`PreparedFrames`); ``progress(1)`` after each frame."""
    noise = SensorNoise() if noise is None else noise
    rng = np.random.default_rng(seed)
    config = comparison_segmentation(n_points, seed)
    out = PreparedFrames(np.asarray(truth), [], [], camera, source_frames)
    for pose in out.truth:
        depth = noise.apply(render_hand(model, pose, camera), camera, rng)
        out.segmentations.append(segment_hand(depth, camera, config))
        out.depth.append(depth)
        if progress is not None:
            progress(1)
    return out


def prepare_scene(scene, model: HandModel, noise: SensorNoise | None = None, n_points: int = 256, seed: int = 0,
                  colour: bool = True) -> PreparedFrames:  # fmt: skip
    """Render a :class:`handik.synthetic.scenes.Scene` with a hand (its objects too, which hide
    fingers and whose points are not the hand's) and segment every frame, with the scene's
    stand-in colour image for the skin test (``colour``) or depth alone."""
    if scene.theta is None:
        raise ValueError(f"scene {scene.name!r} has no hand to evaluate")
    config = comparison_segmentation(n_points, seed)
    out = PreparedFrames(np.asarray(scene.theta), [], [], scene.camera)
    for i, frame in enumerate(scene.render(model, seed, noise)):
        rgb = frame.colour(i + 1000 * seed) if colour else None  # (seed 0: the colour `handik synth` writes)
        out.segmentations.append(segment_hand(frame.depth_m, scene.camera, config, rgb))
        out.depth.append(frame.depth_m)
    return out


def prepare_recording(recording, truth: np.ndarray, n_points: int = 256, seed: int = 0, progress=None,
                      step: int = 1) -> PreparedFrames:  # fmt: skip
    """Segment every ``step``-th frame of a :class:`handik.sensor.recording.Recording` against
    its ground truth ``truth`` (n, 26). A frame that cannot be read counts as one without a hand
    (status ``skipped: ...``), so the methods still see every other frame; ``progress(1)`` after
    each frame."""
    if step < 1:
        raise ValueError(f"frame step {step}: use every n-th frame with n at least 1")
    truth = np.asarray(truth, dtype=np.float64)
    if truth.ndim != 2 or truth.shape != (len(recording), N_PARAMS):
        raise ValueError(
            f"{recording.path}: ground truth has shape {truth.shape}, the recording {len(recording)} frames"
        )
    config = comparison_segmentation(n_points, seed)
    used = np.arange(0, len(recording), step)
    out = PreparedFrames(truth[used], [], [], recording.camera, used)
    shape = (recording.camera.height, recording.camera.width)
    for i in used:
        try:
            depth, colour = recording.depth(i), recording.colour(i)
        except ValueError as exc:
            out.segmentations.append(Segmentation(f"skipped: {exc}", np.zeros(shape, dtype=bool)))
            out.depth.append(np.zeros(shape))
        else:
            out.segmentations.append(segment_hand(depth, recording.camera, config, colour))
            out.depth.append(depth)
        if progress is not None:
            progress(1)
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
        """Frames per second of the tracker's stages over the frames after the first (which
        loads the compiled kernels), as ``handik track`` reports its warm fps; segmentation is
        not counted (it was done before, once for every method). NaN with fewer than two frames."""
        seconds = sum(sum(r.timings_ms.values()) for r in self.results[1:]) / 1e3
        return (len(self.results) - 1) / seconds if seconds > 0 else float("nan")

    def stage_ms(self) -> dict:
        """Median milliseconds per tracking stage."""
        keys = sorted({k for r in self.results for k in r.timings_ms})
        return {k: float(np.median([r.timings_ms.get(k, 0.0) for r in self.results])) for k in keys}


def run_method(
    label: str,
    config: TrackerConfig,
    frames: PreparedFrames,
    model: HandModel,
    synergy: SynergyModel | None = None,
    backend: Backend = FAST,
    progress=None,
) -> MethodRun:
    """Track prepared frames with one method, from the first frame's true pose (``synergy``:
    the anchor's PCA, default :meth:`SynergyModel.default`); ``progress(1)`` after each frame."""
    tracker = Tracker(model, frames.camera, synergy, config, initial_theta=frames.truth[0], backend=backend)
    t0 = time.perf_counter()
    results = []
    for result in tracker.track(frames.segmentations):
        results.append(result)
        if progress is not None:
            progress(1)
    seconds = time.perf_counter() - t0
    theta = np.array([r.theta for r in results])
    constraint = np.array([r.constraint_error_mm for r in results])
    ok = np.array([r.has_hand for r in results])
    summary = summarise(model, theta[ok], frames.truth[ok], constraint[ok])
    return MethodRun(label, config, results, seconds, summary, joint_angle_error_deg(theta, frames.truth))


def run_experiment(
    frames: PreparedFrames,
    model: HandModel,
    synergy: SynergyModel | None = None,
    methods: dict[str, TrackerConfig] | None = None,
    n_points: int | None = None,
    backend: Backend = FAST,
    progress=None,
) -> dict[str, MethodRun]:
    """Every method of ``methods`` (default :data:`COMPARED_METHODS`) on the same frames, on the
    trackers' ``backend``; ``progress(1)`` after each frame of each method."""
    methods = COMPARED_METHODS if methods is None else methods
    runs = {}
    for label, config in methods.items():
        if n_points is not None:
            config = replace(config, n_points=n_points)
        runs[label] = run_method(label, config, frames, model, synergy, backend, progress)
    return runs
