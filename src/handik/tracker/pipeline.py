"""The per-frame tracker of the paper (figures 2 and 3), and the one loop that runs it.

Per frame: preprocess (segment, subsample) -> rigid ICP from the previous posture -> non-rigid
ICP in the current subspace -> adaptation (full-DoF refinement from the subspace estimate, then
the adaptive model's update) -> :class:`FrameResult`. :meth:`Tracker.track` runs that over a
sequence of frames; every tracking run of the package (``handik track``, ``evaluate``,
``learn``, ``bench``) goes through it.

Methods (``TrackerConfig.method``):

- ``full``: IK over all 26 parameters (section 3);
- ``pca``: IK in the fixed PCA space ``theta = M alpha + mu`` of ``n_components`` (section 4);
- ``pca-refine``: the fixed PCA estimate, then a full-DoF refinement that is reported but not
  learned from (section 6.2's comparison);
- ``adaptive``: IK in ``M_A = [[I, 0, 0], [0, P, C]]`` with ``C`` learned online from the
  refined estimates (section 5); the subspace estimate is reported.

Recovery (``docs/recovery.md``): the fit monitor (:mod:`handik.tracker.monitor`) renders each
frame's fit and compares it with the depth image. A frame it fails, and every
``search_every``-th frame, is fitted again by the search of
:func:`handik.solve.initialise.initialise`, and whichever hypothesis the monitor's score
prefers is kept (status ``reinitialised`` when it is the search's); a frame still failing is
``suspect``, and ``ok`` means the monitor passed it. A frame after frames without a hand is
fitted by the search too. Without the monitor (``monitor=None``, or target points given
without their image) ``reinitialise`` judges fits by their data distance alone (status
``lost``). Tracked frames, and with the monitor re-acquired ones it passed, teach the adaptive
model. Hand size: ``hand_scale`` sets the model's global scale, ``calibrate_frames`` fits it to
the first frames (:mod:`handik.solve.calibrate`).

Which hand (``TrackerConfig.hand``, :mod:`handik.tracker.handedness`): with the monitor, a
second tracker of the mirrored hand fits the first frames with a hand, and again a window of
frames from one back after frames without a hand or found again by the search; the monitor's
votes pick the hand (``auto`` tracks on with it; a fixed hand that loses is ``suspect``). Every
result says its ``hand`` and, with an image, its ``visibility``
(:mod:`handik.tracker.visibility`).
"""

from __future__ import annotations

import copy
import os
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace

import numpy as np

from handik.geometry.rotations import angle_between
from handik.hand.keypoints import hand_hint
from handik.hand.layout import N_PARAMS, N_POSE, N_POSTURE
from handik.hand.model import HandModel
from handik.preprocess.inputs import check_instance, check_normals, check_points, check_theta
from handik.preprocess.segment import Segmentation, segment_hand
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.frames import Frame
from handik.solve.calibrate import ScaleCalibration, calibrate_scale
from handik.solve.ik import IKSolver
from handik.solve.initialise import initialise
from handik.solve.silhouette import SilhouetteMap
from handik.solve.subspace import Subspace
from handik.synergy.adaptive import AdaptiveSynergy
from handik.synergy.pca import SynergyModel
from handik.tracker.backend import FAST, Backend
from handik.tracker.config import ADAPTIVE_METHODS, FULL_SPACE_METHODS, TrackerConfig
from handik.tracker.handedness import HANDS, HandEvidence
from handik.tracker.monitor import FitCheck, FitMonitor
from handik.tracker.result import FrameResult, Status
from handik.tracker.segment_worker import SegmentWorker
from handik.tracker.visibility import part_point_shares, visibility

# what the segmentation of a frame is told without a fit two frames before: (no hand hint, look
# for a held object); Tracker._segment_hint gives it after one
_NO_HINT = (None, True)


