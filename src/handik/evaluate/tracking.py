"""Track a recording folder frame by frame (the library side of ``handik track``)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from handik.evaluate.metrics import summarise
from handik.hand.keypoints import keypoints
from handik.hand.model import HandModel
from handik.io.results import FrameCSVWriter, KeypointCSVWriter, UDPStream
from handik.sensor.recording import Recording
from handik.tracker import FrameResult, Tracker, TrackerConfig


@dataclass
class RecordingRun:
    """Results of :func:`track_recording`."""

    recording: Recording
    model: HandModel
    config: TrackerConfig
    results: list[FrameResult] = field(default_factory=list)
    tracking_seconds: float = 0.0
    skipped: list[tuple[int, str]] = field(default_factory=list)  # (frame, why)

    def summary(self) -> dict:
        """Frames, fps, mean errors (joint errors too when the recording has ground truth)."""
        ok = [i for i, r in enumerate(self.results) if r.has_hand]
        info = {
            "recording": str(self.recording.path),
            "method": self.config.method,
            "frames": len(self.results),
            "frames_with_hand": len(ok),
            "frames_by_status": {
                s: sum(r.status == s for r in self.results) for s in sorted({r.status for r in self.results})
            },
            "fps": len(self.results) / self.tracking_seconds if self.tracking_seconds > 0 else float("nan"),
            "constraint_error_mm": float(np.mean([self.results[i].constraint_error_mm for i in ok])) if ok else None,
        }
        if self.skipped:
            info["skipped"] = [{"frame": i, "reason": why} for i, why in self.skipped]
        truth = self.recording.ground_truth
        if truth is not None and ok:
            theta = np.array([self.results[i].theta for i in ok])
            errors = summarise(
                self.model, theta, truth[ok], np.array([self.results[i].constraint_error_mm for i in ok])
            )
            info.update(errors.to_dict())
        return info


def track_recording(
    path: str | Path,
    out_csv: str | Path,
    method: str = "adaptive",
    components: int | None = None,
    correctives: int = 3,
    points: int = 256,
    init: str = "auto",
    progress=None,
    model: HandModel | None = None,
    reinitialise: bool = True,
    keypoints_csv: str | Path | None = None,
    stream: str | None = None,
) -> RecordingRun:
    """Track every frame of a recording, writing each row of ``out_csv`` as it is done, and
    optionally the 21 keypoints per frame (``keypoints_csv``) and one JSON message per frame
    to ``stream`` (``udp://HOST:PORT``)."""
    import time

    recording = Recording(path)
    model = model or HandModel.default()
    if components is None:
        components = 6 if method in ("pca", "pca-refine") else 3
    config = TrackerConfig(
        method=method, n_components=components, n_correctives=correctives, n_points=points, reinitialise=reinitialise
    )
    initial = None
    if init == "ground-truth" or (init == "auto" and recording.ground_truth is not None):
        if recording.ground_truth is None:
            raise ValueError(f"{recording.path}: --init ground-truth but the recording has no ground_truth.csv")
        initial = recording.ground_truth[0]
    tracker = Tracker(model, recording.camera, config=config, initial_theta=initial)
    run = RecordingRun(recording, model, config)
    kp_writer = KeypointCSVWriter(keypoints_csv) if keypoints_csv is not None else None
    udp = UDPStream(stream) if stream is not None else None
    with FrameCSVWriter(out_csv) as writer:
        for i in range(len(recording)):
            try:
                depth, colour = recording.depth(i), recording.color(i)
                if not np.all(np.isfinite(depth)):
                    raise ValueError(f"{recording.depth_files[i]}: depth contains NaN or infinite values")
            except ValueError as exc:  # a broken frame is skipped and reported, the run goes on
                previous = tracker.theta if tracker.theta is not None else np.full(26, np.nan)
                result = FrameResult(previous.copy(), "skipped", str(exc))
                run.skipped.append((i, str(exc)))
            else:
                t0 = time.perf_counter()
                result = tracker.process(depth, colour)
                run.tracking_seconds += time.perf_counter() - t0
            run.results.append(result)
            writer.write(i, result.theta, result.status, result.reason, result.constraint_error_mm)
            if kp_writer is not None or udp is not None:
                kp = keypoints(model, result.theta) if np.all(np.isfinite(result.theta)) else np.full((21, 3), np.nan)
                if kp_writer is not None:
                    kp_writer.write(i, result.status, kp)
                if udp is not None:
                    udp.send(i, result.status, result.theta, kp, result.constraint_error_mm)
            if progress is not None:
                progress(i + 1, len(recording))
    for sink in (kp_writer, udp):
        if sink is not None:
            sink.close()
    return run
