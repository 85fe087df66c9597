"""Track a frame source frame by frame (the library side of ``handik track``).

The source is anything :func:`handik.sensor.sources.open_source` opens: a recording folder, a
``.npz`` depth stack, a RealSense ``.bag``/``.db3`` recording or a live ``realsense://`` camera.
Every frame's row of the CSV is written (and flushed) as soon as it is done, so an interrupted
run keeps every finished frame; Ctrl-C ends a run cleanly (that is how a live run stops).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handik.evaluate.metrics import summarise
from handik.hand.keypoints import keypoints
from handik.hand.model import HandModel
from handik.io.results import FrameCSVWriter
from handik.io.sinks import FrameSink, KeypointCSVSink, UDPSink
from handik.sensor.sources import FrameSource, open_source
from handik.tracker import FrameResult, Tracker, TrackerConfig


@dataclass
class TrackingRun:
    """Results of :func:`track_source`.

    Attributes
    ----------
    source : FrameSource
        What was tracked (closed by the time the run returns).
    results : list of FrameResult
        One per frame, skipped frames included (status ``skipped``).
    tracking_seconds : float
        Time spent in the tracker (reading and writing excluded).
    skipped : list of (int, str)
        Frames that could not be read, and why.
    interrupted : bool
        The run was ended by Ctrl-C (KeyboardInterrupt).
    source_error : str or None
        Why the source stopped delivering frames before its end (a camera unplugged), if it did.
    """

    source: FrameSource
    model: HandModel
    config: TrackerConfig
    results: list[FrameResult] = field(default_factory=list)
    tracking_seconds: float = 0.0
    skipped: list[tuple[int, str]] = field(default_factory=list)  # (frame, why)
    interrupted: bool = False
    source_error: str | None = None
    tracker: Tracker | None = field(default=None, repr=False)

    @property
    def recording(self) -> FrameSource:  # the name of this attribute before there were other sources
        return self.source

    def summary(self) -> dict:
        """Frames, fps, mean errors (joint errors too when the source has ground truth)."""
        ok = [i for i, r in enumerate(self.results) if r.has_hand]
        info = {
            "recording": self.source.name,
            "source": self.source.kind,
            "method": self.config.method,
            "frames": len(self.results),
            "frames_with_hand": len(ok),
            "frames_by_status": {
                s: sum(r.status == s for r in self.results) for s in sorted({r.status for r in self.results})
            },
            "fps": len(self.results) / self.tracking_seconds if self.tracking_seconds > 0 else float("nan"),
            "constraint_error_mm": float(np.mean([self.results[i].constraint_error_mm for i in ok])) if ok else None,
        }
        if self.tracker is not None:
            info["hand_scale"] = self.tracker.model.scale  # after calibration, the calibrated one
            if self.tracker.calibration is not None:
                info["calibrated_scale"] = self.tracker.calibration.scale
        if self.interrupted:
            info["interrupted"] = True
        if self.source_error is not None:
            info["source_error"] = self.source_error
        if self.skipped:
            info["skipped"] = [{"frame": i, "reason": why} for i, why in self.skipped]
        truth = self.source.ground_truth
        if truth is not None and ok:
            theta = np.array([self.results[i].theta for i in ok])
            errors = summarise(
                self.model, theta, truth[ok], np.array([self.results[i].constraint_error_mm for i in ok])
            )
            info.update(errors.to_dict())
        return info


RecordingRun = TrackingRun  # the name before there were other sources


def track_source(
    source: FrameSource | str | Path,
    out_csv: str | Path,
    method: str = "adaptive",
    components: int | None = None,
    correctives: int = 3,
    points: int = 256,
    init: str = "auto",
    progress: Callable[[int, int | None], None] | None = None,
    model: HandModel | None = None,
    reinitialise: bool = True,
    keypoints_csv: str | Path | None = None,
    stream: str | None = None,
    *,
    max_frames: int | None = None,
    ground_truth: str | Path | np.ndarray | None = None,
    sinks: Sequence[FrameSink] = (),
    hand_scale: float | None = None,
    calibrate_frames: int = 0,
    reacquire: bool = True,
) -> TrackingRun:
    """Track every frame of ``source`` (a :class:`FrameSource`, or a spec for :func:`open_source`).

    Parameters
    ----------
    out_csv : path
        Per-frame CSV (:data:`handik.io.results.FRAME_COLUMNS`), a row flushed per frame.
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
        Further per-frame outputs (see :mod:`handik.io.sinks`); closed at the end of the run.
    hand_scale, calibrate_frames, reacquire :
        See :class:`handik.tracker.TrackerConfig`: the hand's global scale, calibrating it on
        the first frames, re-acquiring the hand by a search after frames without it.
    """
    opened = not isinstance(source, FrameSource)
    if opened:
        source = open_source(source, ground_truth)
    elif ground_truth is not None:
        raise ValueError("ground_truth is for a source given as a spec; attach it to the FrameSource instead")
    sinks = list(sinks)
    try:
        model = model or HandModel.default()
        if components is None:
            components = 6 if method in ("pca", "pca-refine") else 3
        config = TrackerConfig(
            method=method,
            n_components=components,
            n_correctives=correctives,
            n_points=points,
            reinitialise=reinitialise,
            hand_scale=hand_scale,
            calibrate_frames=calibrate_frames,
            reacquire=reacquire,
        )
        initial = None
        if init == "ground-truth" or (init == "auto" and source.ground_truth is not None):
            if source.ground_truth is None:
                raise ValueError(f"{source.name}: --init ground-truth but the source has no ground truth")
            initial = source.ground_truth[0]
        tracker = Tracker(model, source.camera, config=config, initial_theta=initial)
        run = TrackingRun(source, model, config, tracker=tracker)
        for sink in sinks:  # sinks that draw or export the hand follow the tracker's model (its size)
            if hasattr(sink, "bind"):
                sink.bind(tracker)
        # outputs besides the CSV (the BVH and the viewer come in as ``sinks``)
        if keypoints_csv is not None:
            sinks.append(KeypointCSVSink(keypoints_csv))
        if stream is not None:
            sinks.append(UDPSink(stream))
        total = source.length if max_frames is None or source.length is None else min(source.length, max_frames)
        with FrameCSVWriter(out_csv) as writer:
            frames = iter(source)
            try:
                while max_frames is None or len(run.results) < max_frames:
                    try:
                        frame = next(frames)
                    except StopIteration:
                        break
                    except OSError as exc:  # a camera stopped delivering: end the run, keep what is done
                        run.source_error = str(exc)
                        break
                    result, points = _track_frame(tracker, frame, run)
                    run.results.append(result)
                    writer.write(frame.index, result.theta, result.status, result.reason, result.constraint_error_mm)
                    if sinks:
                        theta = result.theta
                        finite = np.all(np.isfinite(theta))
                        kp = keypoints(tracker.model, theta) if finite else np.full((21, 3), np.nan)
                        for sink in sinks:
                            sink.write(frame, result, kp, points)
                    if progress is not None:
                        progress(len(run.results), total)
            except KeyboardInterrupt:  # Ctrl-C: every finished frame is already written
                run.interrupted = True
            finally:
                if hasattr(frames, "close"):  # a generator: run its clean-up now, not when collected
                    frames.close()
        return run
    finally:
        _close_all(sinks, source if opened else None)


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


def _track_frame(tracker: Tracker, frame, run: TrackingRun) -> tuple[FrameResult, np.ndarray | None]:
    """Track one frame: ``(result, the segmented target points)``; an unreadable frame is
    reported as ``skipped`` (no points) and the run goes on."""
    if not frame.ok:
        why = str(frame.depth)
        run.skipped.append((frame.index, why))
        previous = tracker.theta if tracker.theta is not None else np.full(26, np.nan)
        return FrameResult(previous.copy(), "skipped", why), None
    t0 = time.perf_counter()
    segmentation, segment_ms = tracker.preprocess(frame.depth, frame.colour, frame.mask)
    result = tracker.track_segmentation(segmentation, segment_ms)
    run.tracking_seconds += time.perf_counter() - t0
    return result, segmentation.points


track_recording = track_source  # the name before there were other sources