class Tracker:
    """Tracks a hand through a sequence of frames.

    Parameters
    ----------
    model : HandModel
    camera : CameraIntrinsics
    synergy : SynergyModel, optional
        The posture database's PCA (default :meth:`SynergyModel.default`); its first
        ``n_components`` directions are the anchor. The ``full`` method uses only its mean, as
        a starting posture of a fit from scratch.
    config : TrackerConfig
    initial_theta : ndarray, shape (26,), optional
        Pose of the first frame (else it is found automatically).
    backend : Backend
        :data:`FAST` (compiled kernels) or :data:`REFERENCE` (plain NumPy/SciPy).

    Attributes
    ----------
    model : HandModel
        The hand tracked now (its size after a calibration; with ``hand="auto"`` the hand the
        handedness check chose; with ``hand="right"`` or ``"left"`` the model given, mirrored
        where it is of the other hand).
    hand_evidence : HandEvidence or None
        The handedness check's votes (None without the check).
    """

    def __init__(
        self,
        model: HandModel,
        camera: CameraIntrinsics,
        synergy: SynergyModel | None = None,
        config: TrackerConfig | None = None,
        initial_theta: np.ndarray | None = None,
        backend: Backend = FAST,
    ) -> None:
        self.config = cfg = check_instance(config, TrackerConfig, "config", optional=True) or TrackerConfig()
        if not isinstance(backend, Backend):
            raise ValueError(f"backend must be handik.tracker.FAST or REFERENCE, got {backend!r}")
        check_instance(model, HandModel, "model")
        self.camera = check_instance(camera, CameraIntrinsics, "camera")
        check_instance(synergy, SynergyModel, "synergy", optional=True)
        self.backend = backend
        if cfg.hand in HANDS and model.handedness != cfg.hand:
            model = model.mirrored()
        self.set_model(model if cfg.hand_scale is None else model.with_scale(cfg.hand_scale))
        self._segment_config = replace(cfg.segment, n_points=cfg.n_points, normals=cfg.use_normals)
        self._subspace_key = None
        self._subspace: Subspace | None = None
        self.adaptive: AdaptiveSynergy | None = None
        self._fixed: Subspace | None = None
        self._synergy = synergy
        if cfg.method != "full":
            if self.synergy.n_components_ < cfg.n_components:
                raise ValueError(f"the synergy model has {self.synergy.n_components_} components, "
                                 f"{cfg.n_components} asked for")  # fmt: skip
            anchor = self.synergy.truncated(cfg.n_components) if cfg.n_components else _no_directions(self.synergy)
            self._fixed = Subspace.from_posture_basis(anchor.components_.T, anchor.mean_)
            if cfg.method in ADAPTIVE_METHODS:
                self.adaptive = AdaptiveSynergy(
                    anchor, cfg.n_correctives, cfg.buffer_size, cfg.s_min_rad, cfg.s_max_rad, cfg.pca_backend,
                    cfg.centered, cfg.adapt_before_full,
                ).reset()  # fmt: skip
        self.theta = None if initial_theta is None else check_theta(initial_theta, "initial_theta").copy()
        self.last_good_theta = None if self.theta is None else self.theta.copy()  # of the last frame not lost
        self.frames_without_hand = 0  # consecutive, up to now
        self._frames_since_held: int | None = None  # segmented since one with a held object (None: none yet)
        self._silhouette: SilhouetteMap | None = None  # the frame being tracked's hand mask (silhouette term)
        self._objects = None  # the frame being tracked's held object, as the IK's capsules (collision term)
        self.frames_since_search = 0  # frames tracked since the search last ran
        self.frames_since_return = None  # frames tracked since the hand came back (None: not since)
        self.monitor = None if cfg.monitor is None else FitMonitor(camera, cfg.monitor)
        self.calibration: ScaleCalibration | None = None
        self._calibration_frames: list[tuple] = []  # (points, normals, theta, segmentation) so far
        self._calibration_start: np.ndarray | None = None
        # the handedness check (handik.tracker.handedness): its votes, and the other hand's
        # tracker while a window is open
        self.hand_evidence = None
        if cfg.hand_evidence_frames and cfg.monitor is not None:
            self.hand_evidence = HandEvidence(cfg.hand_evidence_frames, cfg.hand_window_frames, cfg.hand_margin)
        self._other: Tracker | None = None
        self._hand_unchecked = True  # the first frame with a hand opens a window
        self._visibility_monitor: FitMonitor | None = None  # (the monitor's grid, also without the monitor)

    def set_model(self, model: HandModel) -> None:
        """Track with ``model`` from the next frame on (for example another scale): the solvers
        are rebuilt for it; the posture subspace and the adaptive model are kept (angles do not
        scale)."""
        cfg, loop = self.config, self.backend.loop
        self.model = model
        self.solver = IKSolver(model, cfg.ik_config(), loop)
        self.refiner = IKSolver(model, cfg.refine_config(), loop)
        self.initialiser = IKSolver(model, cfg.initialise_config(), loop)
        self.screener = IKSolver(model, cfg.search.screen_config(), loop)

    def subspace(self) -> Subspace:
        """The subspace the next frame is fitted in (``adaptive-soft``: the full space; its
        prior is :meth:`adaptive_subspace`)."""
        if self.config.method in FULL_SPACE_METHODS:
            return Subspace.full()
        return self.adaptive_subspace()

    def adaptive_subspace(self) -> Subspace:
        """The synergy subspace now: the fixed PCA space, or the adaptive model's anchor and
        active correctives."""
        if self.adaptive is None:
            return self._fixed
        key = (self.adaptive.n_updates_, self.adaptive.n_active_)
        if key != self._subspace_key:  # C changes only when the model updates
            P, C = self.adaptive.anchor_.components_.T, self.adaptive.components_[: key[1]].T  # C's active columns
            self._subspace = Subspace.from_posture_basis(np.hstack([P, C]), self.adaptive.posture_mean_)
            self._subspace_key = key
        return self._subspace

    @property
    def calibrating(self) -> bool:
        """Whether the hand's size is still being calibrated (``TrackerConfig.calibrate_frames``)."""
        return self.config.calibrate_frames > 0 and self.calibration is None

    @property
    def calibration_progress(self) -> int:
        """Frames with a hand gathered so far for the calibration (``TrackerConfig.calibrate_frames``)."""
        return len(self._calibration_frames)

    @property
    def synergy(self) -> SynergyModel:
        """The posture database's PCA the subspaces come from (the default one unless given)."""
        if self._synergy is None:
            self._synergy = SynergyModel.default()
        return self._synergy

    # -- the loop ---------------------------------------------------------------------------------

    def track(self, frames: Iterable, threads: int = 1) -> Iterator[FrameResult]:
        """Track a sequence and yield one :class:`FrameResult` per frame, in order, with its
        ``frame`` index, its ``source_frame`` (:attr:`Frame.source_frame`) and the target
        ``points`` it fitted.

        Parameters
        ----------
        frames : iterable
            :class:`handik.sensor.frames.Frame` objects (a frame source's; an unreadable one
            gives status ``skipped``), metric depth images (H, W), or frames already segmented
            (:class:`handik.preprocess.segment.Segmentation`).
        threads : int
            2: segment the next frame on a second core while the current one is tracked (in a
            worker process, :mod:`handik.tracker.segment_worker`: the segmentation depends on the
            frame and the fit of two frames before only; the IK's own parallel loop is held to
            one thread meanwhile). 1: one after the other. The results are the same.
        """
        if threads not in (1, 2):
            raise ValueError(f"threads must be 1 or 2, got {threads}")
        # where the hand was two frames before (a fit the monitor passed: without the monitor an
        # unchecked wrong fit would lead the segmentation astray, 17.8 -> 21.6 degrees on a
        # `fast` test run), for the segmentation of a frame: with two threads the frame before
        # is still being tracked while this one is segmented, so two frames with either, and
        # the results are the same
        # and whether to look for an object held in the hand (the segmentation's costliest test,
        # SegmentConfig.held): not where the fit of two frames before explained the hand (the
        # monitor passed it; without the monitor, it was not lost) and no object was held then;
        # a hand that takes hold of one is then fitted badly for a frame or two (the object in
        # its mask), and looked at again
        hints: dict[int, tuple[np.ndarray | None, bool]] = {}
        if threads == 1:
            prepared = (self._segmented(i, item, hints.pop(i - 2, _NO_HINT)) for i, item in enumerate(frames))
        else:
            prepared = self._segmented_aside(frames, hints)
        try:
            for (index, number), segmentation, ms, unreadable in prepared:
                result = self.skip(unreadable) if segmentation is None else self.track_segmentation(segmentation, ms)
                result.frame, result.source_frame = index, number
                if segmentation is not None and segmentation.found:
                    result.points = segmentation.points
                hints[index] = self._segment_hint(result, segmentation)
                yield result
        finally:  # an early stop (close, Ctrl-C) ends the worker now, not when collected
            prepared.close()

    def _segment_hint(self, result: FrameResult, segmentation: Segmentation | None) -> tuple[np.ndarray | None, bool]:
        """What the segmentation of the frame two after ``result``'s is told: :meth:`preprocess`'s
        ``hand_hint`` (where a fit the monitor passed put the hand; None without one) and
        ``look_for_held`` (False where the fit explained the hand, passed by the monitor, or
        without it not lost, and no object was held in its frame or in the
        ``TrackerConfig.held_memory_frames`` frames before)."""
        ok = result.status == Status.OK
        hint = None
        if ok and result.check is not None and self._segment_config.palm_hint_radius_m > 0:  # (ok: it passed)
            hint = hand_hint(self.model, result.theta)
        explained = result.check.passed if result.check is not None else ok
        if segmentation is not None and segmentation.held_pixels > 0:
            self._frames_since_held = 0
        elif self._frames_since_held is not None:
            self._frames_since_held += 1
        held = self._frames_since_held is not None and self._frames_since_held <= self.config.held_memory_frames
        return hint, not explained or held

    def _segmented(self, index: int, item, hint=_NO_HINT) -> tuple[tuple[int, int], Segmentation | None, float, str]:
        """``((frame index, source frame), segmentation or None if unreadable, milliseconds, why
        unreadable)``; ``hint``: :meth:`preprocess`'s ``(hand_hint, look_for_held)``."""
        frame = _as_frame(index, item)
        if frame is None:
            return (index, index), item, 0.0, ""
        if not frame.ok:
            return (frame.index, frame.source_frame), None, 0.0, str(frame.depth)
        segmentation, ms = self.preprocess(frame.depth, frame.colour, frame.mask, *hint)
        return (frame.index, frame.source_frame), segmentation, ms, ""

    def _segmented_aside(self, frames: Iterable, hints: dict) -> Iterator:
        """:meth:`_segmented` of each frame, segmented by a :class:`SegmentWorker` one frame
        ahead: frame i + 1 is sent (with the hint of the fit of frame i - 1, tracked by then)
        as soon as frame i's answer is back, and frame i is handed out to be tracked while the
        worker segments it. (The answer first: the worker sends it while the next frame would
        be sent to it, and both would wait.) Frames already segmented, and unreadable ones, do
        not go to the worker."""
        morphology = self.backend.morphology.name
        with _one_numba_thread(), SegmentWorker(self.camera, self._segment_config, morphology) as worker:
            # the frame not handed out yet: (its item, None), or (None, its Frame) while the worker has it
            pending = None
            numbered = enumerate(frames)
            while True:
                try:
                    i, item = next(numbered)
                except StopIteration:
                    break
                except BaseException:  # (Ctrl-C, a camera gone): the frame read before it is tracked first
                    if pending is not None:
                        yield _answered(*pending, worker)
                    raise
                ready = None if pending is None else _answered(*pending, worker)
                hint, frame = hints.pop(i - 2, _NO_HINT), _as_frame(i, item)
                if frame is None or not frame.ok:
                    pending = (self._segmented(i, item), None)
                else:
                    colour = frame.colour if self._segment_config.use_skin else None
                    worker.submit(frame.depth, colour, frame.mask, *hint)
                    pending = (None, frame)
                if ready is not None:
                    yield ready
            if pending is not None:
                yield _answered(*pending, worker)

    # -- one frame ------------------------------------------------------------------------------

    def process(self, depth_m: np.ndarray, colour: np.ndarray | None = None) -> FrameResult:
        """Segment a metric depth frame (H, W) (with its colour (H, W, 3)) and track the hand in it."""
        return self.track_segmentation(*self.preprocess(depth_m, colour))

    def preprocess(
        self, depth_m: np.ndarray, colour: np.ndarray | None = None, mask: np.ndarray | None = None,
        hand_hint: np.ndarray | None = None, look_for_held: bool = True,
    ) -> tuple[Segmentation, float]:  # fmt: skip
        """Segment a metric depth frame (H, W), optionally within a hand ``mask`` (H, W) bool:
        ``(segmentation, milliseconds)``. Depends on the frame alone (no tracker state) and on
        ``hand_hint`` (2, 3), where the hand was in an earlier frame, and ``look_for_held``
        (:func:`segment_hand`'s; :meth:`track` gives them from the fit of two frames before)."""
        t0 = time.perf_counter()
        seg = segment_hand(depth_m, self.camera, self._segment_config, colour, mask, self.backend.morphology,
                           hand_hint, look_for_held)  # fmt: skip
        return seg, (time.perf_counter() - t0) * 1e3

    def track_segmentation(self, seg: Segmentation, segment_ms: float = 0.0) -> FrameResult:
        """Track the hand in a frame segmented by :meth:`preprocess`."""
        if not seg.found:
            result = self.no_hand(seg.reason)
            result.timings_ms = {"segment": segment_ms}
            return result
        result = self.track_points(seg.points, seg.normals, seg)
        result.timings_ms = {"segment": segment_ms, **result.timings_ms}
        return result

    def no_hand(self, reason: str = "") -> FrameResult:
        """Record a frame without a hand (status ``no-hand``; the estimate is kept). The next
        frame with a hand is fitted by the search (see ``TrackerConfig.reacquire``)."""
        self.frames_without_hand += 1
        if self._other is not None:  # (it searches when the hand is back, as this one does)
            self._other.no_hand(reason)
        return FrameResult(self._estimate(), Status.NO_HAND, reason, hand=self.model.handedness)

    def skip(self, reason: str) -> FrameResult:
        """Record a frame that could not be read (status ``skipped``): nothing changes."""
        return FrameResult(self._estimate(), Status.SKIPPED, reason, hand=self.model.handedness)

    def _estimate(self) -> np.ndarray:
        return self.theta.copy() if self.theta is not None else np.full(N_PARAMS, np.nan)

    def track_points(
        self, points: np.ndarray, normals: np.ndarray | None = None, segmentation: Segmentation | None = None
    ) -> FrameResult:
        """Track from already segmented target points (k, 3) with optional normals (k, 3); the
        fit monitor judges the fit where the ``segmentation`` they came from (its depth image
        and hand mask) is given, and then the handedness check runs
        (``TrackerConfig.hand_evidence_frames``)."""
        points = check_points(points)
        normals = check_normals(normals, len(points))
        returning = self.theta is not None and self.frames_without_hand > 0
        result = self._track_hand(points, normals, segmentation)
        if result.check is not None and self.hand_evidence is not None:
            result = self._check_hand(result, points, normals, segmentation, returning)
        result.hand = self.model.handedness
        if self.config.visibility and segmentation is not None and segmentation.depth_m is not None:
            t0 = time.perf_counter()
            if self._visibility_monitor is None:
                self._visibility_monitor = self.monitor or FitMonitor(self.camera)
            result.visibility = visibility(self._visibility_monitor, self.model, result.theta, segmentation.depth_m,
                                           segmentation.mask, points, self.config.unexplained_distance_m)  # fmt: skip
            result.timings_ms["visibility"] = (time.perf_counter() - t0) * 1e3
        return result

    def _check_hand(self, result: FrameResult, points, normals, segmentation, returning: bool) -> FrameResult:
        """The handedness check of a judged frame (:mod:`handik.tracker.handedness`): a window
        opens on the first frame with a hand, on one back after frames without a hand (the votes
        start again) and, while the votes are undecided, on a re-initialised one; during it the
        other hand's tracker fits the frame too, and with ``auto`` the hand with more votes
        reports it. A fixed hand with fewer votes is ``suspect``."""
        cfg, evidence = self.config, self.hand_evidence
        if returning:
            evidence.reset()
        # while the votes are undecided, a re-initialised frame checks again, at most once per
        # window length (where tracking is hard the search runs on many frames; the check would
        # double their cost). Decided votes stand until the hand leaves the view: a window opened
        # where this hand's tracker has just found the hand again by its search is no fair test
        # (the other's search from scratch fails where this one, starting also from its last
        # pose, finds a fit that passes), and a hand does not change while it stays in view.
        recheck = (result.status == Status.REINITIALISED and evidence.since_window >= cfg.hand_window_frames
                   and evidence.leader() is None)  # fmt: skip
        if returning or (not evidence.open and (self._hand_unchecked or recheck)):
            self._hand_unchecked = False
            evidence.open_window()
            self._other = self._other or self._other_hand_tracker()
        if self._other is not None:
            t0 = time.perf_counter()
            other = self._other.track_points(points, normals, segmentation)
            evidence.add({self.model.handedness: self._hand_check(result, points, normals, segmentation),
                          self._other.model.handedness: self._other._hand_check(other, points, normals,
                                                                                segmentation)})  # fmt: skip
            if cfg.hand == "auto" and evidence.leader() == self._other.model.handedness:
                self._swap_hands()
                result, other = other, result
            result.timings_ms["hand"] = (time.perf_counter() - t0) * 1e3
            if not evidence.open:
                self._other = None
        else:
            evidence.tick()
        leader = evidence.leader()
        if leader is not None and leader != self.model.handedness:
            why = f"a {leader} hand fits better ({evidence.describe(leader)}): track it as a {leader} hand"
            result.status = Status.SUSPECT
            result.reason = why if not result.reason else f"{result.reason}; {why}"
        return result

    def _hand_check(self, result: FrameResult, points, normals, segmentation: Segmentation | None) -> FitCheck | None:
        """The verdict a handedness vote compares: the better of the reported fit's and its
        full-DoF refinement's (for ``pca``, which has none, a refinement made here). A hard
        subspace estimate is held back by its subspace, while the other hand's tracker fits its
        first frames by the full-DoF search: on a flat open hand seen from the front (nearly
        mirror-symmetric) the estimate of the right hand scored 0.05-0.06 against the left
        hand's search fits' 0.02-0.05, and every frame of the benchmark became ``suspect`` with
        the ``adaptive`` method."""
        view, check = self._view(segmentation), result.check
        if check is None or view is None or not result.has_hand:
            return check
        refined = result.refined_theta
        if refined is None and self.config.method not in FULL_SPACE_METHODS:
            refined = self.refiner.solve(points, result.theta, normals, silhouette=self._silhouette,
                                         objects=self._objects).theta  # fmt: skip
        if refined is None or np.array_equal(refined, result.theta):
            return check
        full = self.monitor.check(self.model, refined, *view)
        return full if full.score < check.score else check

    def _other_hand_tracker(self) -> Tracker:
        """A tracker of the mirrored hand (its current size) for a handedness window: the same
        settings without a check of its own, the adaptive model learned so far, the hand-size
        calibration as far as it got (one still to come is done by it too)."""
        cfg = replace(self.config, hand=None, hand_scale=None, hand_evidence_frames=0, visibility=False)
        other = Tracker(self.model.mirrored(), self.camera, self._synergy, cfg, backend=self.backend)
        if self.adaptive is not None:
            other.adaptive = copy.deepcopy(self.adaptive)
        other.calibration = self.calibration
        # (theta stays None: it fits its first frame by the search, which also starts from this
        # hand's last good posture)
        other.last_good_theta = None if self.last_good_theta is None else self.last_good_theta.copy()
        return other

    def _swap_hands(self) -> None:
        """Track on with the other hand's tracker's state (its model, solvers, estimate, adaptive
        model, calibration) and leave this one's in it: the hand tracked so far is now the one
        checked. The settings and the check's own state stay where they are."""
        other = self._other
        mine = {k: v for k, v in vars(self).items() if k not in _HAND_CHECK_STATE}
        theirs = {k: v for k, v in vars(other).items() if k not in _HAND_CHECK_STATE}
        vars(self).update(theirs)
        vars(other).update(mine)

    def _track_hand(
        self, points: np.ndarray, normals: np.ndarray | None, segmentation: Segmentation | None
    ) -> FrameResult:
        """:meth:`track_points` with this tracker's hand, without the handedness check."""
        cfg = self.config
        calibrating = self.calibrating
        if calibrating and not self._calibration_frames:
            self._calibration_start = None if self.theta is None else self.theta.copy()
        # frames tracked before the hand size is known must not teach the adaptive model
        result = self._track(points, normals, segmentation, learn=not calibrating)
        if calibrating and result.status.trusted:
            start = result.refined_theta if result.refined_theta is not None else result.theta
            self._calibration_frames.append(
                (np.array(points), None if normals is None else np.array(normals), start, segmentation)
            )
            if len(self._calibration_frames) == cfg.calibrate_frames:
                t0 = time.perf_counter()
                result = self._calibrate()
                result.timings_ms["calibrate"] = (time.perf_counter() - t0) * 1e3
        return result

    def _search(self, points: np.ndarray, normals: np.ndarray | None, starts=(), view=None, failed=False) -> list:
        """Fits by the search of :mod:`handik.solve.initialise`: from the posture database's
        mean, the flat hand and the last good posture, plus ``starts`` (26,) fitted as given.
        The search runs in the full space whatever the method (a synergy subspace that cannot
        yet express the posture sends it into wrong poses). For ``full``: ``[its fit]``; for a
        subspace method: ``[the subspace fit from its result, its fit]`` (the second one is
        a hypothesis when the subspace cannot express the posture). With the monitor's ``view``
        the search keeps the fit the monitor scores best among those that explain the points
        about as well as the closest. ``failed``: the tracked fit failed the monitor (then the
        finger search of ``search_finger_rounds`` runs too)."""
        guess = self._fixed.mean[N_POSE:].copy() if self._fixed is not None else self.synergy.mean_.copy()
        postures = [guess, np.zeros_like(guess)]
        if self.last_good_theta is not None:
            postures.append(self.last_good_theta[N_POSE:])
        score = None if view is None else (lambda theta: self.monitor.check(self.model, theta, *view).score)
        search, seen, cfg = self.config.search, None, self.config
        if self._reappearing():  # (a fit from scratch: the posture is a guess; search it finger by finger)
            search = replace(search, finger_rounds=cfg.reacquire_finger_rounds)
        elif failed and self.theta is not None and cfg.search_finger_rounds:  # (only digits the camera sees move)
            search = replace(search, finger_rounds=cfg.search_finger_rounds)
            # (digit d is part 1 + d of visibility.PARTS: the palm comes first)
            seen = lambda theta, digits: bool(  # noqa: E731
                np.all(part_point_shares(self.model, theta, points, cfg.unexplained_distance_m)[1 + np.array(digits)]
                       >= cfg.finger_seen_share)
            )  # fmt: skip
        found = initialise(
            self.initialiser, points, np.array(postures), normals, Subspace.full(), starts, search, self.screener,
            score, seen,
        )  # fmt: skip
        if self._silhouette is not None:  # (the search's fits are of the data term alone)
            polished = self.refiner.solve(points, found.fit.theta, normals, silhouette=self._silhouette,
                                          objects=self._objects)  # fmt: skip
            polished.iterations += found.fit.iterations
            found = replace(found, fit=polished)
        if self.config.method in FULL_SPACE_METHODS:
            return [found.fit]
        fit = self.solver.solve(points, found.fit.theta, normals, subspace=self.subspace())
        fit.iterations += found.fit.iterations
        return [fit, found.fit]

    def _track(
        self, points: np.ndarray, normals: np.ndarray | None, seg: Segmentation | None = None, learn: bool = True
    ) -> FrameResult:
        cfg = self.config
        if not cfg.use_normals:
            normals = None
        view = self._view(seg)
        self._silhouette = self._silhouette_of(seg)
        self._objects = _held_capsules(seg)
        t0 = time.perf_counter()
        status, reason, searched = Status.OK, "", True
        if self.theta is None:
            fits = self._search(points, normals, view=view)
            status = Status.INITIALISED
        elif self.frames_without_hand and cfg.reacquire:
            # the hand may come back anywhere: search, and also start from where it left
            fits = self._search(points, normals, starts=[self.last_good_theta], view=view)
            status, reason = Status.REINITIALISED, f"back after {self.frames_without_hand} frames without a hand"
            self.frames_since_return = -1
        else:
            searched = False
            sil, prior = self._silhouette, self._prior()
            fits = [self.solver.solve(points, self.theta, normals, self.subspace(), silhouette=sil, prior=prior,
                                      previous=self.theta, objects=self._objects)]  # fmt: skip
            why = self._lost(fits[0], points) if cfg.reinitialise and view is None else ""
            if (
                why
                and cfg.method not in FULL_SPACE_METHODS
                and not self._lost(self.refiner.solve(points, fits[0].theta, normals), points)
            ):
                why = ""  # the subspace cannot express the posture, but the pose is right
            if why:
                searched = True
                again = self._search(points, normals, starts=[self.last_good_theta])[0]
                if again.mean_distance_m < fits[0].mean_distance_m:
                    fits, status = [again], Status.REINITIALISED
                else:
                    status = Status.LOST
                reason = why
        self.frames_without_hand = 0
        t1 = time.perf_counter()
        first = [self._hypothesis(f, points, normals, view, k > 0) for k, f in enumerate(fits)]
        best = self._best(first)
        t2 = time.perf_counter()
        if view is not None and not searched:
            if best.check.doubtful and cfg.method not in FULL_SPACE_METHODS:
                best, why = self._full_dof_instead(best, points, normals, view)
                reason = why or reason
            due = cfg.search_every and self.frames_since_search + 1 >= cfg.search_every
            if best.check.doubtful or due:
                searched = True
                found, why = self._search_instead(best, points, normals, view)
                if found is not best:
                    best, status, reason = found, Status.REINITIALISED, why
        t3 = time.perf_counter()
        if best.check is not None and not best.check.passed:
            status = Status.SUSPECT
            reason = (
                best.check.reason if not reason or reason == best.check.reason else f"{reason}; {best.check.reason}"
            )
        self.frames_since_search = 0 if searched else self.frames_since_search + 1
        if self.frames_since_return is not None:
            self.frames_since_return += 1
        # the adaptive model learns from trusted fits only: tracked ones, and re-acquired ones the
        # monitor passed (without it, a re-acquired fit may be wrong: it does not teach)
        teaches = status == Status.OK or (status == Status.REINITIALISED and best.check is not None)
        adapted = False
        if self.adaptive is not None and teaches and learn:
            rejected = self.adaptive.n_rejected_
            self.adaptive.partial_fit(best.refined[N_POSE:])
            adapted = self.adaptive.n_rejected_ == rejected
        t4 = time.perf_counter()
        self.theta = best.theta.copy()
        if status.trusted:
            self.last_good_theta = best.theta.copy()
        first_check_ms = sum(h.check_ms for h in first)
        timings = {"track": (t1 - t0) * 1e3, "refine": (t2 - t1) * 1e3 - first_check_ms, "adapt": (t4 - t3) * 1e3}
        if view is not None:
            timings["monitor"] = first_check_ms
            timings["recover"] = (t3 - t2) * 1e3
        return FrameResult(
            theta=best.theta,
            status=status,
            reason=reason,
            constraint_error_mm=best.error_m * 1e3,
            iterations=best.iterations,
            timings_ms=timings,
            n_points=len(points),
            refined_theta=best.refined,
            adapted=adapted,
            check=best.check,
        )

    def _full_dof_instead(self, best: _Hypothesis, points, normals, view) -> tuple[_Hypothesis, str]:
        """A doubtful subspace estimate ``best`` against its full-DoF refinement and a full-DoF
        fit from the previous frame (both: a refinement of a wrong subspace estimate can pass the
        monitor while far worse; the fit from the previous frame is refined once more): the
        subspace may not express the posture while the hand is not lost. ``(the hypothesis the
        monitor scores best, the reason where it is not best)``."""
        refit = self.refiner.solve(points, self.theta, normals, silhouette=self._silhouette, objects=self._objects)
        full = [self._hypothesis(refit, points, normals, None, True)]
        if best.refined is not None:
            full.insert(0, best.refined_hypothesis())
        alternative = self._best([self._judged(h, view) for h in full])
        if alternative.check.score >= best.check.score:
            return best, ""
        c = best.check
        return alternative, (f"the subspace estimate was doubtful ({c.free_space:.0%} of the model in free space, "
                             f"{c.unexplained:.0%} of the hand unexplained): its full-DoF pose reported")  # fmt: skip

    def _reappearing(self) -> bool:
        """Whether this frame is the first back after frames without a hand, or one of the
        ``settle_frames`` after it: a search there (on a frame the monitor doubts) is part of
        the re-acquisition and searches the posture finger by finger too. Not the first frame
        with a hand: there the handedness check's other hand starts by the search too, and a
        posture search of its fit alone made the mirrored hand outscore a ``pca`` estimate of
        the right one."""
        if self.theta is None:
            return False
        if self.frames_without_hand:
            return True
        return self.frames_since_return is not None and self.frames_since_return < self.config.settle_frames

    def _search_instead(self, best: _Hypothesis, points, normals, view) -> tuple[_Hypothesis, str]:
        """The from-scratch search's hypotheses against ``best``, never a worse one: a doubtful
        ``best`` gives way to any that scores lower, a passing one (the background search) only
        to one lower by ``search_margin``. ``(the hypothesis kept, why best gave way)``."""
        starts = [best.theta] + ([self.last_good_theta] if self.last_good_theta is not None else [])
        fits = self._search(points, normals, starts=starts, view=view, failed=not best.check.passed)
        again = self._best([self._hypothesis(f, points, normals, view, k > 0) for k, f in enumerate(fits)])
        margin = 0.0 if best.check.doubtful else self.config.search_margin
        if again.check.score >= best.check.score - margin:
            return best, ""
        if best.check.reason:
            return again, best.check.reason
        if best.check.doubtful:
            return again, f"doubtful: {best.check.free_space:.0%} of the model in free space"
        return again, "the background search found a better fit"

    def _judged(self, hypothesis: _Hypothesis, view) -> _Hypothesis:
        """``hypothesis`` with the monitor's verdict on its reported pose (set if not yet)."""
        if hypothesis.check is None:
            hypothesis.check = self.monitor.check(self.model, hypothesis.theta, *view)
        return hypothesis

    @staticmethod
    def _best(hypotheses: list) -> _Hypothesis:
        """The hypothesis of a frame the monitor's score prefers (the first one without the
        monitor, or on a tie)."""
        if hypotheses[0].check is None:
            return hypotheses[0]
        return min(hypotheses, key=lambda h: h.check.score)

    def _prior(self) -> Subspace | None:
        """``adaptive-soft``'s soft prior: the adaptive subspace (None for the other methods)."""
        return self.adaptive_subspace() if self.config.method == "adaptive-soft" else None

    def _silhouette_of(self, seg: Segmentation | None) -> SilhouetteMap | None:
        """The silhouette term's map of ``seg`` (:meth:`SilhouetteMap.around_hand`, on the fit
        monitor's grid of every ``width / 160``-th pixel); None where the term is off or there
        is no image."""
        weights = self.config.term_weights()
        image_terms = weights["silhouette_weight"] > 0 or weights["free_space_weight"] > 0
        if not image_terms or seg is None or not seg.found or seg.depth_m is None:
            return None
        c = self.camera
        return SilhouetteMap.around_hand(seg.depth_m, seg.mask, (c.fx, c.fy, c.cx, c.cy), max(c.width // 160, 1))

    def _view(self, seg: Segmentation | None):
        """``(depth_m, hand mask, held object)`` the monitor judges a fit by, or None (no
        monitor, no image)."""
        if self.monitor is None or seg is None or seg.depth_m is None:
            return None
        return seg.depth_m, seg.mask, seg.held_object

    def _hypothesis(self, fit, points: np.ndarray, normals: np.ndarray | None, view, full: bool = False):
        """A fit made a frame's result: refined (``pca-refine``, ``adaptive``) and judged by the
        monitor (the pose reported). ``full``: a full-DoF fit offered to a subspace method
        (reported as it is: its refinement is itself)."""
        theta, iterations, refined, error_m = fit.theta, fit.iterations, None, fit.mean_distance_m
        refined_error_m = error_m
        if self.config.method == "adaptive-soft":
            refined, refined_error_m = theta, error_m  # (a full-DoF fit: what the adaptive model learns from)
        elif self.config.method in ("pca-refine", "adaptive"):
            refinement = self.refiner.solve(points, theta, normals, silhouette=self._silhouette, objects=self._objects)
            refined, refined_error_m = refinement.theta, refinement.mean_distance_m
            iterations += refinement.iterations
            if self.config.method == "pca-refine" or full:
                theta, error_m = refined, refined_error_m
        check, ms = None, 0.0
        if view is not None:
            t0 = time.perf_counter()
            check = self.monitor.check(self.model, theta, *view)
            ms = (time.perf_counter() - t0) * 1e3
        return _Hypothesis(theta, refined, error_m, refined_error_m, iterations, check, ms)

    def _calibrate(self) -> FrameResult:
        """Fit the hand's scale to the buffered frames, switch to it, and track those frames
        again with it from where they started (so the state goes on as if the size had been
        known from the start); returns the last frame's result."""
        frames, self._calibration_frames = self._calibration_frames, []
        points = [f[0] for f in frames]
        thetas = np.array([f[2] for f in frames])
        self.calibration = calibrate_scale(self.model, points, thetas, self.config.calibration, self.backend.loop)
        self.set_model(self.model.with_scale(self.calibration.scale))
        start = self._calibration_start if self._calibration_start is not None else self.calibration.thetas[0]
        self.theta, self.last_good_theta, self.frames_without_hand = start.copy(), start.copy(), 0
        for p, n, _, seg in frames:
            result = self._track(p, n, seg)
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
        angle = float(np.degrees(angle_between(self.theta[3:6], fit.theta[3:6])))
        if angle > cfg.max_jump_deg:
            return f"the hand turned {angle:.0f} degrees"
        return ""


@dataclass
class _Hypothesis:
    """One fit of a frame as it would be reported: ``theta`` (26,), its full-DoF ``refined``
    pose or None, the mean data distances of both (``error_m``, ``refined_error_m``, m), the
    Gauss-Newton ``iterations``, the monitor's verdict on ``theta`` (``check``, None without it) and its cost (ms)."""

    theta: np.ndarray
    refined: np.ndarray | None
    error_m: float
    refined_error_m: float
    iterations: int
    check: FitCheck | None
    check_ms: float

    def refined_hypothesis(self) -> _Hypothesis:
        """This fit with its refinement reported (not yet judged: ``check`` None)."""
        return _Hypothesis(self.refined, self.refined, self.refined_error_m, self.refined_error_m, self.iterations,
                           None, 0.0)  # fmt: skip


# what a handedness swap leaves in place (Tracker._swap_hands): the settings and the check's state
_HAND_CHECK_STATE = ("config", "hand_evidence", "_other", "_hand_unchecked", "_visibility_monitor")


def _no_directions(synergy: SynergyModel) -> SynergyModel:
    """The synergy model's mean posture alone, an empty anchor (learning from scratch)."""
    return SynergyModel(synergy.mean_, np.zeros((0, N_POSTURE)), np.zeros(0), synergy.total_variance_,
                        synergy.n_samples_, synergy.source)  # fmt: skip


def available_cores() -> int:
    """The CPU cores this process may run on (its affinity where the system reports it)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # (macOS, Windows)
        return os.cpu_count() or 1


AUTO_MIN_FRAMES = 60  # a shorter source is tracked on one core by auto_threads: the worker takes a second to start


def auto_threads(n_frames: int | None = None) -> int:
    """The :meth:`Tracker.track` threads for this machine: 2 (segmentation in a worker process
    beside the tracking) where the process has two cores or more and the source has at least
    :data:`AUTO_MIN_FRAMES` frames (``n_frames`` None: a live camera, or not known), else 1."""
    if n_frames is not None and n_frames < AUTO_MIN_FRAMES:
        return 1
    return 2 if available_cores() >= 2 else 1


def _as_frame(index: int, item) -> Frame | None:
    """``item`` of :meth:`Tracker.track`'s frames as a :class:`Frame` (None: already segmented)."""
    if isinstance(item, Segmentation):
        return None
    return item if isinstance(item, Frame) else Frame(index, item)


def _answered(item, frame: Frame | None, worker: SegmentWorker):
    """``item``, or where the worker has the frame its answer as :meth:`Tracker._segmented` gives it."""
    if frame is None:
        return item
    segmentation, ms = worker.result()
    return (frame.index, frame.source_frame), segmentation, ms, ""


@contextmanager
def _one_numba_thread():
    """numba's parallel loops held to one thread (the other core segments)."""
    import numba

    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(previous)


def _held_capsules(seg: Segmentation | None):
    """The object held in the hand in ``seg`` as the IK's fixed capsules (``objects`` of
    :meth:`handik.solve.ik.IKSolver.solve`, :meth:`handik.preprocess.held.Primitive.capsule`);
    None without one."""
    if seg is None or seg.held_object is None:
        return None
    start, end, radius = seg.held_object.capsule()
    return start[None], end[None], np.array([radius])
