"""Track a frame source into outputs (the library side of ``handik track``).

The source is anything :func:`handik.sensor.sources.open_source` opens: a recording folder, a
``.npz`` depth stack, a RealSense ``.bag``/``.db3`` recording or a live ``realsense://`` camera.
Every frame's row of the CSV is written (and flushed) as soon as it is done, so an interrupted
run keeps every finished frame; Ctrl-C ends a run cleanly (that is how a live run stops), and so
do SIGTERM and SIGHUP under :func:`handik.stop.stop_signals`, which also hold a signal back until
the frame being written is in every output.
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from handik.evaluate.metrics import summarise
from handik.hand.keypoints import keypoints
from handik.hand.layout import N_KEYPOINTS
from handik.hand.model import HandModel
from handik.io.results import FrameCSVWriter
from handik.preprocess.segment import SegmentConfig
from handik.run.sinks import FrameSink, KeypointCSVSink, UDPSink
from handik.sensor.frames import Frame, FrameSource
from handik.sensor.sources import open_source
from handik.stop import Stopped, deferred, finishing
from handik.synergy.pca import SynergyModel
from handik.tracker import FrameResult, Status, Tracker, TrackerConfig
from handik.tracker.monitor import MonitorConfig


def tracker_config(
    method: str = "adaptive-soft",
    components: int | None = None,
    correctives: int = 3,
    points: int = 256,
    *,
    reinitialise: bool = True,
    hand_scale: float | None = None,
    calibrate_frames: int = 0,
    reacquire: bool = True,
    monitor: bool = True,
    search_every: int = 0,
    working_width: int = 0,
    hand: str | None = None,
    finger_search: int = 0,
    held: bool = True,
) -> TrackerConfig:
    """The tracker's settings as ``handik track`` makes them from its options (and ``handik
    batch track`` for every recording): ``components`` None is 6 for the ``pca`` methods, else 3;
    ``monitor`` the default :class:`MonitorConfig` or off; ``finger_search``
    :attr:`TrackerConfig.search_finger_rounds`; ``working_width`` the segmentation's
    (pixels, 0: full resolution); ``held`` whether it looks for objects held in the hand
    (:attr:`SegmentConfig.held`); ``hand`` right, left or auto (None: auto with the monitor,
    measured no worse than the right hand on right hands, docs/recovery.md; else the model's own)."""
    if hand is None and monitor:
        hand = "auto"
    if hand == "auto" and not monitor:
        raise ValueError("--hand auto picks the hand by the fit monitor; it cannot run with --no-monitor")
    if components is None:
        components = 6 if method in ("pca", "pca-refine") else 3
    segment = SegmentConfig(working_width=working_width)
    segment = segment if held else replace(segment, held=None)
    return TrackerConfig(method=method, n_components=components, n_correctives=correctives, n_points=points,
                         reinitialise=reinitialise, hand_scale=hand_scale, calibrate_frames=calibrate_frames,
                         reacquire=reacquire, monitor=MonitorConfig() if monitor else None,
                         search_every=search_every, segment=segment,
                         hand=hand, search_finger_rounds=finger_search)  # fmt: skip


@dataclass
class TrackingRun:
    """Results of :func:`track_source`.

    Attributes
    ----------
    source : FrameSource
        What was tracked (closed by the time the run returns).
    model : HandModel
    config : TrackerConfig
    results : list of FrameResult
        One per frame, skipped frames included (status ``skipped``), without their points.
    tracking_seconds : float
        Time spent in the tracker's stages (the sum of the results' ``timings_ms``; reading
        and writing excluded).
    interrupted : bool
        The run was ended by Ctrl-C (KeyboardInterrupt), or by SIGTERM or SIGHUP under
        :func:`handik.stop.stop_signals` (as ``handik track`` runs it).
    stop_signal : str or None
        Which of them ended it: ``"SIGINT"`` (also for a KeyboardInterrupt raised otherwise),
        ``"SIGTERM"``, ``"SIGHUP"``.
    source_error : str or None
        Why the source stopped delivering frames before its end (a camera unplugged), if it did.
    tracker : Tracker
    """

    source: FrameSource
    model: HandModel
    config: TrackerConfig
    results: list[FrameResult] = field(default_factory=list)
    tracking_seconds: float = 0.0
    interrupted: bool = False
    stop_signal: str | None = None
    source_error: str | None = None
    tracker: Tracker | None = field(default=None, repr=False)
    threads: int = 1

    def frame_ms(self, result: FrameResult) -> float:
        """A frame's share of the run's time (ms): its stages added up, or with two threads the
        longer of its segmentation (done beside the previous frame's tracking) and the rest."""
        timings = result.timings_ms
        total = sum(timings.values())
        if self.threads == 2:
            segment = timings.get("segment", 0.0)
            return max(segment, total - segment)
        return total

    @property
    def not_calibrated(self) -> str:
        """Why the hand's size was asked to be calibrated and was not ("" where it was, or was not asked)."""
        tracker = self.tracker
        if tracker is None or not tracker.calibrating:
            return ""
        return (f"the hand's size was not calibrated: {tracker.calibration_progress} of the "
                f"{self.config.calibrate_frames} frames with a hand it needs were tracked")  # fmt: skip

    @property
    def first_frame_ms(self) -> float:
        """The tracker's time on the first frame (ms; it loads the compiled kernels from numba's
        cache and, without a first pose given, finds the hand from scratch); NaN without frames."""
        return self.frame_ms(self.results[0]) if self.results else float("nan")

    @property
    def fps_warm(self) -> float:
        """Frames per second of the tracker's stages (segmentation included) over every frame
        after the first (:attr:`first_frame_ms`; each frame's :meth:`frame_ms`); NaN with fewer
        than two frames."""
        seconds = sum(self.frame_ms(r) for r in self.results[1:]) / 1e3
        return (len(self.results) - 1) / seconds if seconds > 0 else float("nan")

    @property
    def other_hand(self) -> str:
        """The hand the handedness check prefers where it is not the one tracked (a fixed hand
        the evidence is against: its frames are ``suspect``), else ``""``."""
        evidence = None if self.tracker is None else self.tracker.hand_evidence
        leader = None if evidence is None else evidence.leader()
        return leader if leader is not None and leader != self.tracker.model.handedness else ""

    @property
    def skipped(self) -> list[tuple[int, str]]:
        """``(frame, why)`` of the frames that could not be read (the frame as its source names
        it, as in the CSV)."""
        return [(r.source_frame, r.reason) for r in self.results if r.status == Status.SKIPPED]

    def summary(self) -> dict:
        """Frames, fps, mean errors (joint errors too when the source has ground truth).

        ``fps`` is over every frame, ``fps_warm`` over those after the first (which loads the
        kernels, ``first_frame_ms``); both count the tracker's stages, segmentation included,
        not reading the source or writing the outputs. Which hand: ``hand`` (the one tracked at the
        end), ``frames_by_hand``, ``hand_votes`` (the handedness check's,
        :mod:`handik.tracker.handedness`) and ``other_hand_fits_better`` where the check is against
        the hand tracked."""
        ok = [i for i, r in enumerate(self.results) if r.has_hand]
        statuses = [r.status.value for r in self.results]
        info = {
            "recording": self.source.name,
            "source": self.source.kind,
            "method": self.config.method,
            "frames": len(self.results),
            "frames_with_hand": len(ok),
            "frames_by_status": {s: statuses.count(s) for s in sorted(set(statuses))},
            "fps": len(self.results) / self.tracking_seconds if self.tracking_seconds > 0 else float("nan"),
            "fps_warm": self.fps_warm,
            "first_frame_ms": self.first_frame_ms,
            "threads": self.threads,
            "constraint_error_mm": float(np.mean([self.results[i].constraint_error_mm for i in ok])) if ok else None,
        }
        hands = [r.hand for r in self.results if r.has_hand]
        info["frames_by_hand"] = {h: hands.count(h) for h in sorted(set(hands))}
        if self.tracker is not None:
            info["hand"] = self.tracker.model.handedness  # at the end (auto: the hand chosen)
            if self.tracker.hand_evidence is not None:
                info["hand_votes"] = dict(self.tracker.hand_evidence.votes)
            if self.other_hand:
                info["other_hand_fits_better"] = self.other_hand
            info["hand_scale"] = self.tracker.model.scale  # after calibration, the calibrated one
            if self.tracker.calibration is not None:
                info["calibrated_scale"] = self.tracker.calibration.scale
            elif self.not_calibrated:
                info["not_calibrated"] = self.not_calibrated
        if self.interrupted:
            info["interrupted"] = True
            info["stop_signal"] = self.stop_signal
        if self.source_error is not None:
            info["source_error"] = self.source_error
        if self.skipped:
            info["skipped"] = [{"frame": i, "reason": why} for i, why in self.skipped]
        truth = self.source.ground_truth
        if truth is not None and ok:
            theta = np.array([self.results[i].theta for i in ok])
            rows = [self.results[i].frame for i in ok]
            constraint = np.array([self.results[i].constraint_error_mm for i in ok])
            errors = summarise(self.model, theta, truth[rows], constraint).to_dict()
            info["frames_evaluated"] = errors.pop("frames")  # (not to replace the count of every frame)
            info.update(errors)
        return info


def track_source(
    source: FrameSource | str | Path,
    out_csv: str | Path,
    config: TrackerConfig | None = None,
    *,
    model: HandModel | None = None,
    synergy: SynergyModel | None = None,
    init: str = "auto",
    progress: Callable[[int, int | None], None] | None = None,
    keypoints_csv: str | Path | None = None,
    stream: str | None = None,
    max_frames: int | None = None,
    ground_truth: str | Path | np.ndarray | None = None,
    sinks: Sequence[FrameSink] = (),
    threads: int = 1,
) -> TrackingRun:
    """Track every frame of ``source`` (a :class:`FrameSource`, or a spec for :func:`open_source`).

    Parameters
    ----------
    out_csv : path
        Per-frame CSV (:data:`handik.io.results.FRAME_COLUMNS`), a row flushed per frame.
    config : TrackerConfig, optional
        The tracker's settings (default: the adaptive method with lost frames re-initialised,
        as ``handik track`` runs it).
    model, synergy : optional
        The hand model (default :meth:`HandModel.default`) and the synergy model the subspaces
        come from (default :meth:`SynergyModel.default`).
    init : {"auto", "ground-truth", "automatic"}
        First-frame pose: the ground truth's first row (``auto``: where the source has one),
        or found from the point cloud.
    progress : callable, optional
        ``progress(done, total)`` after each frame; ``total`` is None for a live camera or a
        recording of unknown length.
    keypoints_csv, stream : optional
        The 21 keypoints per frame to a CSV; one JSON message per frame to ``udp://HOST:PORT``.
    max_frames : int, optional
        Stop after this many frames (a live camera otherwise runs until Ctrl-C).
    ground_truth : path of a theta CSV, or ndarray (n, 26), optional
        Attached to a source opened from a spec (see :func:`open_source`).
    sinks : sequence of FrameSink
        Further per-frame outputs (see :mod:`handik.run.sinks`); closed at the end of the run.
    threads : {1, 2}
        :meth:`Tracker.track`'s: 2 segments the next frame while the current one is tracked
        (``handik track --threads``; ``auto`` is :func:`handik.tracker.pipeline.auto_threads`);
        the results are the same, and :meth:`TrackingRun.frame_ms` counts the overlap.
    """
    opened = not isinstance(source, FrameSource)
    if opened:
        source = open_source(source, ground_truth)
    elif ground_truth is not None:
        raise ValueError("ground_truth is for a source given as a spec; attach it to the FrameSource instead")
    sinks = list(sinks)
    try:
        model = model or HandModel.default()
        config = config or TrackerConfig(reinitialise=True)
        if max_frames is not None and max_frames < 0:
            raise ValueError(f"max_frames must be 0 or more, got {max_frames}")
        total = source.length if max_frames is None or source.length is None else min(source.length, max_frames)
        if total is not None and config.calibrate_frames > total:
            raise ValueError(f"{source.name}: the hand's size is to be calibrated on {config.calibrate_frames} "
                             f"frames with a hand, but only {total} frames are to be tracked")  # fmt: skip
        initial = None
        if init == "ground-truth" or (init == "auto" and source.ground_truth is not None):
            if source.ground_truth is None:
                raise ValueError(f"{source.name}: --init ground-truth but the source has no ground truth")
            initial = source.ground_truth[0]
        tracker = Tracker(model, source.camera, synergy, config, initial_theta=initial)
        run = TrackingRun(source, model, config, tracker=tracker, threads=threads)
        for sink in sinks:  # sinks that draw or export the hand follow the tracker's model (its size)
            if hasattr(sink, "bind"):
                sink.bind(tracker)
        # outputs besides the CSV (the BVH and the viewer come in as ``sinks``)
        if keypoints_csv is not None:
            sinks.append(KeypointCSVSink(keypoints_csv))
        if stream is not None:
            sinks.append(UDPSink(stream))
        taken: deque[Frame] = deque()
        delivered = iter(source)
        frames = _until_source_error(itertools.islice(delivered, max_frames), run, taken)
        with FrameCSVWriter(out_csv) as writer:
            results = tracker.track(frames, threads)
            try:
                for result in results:
                    with deferred():  # a stop signal waits until every output has this frame
                        frame = taken.popleft()  # one result per frame, in order
                        run.tracking_seconds += run.frame_ms(result) / 1e3
                        run.results.append(replace(result, points=None))
                        # a frame without a hand has no pose: empty cells (the BVH sink holds the last one)
                        shown = result.theta if result.has_hand else np.full_like(result.theta, np.nan)
                        error_mm = result.constraint_error_mm
                        hand = result.hand if result.has_hand else ""
                        writer.write(frame.source_frame, shown, result.status, result.reason, error_mm, hand,
                                     result.visibility)  # fmt: skip
                        if sinks:
                            finite = np.all(np.isfinite(shown))
                            kp = keypoints(tracker.model, shown) if finite else np.full((N_KEYPOINTS, 3), np.nan)
                            for sink in sinks:
                                sink.write(frame, result, kp)
                    if progress is not None:
                        progress(len(run.results), total)
            except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, SIGHUP: every finished frame is already written
                run.interrupted = True
                run.stop_signal = exc.name if isinstance(exc, Stopped) else "SIGINT"
            finally:  # the generators' clean-up (the source's) now, not when they are collected
                finishing()  # no frame is left to lose: a stop signal now waits for the outputs and the summary
                results.close()
                frames.close()
                if hasattr(delivered, "close"):
                    delivered.close()
        return run
    finally:
        _close_all(sinks, source if opened else None)


def _until_source_error(frames, run: TrackingRun, taken: deque) -> Iterator[Frame]:
    """``frames``, each remembered in ``taken`` until its result is written; a
    source that stops delivering (``OSError``: a camera unplugged) ends the run with every
    finished frame kept, the reason in ``run.source_error``."""
    try:
        for frame in frames:
            taken.append(frame)
            yield frame
    except OSError as exc:
        run.source_error = str(exc)


def _close_all(sinks, source) -> None:
    """Close every sink, then the source, even when one of them fails; raise the first error
    after all were tried (a run's own error, if any, is then its context)."""
    first = None
    for sink in sinks:
        try:
            sink.close()
        except Exception as exc:  # the others must still be closed
            first = first or exc
    if source is not None:
        try:
            source.close()
        except Exception as exc:
            first = first or exc
    if first is not None:
        raise first
