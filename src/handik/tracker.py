"""The per-frame tracker of the paper (figures 2 and 3).

Per frame: preprocess (segment, subsample) -> rigid ICP from the previous posture -> non-rigid
ICP in the current subspace -> adaptation (full-DoF refinement from the subspace estimate, then
the adaptive model's update) -> :class:`FrameResult`.

Methods (``TrackerConfig.method``):

- ``full``: IK over all 26 parameters (section 3);
- ``pca``: IK in the fixed PCA space ``theta = M alpha + mu`` of ``n_components`` (section 4);
- ``pca-refine``: the fixed PCA estimate, then a full-DoF refinement that is reported but not
  learned from (section 6.2's comparison);
- ``adaptive``: IK in ``M_A = [[I, 0, 0], [0, P, C]]`` with ``C`` learned online from the
  refined estimates (section 5); the subspace estimate is reported.

Recovery (issue 7; measured in ``docs/recovery.md``): a frame after frames without a hand is
fitted by the search of :func:`handik.solve.initialise.initialise` (from scratch, from the
last good posture and from the last good pose; status ``reinitialised``); with
``reinitialise`` on, so is a frame whose fit looks lost (large mean point distance, many
points unexplained, or an implausible jump). Lost and re-acquired frames do not teach the
adaptive model. Hand size: ``hand_scale`` sets the model's global scale, ``calibrate_frames``
fits it to the first frames (:mod:`handik.solve.calibrate`) and switches to it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from functools import lru_cache

import numpy as np

from handik.geometry.rotations import rotvec_to_matrix
from handik.hand.layout import N_PARAMS, N_POSE
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.segment import Segmentation, SegmentConfig, segment_hand
from handik.solve.calibrate import ScaleCalibration, ScaleConfig, calibrate_scale
from handik.solve.ik import IKConfig, IKSolver
from handik.solve.initialise import SearchConfig, initialise
from handik.solve.subspace import Subspace
from handik.synergy.adaptive import AdaptiveSynergy
from handik.synergy.corpus import default_postures
from handik.synergy.pca import SynergyModel

METHODS = ("full", "pca", "pca-refine", "adaptive")


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker settings; the defaults are the paper's where it gives them.

    Attributes
    ----------
    method : str
        One of :data:`METHODS`.
    n_components : int
        l, principal components of the anchor (the paper: 3 for the adaptive model; its fixed
        PCA baseline uses 6).
    n_correctives : int
        d, corrective directions of the adaptive model (the paper: 3).
    buffer_size : int
        N, residual samples in the adaptive model's ring buffer (the paper: 250).
    s_min, s_max : float
        Validity bounds on the anchor-space residual norm (radians; the paper: 0.1 and 3).
    pca_backend : str
        Corrective-matrix backend (see :mod:`handik.synergy.eigen`).
    centered : bool
        Centred covariance (the paper) or uncentred second moment of the residuals.
    adapt_before_full : bool
        Adapt while the buffer is filling (the paper waits for N valid samples).
    n_points : int
        Target points per frame after subsampling.
    rigid_rounds, rounds, iterations_per_round : int
        Rigid ICP rounds, then non-rigid ICP rounds (correspondences recomputed at each) of
        damped Gauss-Newton iterations.
    damping, subspace_damping : float
        The paper's diagonal damping ``D`` of the frame-to-frame fits in the full space (the
        ``full`` method and every refinement; m^2 per rad^2, the energy being a mean over
        points, see :class:`handik.solve.ik.IKConfig`) and in a synergy subspace (per
        coefficient of its orthonormal basis, the six pose coordinates included). It is a
        temporal prior on what the data constrain least: the curvature of a DIP joint is
        typically below 4e-6 and of a PIP joint 2-3e-5 (fitted from the true pose, benchmark),
        so the damping holds those near the previous frame's estimate instead of letting the
        few points on them throw them around; MCP and abduction joints and the pose (1e-4 to
        6e-2) are hardly slowed. A subspace coefficient moves several joints at once and so
        takes more. Chosen by ``benchmarks/damping.py`` over noise seeds, with and without
        Kinect-like noise (``docs/evaluation.md``): against the 1e-9 before, the mean
        joint-angle error went down for every method in every condition checked but one (full
        DoF on the noisy benchmark, 0.4 degrees up). It also keeps the normal equations well
        conditioned, so the fast and the reference path no longer part by rounding on the
        benchmark. The fits from scratch (the search) keep the solver's own negligible
        damping: they start far from the answer.
    refine_rounds : int
        Rounds of the full-DoF refinement (``pca-refine`` and ``adaptive``).
    use_normals : bool
        Match targets only to model points with a compatible normal, using normals estimated
        from the depth image. Off by default: with normals estimated from noisy, quantised
        depth it made every method worse on the benchmark (full 7.74 against 7.02 degrees,
        pca-6 23.5 against 10.5, adaptive 3+3 25.7 against 11.4).
    reinitialise : bool
        When a frame's fit looks lost (mean point distance above ``lost_distance_m``, more
        than ``lost_unexplained_fraction`` of the points farther than
        ``unexplained_distance_m``, or the wrist moving more than ``max_jump_m`` or turning more
        than ``max_jump_deg`` since the previous frame), fit that frame again by the search and
        keep the better fit (status ``reinitialised``, else ``lost``); in a subspace, only if
        the full-DoF refinement of the fit looks lost too (a posture the subspace cannot express
        is not a lost hand). Off in the paper's experiments. The thresholds are physical
        (metres, degrees per frame), the same for every sensor.
    reacquire : bool
        Fit the first frame with a hand after frames without one by the search (status
        ``reinitialised``): the hand may come back anywhere.
    search : SearchConfig
        The starts of the from-scratch search (:func:`handik.solve.initialise.initialise`).
    hand_scale : float or None
        Global size of the hand model (None: the model's own).
    calibrate_frames : int
        Fit the hand's global scale to the first this many frames with a hand, then track with
        the calibrated model (0: off). Those frames are reported as tracked with the model as
        given (without teaching the adaptive model); at the last of them they are tracked again
        with the calibrated model, from where they started, and tracking goes on from there.
    calibration : ScaleConfig
        Search range and refit of the calibration.
    path : str
        ``"fast"`` (compiled kernels: the whole IK solve in one numba call, the cropped
        segmentation) or ``"reference"`` (the same pipeline on plain NumPy/SciPy kernels;
        slower, the same results to rounding). Overrides ``segment.path``.
    segment : SegmentConfig
    """

    method: str = "adaptive"
    n_components: int = 3
    n_correctives: int = 3
    buffer_size: int = 250
    s_min: float = 0.1
    s_max: float = 3.0
    pca_backend: str = "incremental"
    centered: bool = True
    adapt_before_full: bool = False
    n_points: int = 256
    rigid_rounds: int = 2
    rounds: int = 16
    iterations_per_round: int = 2
    damping: float = 1e-5
    subspace_damping: float = 3e-4
    refine_rounds: int = 4
    use_normals: bool = False
    reinitialise: bool = False
    lost_distance_m: float = 0.008
    unexplained_distance_m: float = 0.015
    lost_unexplained_fraction: float = 0.2
    max_jump_m: float = 0.1
    max_jump_deg: float = 60.0
    reacquire: bool = True
    search: SearchConfig = field(default_factory=SearchConfig)
    hand_scale: float | None = None
    calibrate_frames: int = 0
    calibration: ScaleConfig = field(default_factory=ScaleConfig)
    path: str = "fast"
    segment: SegmentConfig = field(default_factory=SegmentConfig)

    def __post_init__(self) -> None:
        if self.path not in ("fast", "reference"):
            raise ValueError(f"path must be 'fast' or 'reference', got {self.path!r}")
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        lowest = 0 if self.method == "adaptive" else 1  # an empty anchor: learning from scratch (section 5.3)
        if not lowest <= self.n_components <= 20:
            raise ValueError(f"n_components must be in {lowest}..20, got {self.n_components}")
        if self.method == "adaptive" and not 1 <= self.n_correctives <= 20 - self.n_components:
            raise ValueError(f"n_correctives must be in 1..{20 - self.n_components}, got {self.n_correctives}")
        if self.hand_scale is not None and not (np.isfinite(self.hand_scale) and self.hand_scale > 0):
            raise ValueError(f"hand_scale must be a positive number, got {self.hand_scale}")
        for name in ("damping", "subspace_damping"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {getattr(self, name)}")
        if self.calibrate_frames < 0:
            raise ValueError(f"calibrate_frames must be 0 (off) or more, got {self.calibrate_frames}")

    def _per_frame(self, rounds: int, rigid_rounds: int, damping: float) -> IKConfig:
        # frame-to-frame fits start close: looser tolerances, correspondences gated at 5 cm
        return IKConfig(
            max_rounds=rigid_rounds + rounds,
            iterations_per_round=self.iterations_per_round,
            damping=damping,
            rigid_rounds=rigid_rounds,
            base_rounds=0,
            step_tolerance=1e-6,
            energy_tolerance=1e-6,
            max_distance_m=0.05,
        )

    def ik_config(self) -> IKConfig:
        """The frame-to-frame fit, in the method's space."""
        damping = self.damping if self.method == "full" else self.subspace_damping
        return self._per_frame(self.rounds, self.rigid_rounds, damping)

    def refine_config(self) -> IKConfig:
        """The full-DoF refinement of a subspace fit."""
        return self._per_frame(self.refine_rounds, 0, self.damping)

    def initialise_config(self) -> IKConfig:
        view_cos = self.search.view_cos  # see SearchConfig: the camera saw the side of the hand facing it
        return IKConfig(
            max_rounds=40, iterations_per_round=2, rigid_rounds=6, base_rounds=4, max_distance_m=0.05,
            min_normal_cos=0.0 if view_cos is None else view_cos,
        )  # fmt: skip


@dataclass
class FrameResult:
    """What the tracker made of one frame.

    Attributes
    ----------
    theta : ndarray, shape (26,)
        The estimate (the previous one again when there is no hand).
    status : str
        ``"ok"``, ``"initialised"`` (fitted from scratch: the first frame without a given
        pose), ``"reinitialised"`` (fitted by the search: the first frame back after frames
        without a hand, or a frame that looked lost and was fitted better so), ``"lost"`` (it
        looked lost and the search did no better), ``"no-hand"``, or ``"skipped"`` (an
        unreadable frame in a recording; the reason names the file).
    reason : str
        Why a frame is not ``ok`` (and, on the frame that calibrated the hand size, the scale).
    constraint_error_mm : float
        Mean distance from the target points to the fitted model surface (NaN without a hand).
    iterations : int
        Gauss-Newton iterations of the frame (tracking and refinement).
    timings_ms : dict
        Milliseconds per stage: ``segment``, ``track``, ``refine``, ``adapt`` (and
        ``calibrate`` on the frame that calibrated the hand size).
    n_points : int
    refined_theta : ndarray, shape (26,), or None
        The full-DoF refinement (``pca-refine``, ``adaptive``).
    adapted : bool
        Whether the refined posture entered the adaptive model's buffer.
    """

    theta: np.ndarray
    status: str
    reason: str = ""
    constraint_error_mm: float = float("nan")
    iterations: int = 0
    timings_ms: dict = field(default_factory=dict)
    n_points: int = 0
    refined_theta: np.ndarray | None = None
    adapted: bool = False

    @property
    def has_hand(self) -> bool:
        """Whether the frame was fitted (``ok``, ``initialised``, ``reinitialised`` or ``lost``)."""
        return self.status in ("ok", "initialised", "reinitialised", "lost")


class Tracker:
    """Tracks a hand through a sequence of frames.

    Parameters
    ----------
    model : HandModel
    camera : CameraIntrinsics
    anchor : ndarray, shape (20, L), and posture_mean : ndarray, shape (20,)
        Principal components (columns, by decreasing variance) and mean of a posture database;
        the first ``n_components`` columns are used. Default: :func:`default_synergy`.
    config : TrackerConfig
    initial_theta : ndarray, shape (26,), optional
        Pose of the first frame (else it is found automatically).
    """

    def __init__(
        self,
        model: HandModel,
        camera: CameraIntrinsics,
        anchor: np.ndarray | None = None,
        posture_mean: np.ndarray | None = None,
        config: TrackerConfig | None = None,
        initial_theta: np.ndarray | None = None,
    ) -> None:
        self.config = cfg = config or TrackerConfig()
        self.camera = camera
        self.set_model(model if cfg.hand_scale is None else model.with_scale(cfg.hand_scale))
        self._segment_config = replace(cfg.segment, n_points=cfg.n_points, path=cfg.path, normals=cfg.use_normals)
        self._subspace_key = None
        self._subspace: Subspace | None = None
        self.adaptive: AdaptiveSynergy | None = None
        self._fixed: Subspace | None = None
        if cfg.method != "full":
            if anchor is None or posture_mean is None:
                synergy = default_synergy()
                anchor, posture_mean = synergy.basis, synergy.mean
            if np.shape(anchor)[1] < cfg.n_components:
                raise ValueError(f"the anchor has {np.shape(anchor)[1]} components, {cfg.n_components} asked for")
            P = np.asarray(anchor, dtype=np.float64)[:, : cfg.n_components]
            mu = np.asarray(posture_mean, dtype=np.float64)
            self._fixed = Subspace.from_posture_basis(P, mu)
            if cfg.method == "adaptive":
                self.adaptive = AdaptiveSynergy(
                    P, mu, cfg.n_correctives, cfg.buffer_size, cfg.s_min, cfg.s_max, cfg.pca_backend, cfg.centered,
                    cfg.adapt_before_full,
                ).reset()  # fmt: skip
        self.theta = None if initial_theta is None else np.asarray(initial_theta, dtype=np.float64).copy()
        self.last_good_theta = None if self.theta is None else self.theta.copy()  # of the last frame not lost
        self.frames_without_hand = 0  # consecutive, up to now
        self.calibration: ScaleCalibration | None = None
        self._calibration_frames: list[tuple] = []  # (points, normals, theta) of the frames so far
        self._calibration_start: np.ndarray | None = None

    def set_model(self, model: HandModel) -> None:
        """Track with ``model`` from the next frame on (for example another scale): the solvers
        are rebuilt for it; the posture subspace and the adaptive model are kept (angles do not
        scale)."""
        cfg = self.config
        self.model = model
        self.solver = IKSolver(model, cfg.ik_config(), cfg.path)
        self.refiner = IKSolver(model, cfg.refine_config(), cfg.path)
        self.initialiser = IKSolver(model, cfg.initialise_config(), cfg.path)
        self.screener = IKSolver(model, cfg.search.screen_config(), cfg.path)

    def subspace(self) -> Subspace:
        """The subspace the next frame is fitted in."""
        if self.config.method == "full":
            return Subspace.full()
        if self.adaptive is None:
            return self._fixed
        key = (self.adaptive.n_updates_, self.adaptive.n_active_)
        if key != self._subspace_key:  # C changes only when the model updates
            C = self.adaptive.correctives_[:, : key[1]]
            self._subspace = Subspace.from_posture_basis(
                np.hstack([self.adaptive.anchor_, C]), self.adaptive.posture_mean_
            )
            self._subspace_key = key
        return self._subspace

    def _posture_guess(self) -> np.ndarray:
        return self._fixed.mean[N_POSE:].copy() if self._fixed is not None else default_synergy().mean.copy()

    def _initialise(self, points: np.ndarray, normals: np.ndarray | None, starts=()):
        """A fit by the search of :mod:`handik.solve.initialise`: from the posture database's
        mean, the flat hand and the last good posture, plus ``starts`` (26,) fitted as given."""
        postures = [self._posture_guess(), np.zeros_like(self._posture_guess())]
        if self.last_good_theta is not None:
            postures.append(self.last_good_theta[N_POSE:])
        found = initialise(
            self.initialiser, points, np.array(postures), normals, self.subspace(), starts, self.config.search,
            self.screener,
        )  # fmt: skip
        return found.fit

    def process(self, depth_m: np.ndarray, rgb: np.ndarray | None = None) -> FrameResult:
        """Segment a metric depth frame (H, W) and track the hand in it."""
        return self.track_segmentation(*self.preprocess(depth_m, rgb))

    def preprocess(
        self, depth_m: np.ndarray, rgb: np.ndarray | None = None, mask: np.ndarray | None = None
    ) -> tuple[Segmentation, float]:
        """Segment a metric depth frame (H, W), optionally within a hand ``mask`` (H, W) bool:
        ``(segmentation, milliseconds)``.

        Depends on the frame alone (no tracker state), so a stream may preprocess the next
        frame while the current one is tracked (see :func:`track_frames`)."""
        t0 = time.perf_counter()
        seg = segment_hand(depth_m, self.camera, self._segment_config, rgb, mask)
        return seg, (time.perf_counter() - t0) * 1e3

    def track_segmentation(self, seg: Segmentation, segment_ms: float = 0.0) -> FrameResult:
        """Track the hand in a frame segmented by :meth:`preprocess`."""
        if seg.status != "ok":
            result = self.no_hand(seg.reason)
            result.timings_ms = {"segment": segment_ms}
            return result
        result = self.track_points(seg.points, seg.normals)
        result.timings_ms = {"segment": segment_ms, **result.timings_ms}
        return result

    def no_hand(self, reason: str = "") -> FrameResult:
        """Record a frame without a hand (status ``no-hand``; the estimate is kept). The next
        frame with a hand is fitted by the search (see ``TrackerConfig.reacquire``)."""
        self.frames_without_hand += 1
        theta = self.theta if self.theta is not None else np.full(N_PARAMS, np.nan)
        return FrameResult(theta.copy(), "no-hand", reason)

    def track_points(self, points: np.ndarray, normals: np.ndarray | None = None) -> FrameResult:
        """Track from already segmented target points (k, 3) with optional normals (k, 3)."""
        cfg = self.config
        calibrating = cfg.calibrate_frames > 0 and self.calibration is None
        if calibrating and not self._calibration_frames:
            self._calibration_start = None if self.theta is None else self.theta.copy()
        # frames tracked before the hand size is known must not teach the adaptive model
        result = self._track(points, normals, learn=not calibrating)
        if calibrating and result.status != "lost":
            start = result.refined_theta if result.refined_theta is not None else result.theta
            self._calibration_frames.append((np.array(points), None if normals is None else np.array(normals), start))
            if len(self._calibration_frames) == cfg.calibrate_frames:
                t0 = time.perf_counter()
                result = self._calibrate()
                result.timings_ms["calibrate"] = (time.perf_counter() - t0) * 1e3
        return result

    def _track(self, points: np.ndarray, normals: np.ndarray | None, learn: bool = True) -> FrameResult:
        cfg = self.config
        if not cfg.use_normals:
            normals = None
        t0 = time.perf_counter()
        status, reason = "ok", ""
        if self.theta is None:
            fit = self._initialise(points, normals)
            status = "initialised"
        elif self.frames_without_hand and cfg.reacquire:
            # the hand may come back anywhere: search, and also start from where it left
            fit = self._initialise(points, normals, starts=[self.last_good_theta])
            status, reason = "reinitialised", f"back after {self.frames_without_hand} frames without a hand"
        else:
            fit = self.solver.solve(points, self.theta, normals, subspace=self.subspace())
            why = self._lost(fit, points) if cfg.reinitialise else ""
            if why and cfg.method != "full" and not self._lost(self.refiner.solve(points, fit.theta, normals), points):
                why = ""  # the subspace cannot express the posture, but the pose is right
            if why:
                again = self._initialise(points, normals, starts=[self.last_good_theta])
                if again.mean_distance_m < fit.mean_distance_m:
                    fit, status = again, "reinitialised"
                else:
                    status = "lost"
                reason = why
        self.frames_without_hand = 0
        t1 = time.perf_counter()
        theta, iterations, refined, adapted = fit.theta, fit.iterations, None, False
        error_m = fit.mean_distance_m
        if cfg.method in ("pca-refine", "adaptive"):
            refinement = self.refiner.solve(points, theta, normals)
            refined = refinement.theta
            iterations += refinement.iterations
            if cfg.method == "pca-refine":
                theta, error_m = refined, refinement.mean_distance_m
        t2 = time.perf_counter()
        if self.adaptive is not None and status == "ok" and learn:  # lost and re-acquired frames must not teach it
            rejected = self.adaptive.n_rejected_
            self.adaptive.partial_fit(refined[N_POSE:])
            adapted = self.adaptive.n_rejected_ == rejected
        t3 = time.perf_counter()
        self.theta = theta.copy()
        if status != "lost":
            self.last_good_theta = theta.copy()
        return FrameResult(
            theta=theta,
            status=status,
            reason=reason,
            constraint_error_mm=error_m * 1e3,
            iterations=iterations,
            timings_ms={"track": (t1 - t0) * 1e3, "refine": (t2 - t1) * 1e3, "adapt": (t3 - t2) * 1e3},
            n_points=len(points),
            refined_theta=refined,
            adapted=adapted,
        )

    def _calibrate(self) -> FrameResult:
        """Fit the hand's scale to the buffered frames, switch to it, and track those frames
        again with it from where they started (so the state goes on as if the size had been
        known from the start); returns the last frame's result."""
        frames, self._calibration_frames = self._calibration_frames, []
        points = [p for p, _, _ in frames]
        thetas = np.array([t for _, _, t in frames])
        self.calibration = calibrate_scale(self.model, points, thetas, self.config.calibration, self.config.path)
        self.set_model(self.model.with_scale(self.calibration.scale))
        start = self._calibration_start if self._calibration_start is not None else self.calibration.thetas[0]
        self.theta, self.last_good_theta, self.frames_without_hand = start.copy(), start.copy(), 0
        for p, n, _ in frames:
            result = self._track(p, n)
        result.reason = f"hand scale calibrated to {self.calibration.scale:.3f} on {len(frames)} frames"
        return result

    def _lost(self, fit, points: np.ndarray) -> str:
        """Why a fit has lost the hand ("" if it has not): too far from the points on average,
        leaving too many of them unexplained, or jumping implausibly far from the previous
        frame's pose (thresholds in metres and degrees, the same for every sensor)."""
        cfg = self.config
        if fit.mean_distance_m > cfg.lost_distance_m:
            return f"mean point distance {fit.mean_distance_m * 1e3:.1f} mm"
        far = np.abs(self.solver.distances(fit.theta, points)) > cfg.unexplained_distance_m
        if far.mean() > cfg.lost_unexplained_fraction:
            return f"{far.mean():.0%} of the points unexplained"
        jump = float(np.linalg.norm(fit.theta[0:3] - self.theta[0:3]))
        if jump > cfg.max_jump_m:
            return f"the wrist jumped {jump * 1e3:.0f} mm"
        turn = rotvec_to_matrix(self.theta[3:6]).T @ rotvec_to_matrix(fit.theta[3:6])
        angle = float(np.degrees(np.arccos(np.clip((np.trace(turn) - 1.0) / 2.0, -1.0, 1.0))))
        if angle > cfg.max_jump_deg:
            return f"the hand turned {angle:.0f} degrees"
        return ""


@lru_cache(maxsize=1)
def default_synergy() -> SynergyModel:
    """PCA (all 20 components) of the default posture corpus that ships with the package."""
    return SynergyModel.fit(default_postures(), source="default")


def track_frames(tracker: Tracker, frames, threads: int = 2):
    """Track an iterable of frames (each a metric depth image (H, W), or a ``(depth, rgb)``
    pair) and yield one :class:`FrameResult` per frame, in order.

    With ``threads=2`` the next frame is preprocessed on a second thread while the current one
    is tracked: segmentation depends on the frame alone, and the compiled IK releases Python's
    lock, so the two stages run on two cores (the IK's own parallel loop is held to one thread
    meanwhile, as the other core is busy). ``threads=1`` runs them one after the other.
    Results are the same either way.
    """
    if threads not in (1, 2):
        raise ValueError(f"threads must be 1 or 2, got {threads}")

    def split(frame):
        return frame if isinstance(frame, tuple) else (frame, None)

    if threads == 1:
        for frame in frames:
            yield tracker.track_segmentation(*tracker.preprocess(*split(frame)))
        return
    import numba

    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield from _pipelined(tracker, frames, split)
    finally:
        numba.set_num_threads(previous)


def _pipelined(tracker: Tracker, frames, split):
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=1, thread_name_prefix="handik-preprocess") as pool:
        iterator = iter(frames)
        pending = None
        for frame in iterator:
            pending = pool.submit(tracker.preprocess, *split(frame))
            break
        while pending is not None:
            seg, ms = pending.result()
            pending = None
            for frame in iterator:
                pending = pool.submit(tracker.preprocess, *split(frame))
                break
            yield tracker.track_segmentation(seg, ms)
