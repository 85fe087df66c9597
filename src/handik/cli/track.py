"""``handik track``: track a recording, a depth stack or a RealSense camera and write per-frame results."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import click

from handik.tracker import METHODS
from handik.tracker.handedness import HAND_CHOICES


class FpsLine:
    """A live ``N frames, F fps`` line on stderr, rewritten in place (carriage return)."""

    def __init__(self, every_s: float = 0.5) -> None:
        self.every_s = every_s
        self._window = (time.perf_counter(), 0)  # (start time, frames done then)
        self._shown = False

    def update(self, done: int, total: int | None = None) -> None:
        now = time.perf_counter()
        start, start_done = self._window
        if now - start >= self.every_s:
            fps = (done - start_done) / (now - start)
            click.echo(f"\rtracked {done} frames, {fps:5.1f} fps ", nl=False, err=True)
            self._window, self._shown = (now, done), True

    def finish(self) -> None:
        if self._shown:
            click.echo("", err=True)


def _speed_line(info: dict, which: str = "") -> str:
    """``tracked N frames [which], F fps warm (...)``: the fps after the first frame, which loads
    the compiled kernels (and without a first pose finds the hand), stated apart; ``which`` says
    of which hand."""
    n, first = info["frames"], info["first_frame_ms"]
    which = f" {which}" if which else ""
    if n == 0:
        return "tracked no frames"
    if n == 1 or info["fps_warm"] != info["fps_warm"]:  # (NaN: one frame, or no time measured)
        return f"tracked 1 frame{which} in {first:.0f} ms" if n == 1 else f"tracked {n} frames{which}"
    stages = "segmentation beside tracking, 2 threads" if info.get("threads") == 2 else "segmentation and tracking"
    return (f"tracked {n} frames{which}, {info['fps_warm']:.0f} fps warm ({stages}, frames 2-{n}; "
            f"the first took {first:.0f} ms: loading the kernels, placing the hand)")  # fmt: skip


# the tracker's options, shared by ``handik track`` and ``handik batch track`` (one recording or many)
TRACKER_OPTIONS = (
    click.option("--method", type=click.Choice(METHODS), default="adaptive-soft", show_default=True),
    click.option("--components", default=None, type=int, help="Anchor components l [3 adaptive, 6 pca]."),
    click.option("--correctives", default=3, show_default=True, help="Corrective directions d (adaptive)."),
    click.option("--points", default=256, show_default=True, help="Target points per frame."),
    click.option(
        "--init",
        type=click.Choice(["auto", "ground-truth", "automatic"]),
        default="auto",
        show_default=True,
        help="First-frame pose. ground-truth: the source's first true pose (--ground-truth, a folder's "
        "ground_truth.csv); automatic: searched for in the first frame, as for a camera; auto: ground-truth where the "
        "source has one, else automatic.",
    ),
    click.option("--max-frames", type=click.IntRange(min=1), help="Stop after N frames (a camera runs until Ctrl-C)."),
    click.option("--fps", type=click.FloatRange(min=0, min_open=True),
                 help="Frame rate of the BVH and the --video [default: the source's own, else 30]."),
    click.option("--monitor/--no-monitor", default=True, show_default=True,
                 help="Check each fit against the depth image; refit a failed one by the search, keep the better "
                      "(status suspect when none passes)."),
    click.option("--search-every", default=0, show_default=True, type=click.IntRange(min=0),
                 help="With the monitor: also search every N frames and keep a clearly better fit (0: off)."),
    click.option("--finger-search", default=0, show_default=True, type=click.IntRange(min=0),
                 help="With the monitor: N rounds of a finger-by-finger posture search in the search of a frame "
                      "whose fit failed the monitor (for fast motion: better fits after large jumps, each search "
                      "slower; docs/recovery.md); 0: only on re-acquisition."),
    click.option("--working-width", default=0, show_default=True, type=click.IntRange(min=0),
                 help="Segment images at least twice as wide on every f-th pixel, f = width // N (320: a 640x480 "
                      "camera about twice as fast, docs/recovery.md); 0: full resolution."),
    click.option("--held/--no-held", default=True, show_default=True,
                 help="Look for an object held in the hand (a ball, a bottle, a mug: a sphere or a cylinder) and "
                      "leave it out of the hand; looked for only where the fit two frames before did not explain "
                      "the hand or an object was held then (docs/recovery.md)."),
    click.option("--reinitialise/--no-reinitialise", default=True, show_default=True,
                 help="Without the monitor: refit from scratch when a fit looks lost by its data distance."),
    click.option("--reacquire/--no-reacquire", default=True, show_default=True,
                 help="Search for the hand again on the first frame back after frames without it."),
    click.option("--hand-scale", type=click.FloatRange(min=0, min_open=True),
                 help="Global size of the hand (1: the default adult hand, 18.5 cm wrist to middle tip)."),
    click.option("--calibrate", "calibrate_frames", default=0, show_default=True, type=click.IntRange(min=0),
                 help="Fit the hand's size to the first N frames with a hand, then track with it (0: off)."),
    click.option("--hand-model", type=click.Path(exists=True, dir_okay=False, path_type=Path),
                 help="Hand model JSON (handik calibrate, handik hand-model) instead of the default hand."),
    click.option("--synergy-model", type=click.Path(exists=True, dir_okay=False, path_type=Path),
                 help="Synergy model .npz (handik postures build, handik learn) for the subspaces instead of the "
                      "default posture database's."),
    click.option("--hand", type=click.Choice(HAND_CHOICES),
                 help="The hand tracked: right, left (the hand model mirrored), or auto: the one the fit monitor "
                      "prefers, checked on the first frames with a hand and again when it comes back [default: auto; "
                      "with --no-monitor the hand model's, right for the default hand]. A fixed hand the check is "
                      "against is suspect, never ok."),
)  # fmt: skip


def tracker_options(command):
    """``command`` with :data:`TRACKER_OPTIONS` (listed in their order in ``--help``)."""
    for option in reversed(TRACKER_OPTIONS):
        command = option(command)
    return command


@click.command()
@click.argument("source")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="Per-frame CSV.")
@click.option("--summary", type=click.Path(dir_okay=False, path_type=Path), help="JSON summary.")
@tracker_options
@click.option("--ground-truth", "ground_truth", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Theta CSV of the true poses, for any source [default: a folder's ground_truth.csv].")  # fmt: skip
@click.option("--keypoints", "keypoints_csv", type=click.Path(dir_okay=False, path_type=Path),
              help="CSV of the 21 keypoints per frame (metres, camera frame).")  # fmt: skip
@click.option("--stream", help="Send one JSON message per frame to udp://HOST:PORT.")
@click.option("--bvh", "bvh_path", type=click.Path(dir_okay=False, path_type=Path),
              help="The tracked motion as BVH for animation tools (centimetres, one row per frame).")  # fmt: skip
@click.option("--view", is_flag=True, help="Stream every frame to a rerun viewer (the viewer extra: "
                                           'pip install ".[viewer]" in a clone).')  # fmt: skip
@click.option("--save-rrd", type=click.Path(dir_okay=False, path_type=Path),
              help="Record depth, points, capsules, keypoints and joint angles to a rerun .rrd file.")  # fmt: skip
@click.option("--overlay", type=click.Path(file_okay=False, path_type=Path),
              help="Folder for one PNG per frame: depth, the points fitted, the fitted hand's outline and skeleton, "
                   "status.")  # fmt: skip
@click.option("--video", type=click.Path(dir_okay=False, path_type=Path),
              help="The same pictures as --overlay as a video: FILE.gif (no extra needed) or FILE.mp4 (the video "
                   'extra, imageio-ffmpeg: pip install ".[video]" in a clone).')  # fmt: skip
@click.option("--threads", type=click.Choice(["auto", "1", "2"]), default="auto", show_default=True,
              help="2: segment the next frame on a second core (a worker process) while the current one is "
                   "tracked (the same results); 1: one core; auto: 2 where this process has two cores or more "
                   "and the source is live or has 60 frames or more (the worker takes a second to start).")  # fmt: skip
def track(source, method, out, summary, components, correctives, points, init, ground_truth, max_frames,
          keypoints_csv, stream, bvh_path, fps, view, save_rrd, monitor, search_every, finger_search, working_width,
          held, reinitialise,
          reacquire, hand_scale, calibrate_frames, hand_model, overlay, video, synergy_model,
          hand, threads) -> None:  # fmt: skip
    """Track the hand through SOURCE and write --out.

    SOURCE is a recording folder (depth PNGs + intrinsics.json), a .npz depth stack, a
    RealSense recording (.db3, or .bag from older librealsense), or realsense:// for a live
    camera (realsense://SERIAL for a given one; ?width=W&height=H&fps=F picks the mode).
    RealSense input needs the realsense extra (pip install ".[realsense]" in a clone of handik,
    pip install "handik[realsense]" from an index). A camera runs until Ctrl-C or
    --max-frames; every finished frame is in --out either way. SIGTERM and SIGHUP stop a run as
    Ctrl-C does (every output up to the last finished frame, the summary; exit status 128 + the
    signal's number for a recording). No output may be an input, inside an input folder, or
    another output's path.
    """
    from handik.files import write_json_atomic
    from handik.hand.model import HandModel
    from handik.outputs import claim, output_file, output_folder
    from handik.run.sinks import BVHSink, ViewerSink
    from handik.run.track import track_source, tracker_config
    from handik.sensor.sources import check_source, open_source
    from handik.stop import Stopped, raise_held

    # the optional dependencies first: a missing one is refused before any output is created
    check_source(source)
    if view or save_rrd is not None:
        from handik.io.viewer import import_rerun

        import_rerun()
    if video is not None:
        from handik.io.video import video_format

        video_format(video)
    # the settings, checked (--hand auto without the monitor, ...) before any output is created
    config = tracker_config(method, components, correctives, points, reinitialise=reinitialise, hand_scale=hand_scale,
                            calibrate_frames=calibrate_frames, reacquire=reacquire, monitor=monitor,
                            search_every=search_every, working_width=working_width, hand=hand,
                            finger_search=finger_search, held=held)  # fmt: skip
    outputs = [output_file("--out", out), output_file("--summary", summary), output_file("--keypoints", keypoints_csv),
               output_file("--bvh", bvh_path), output_file("--save-rrd", save_rrd),
               output_folder("--overlay", overlay), output_file("--video", video)]  # fmt: skip
    # refused before anything is written; each output locked until the command ends
    click.get_current_context().with_resource(claim(outputs, inputs=[source, ground_truth, hand_model, synergy_model]))

    from handik.run.warmup import compile_kernels, warm_up

    # a first run compiles the kernels as a step of its own (out of the ETA and the fps)
    compiled = compile_kernels(lambda text: click.echo(text, err=True))
    started = time.perf_counter()
    model = HandModel.load_json(hand_model) if hand_model is not None else HandModel.default()
    synergy = None
    if synergy_model is not None:
        from handik.synergy.pca import SynergyModel

        synergy = SynergyModel.load(synergy_model)
    frames = open_source(source, ground_truth)
    sinks = []
    try:
        if overlay is not None or video is not None:
            from handik.run.overlays import OverlaySink

            sinks.append(OverlaySink(overlay, model, frames.camera, video, fps or frames.fps or 30.0))
        if view or save_rrd is not None:  # first: a viewer that cannot start leaves no BVH behind
            sinks.append(ViewerSink(model, frames.camera, spawn=view, save_path=save_rrd))
        if bvh_path is not None:
            sinks.append(BVHSink(bvh_path, model, 1.0 / (fps or frames.fps or 30.0)))
    except BaseException:
        for sink in sinks:
            sink.close()
        frames.close()
        raise
    from handik.tracker.pipeline import auto_threads

    total = frames.length if max_frames is None or frames.length is None else min(frames.length, max_frames)
    cores = auto_threads(None if frames.is_live else total) if threads == "auto" else int(threads)
    options = dict(config=config, model=model, synergy=synergy, init=init, keypoints_csv=keypoints_csv,
                   stream=stream, max_frames=max_frames, sinks=sinks, threads=cores)  # fmt: skip
    handed_over = False  # from then on track_source closes the sinks
    try:
        if frames.is_live and compiled is None:  # load the compiled kernels now, not during the camera's first frames
            click.echo(f"warming up ({warm_up(model, frames.camera):.1f} s)", err=True)
        handed_over = True
        if total is not None and not frames.is_live:
            with click.progressbar(length=total, label="tracking", show_pos=True) as bar:
                result = track_source(frames, out, progress=lambda done, total: bar.update(1), **options)
        else:
            if frames.is_live:
                click.echo(
                    f"tracking {frames.name} ({frames.camera.width}x{frames.camera.height}); Ctrl-C stops", err=True
                )
            line = FpsLine()
            try:
                result = track_source(frames, out, progress=line.update, **options)
            finally:
                line.finish()
    finally:
        if not handed_over:
            for sink in sinks:
                sink.close()
        frames.close()
    info = result.summary()
    info["seconds"] = time.perf_counter() - started
    if summary is not None:
        write_json_atomic(summary, info)
    hands = info["frames_by_hand"]  # (--hand auto may have tracked a hand of each side)
    which = ", ".join(f"{n} of a {h} hand" for h, n in hands.items())
    which = f"of a {info['hand']} hand" if len(hands) <= 1 else f"({which})"
    line = _speed_line(info, which)
    if info["constraint_error_mm"] is not None:
        line += f", mean constraint error {info['constraint_error_mm']:.2f} mm"
    if "joint_error_deg" in info:
        line += f", joint-angle error {info['joint_error_deg']:.2f} deg against the ground truth"
    if "calibrated_scale" in info:
        line += f", hand scale calibrated to {info['calibrated_scale']:.3f}"
    click.echo(line)
    for frame, why in result.skipped:
        click.echo(f"skipped frame {frame}: {why}", err=True)
    if result.other_hand:
        suspect = sum(1 for r in result.results if "hand fits better" in r.reason)
        click.echo(f"note: a {result.other_hand} hand fits better than the {info['hand']} hand tracked "
                   f"(votes {info['hand_votes']}); {suspect} frames suspect for it; track with --hand "
                   f"{result.other_hand} or --hand auto", err=True)  # fmt: skip
    if result.not_calibrated:
        click.echo(f"note: {result.not_calibrated}; tracked at scale {info['hand_scale']:g}", err=True)
    click.echo(f"per-frame results in {out}" + (f", summary in {summary}" if summary else ""))
    if result.source_error is not None:  # after the summary: the finished frames are all kept
        raise OSError(result.source_error)
    if result.interrupted:
        click.echo(f"interrupted after {info['frames']} frames ({result.stop_signal})", err=True)
        if not frames.is_live:  # a stop signal is how a camera run ends; a recording's run was cut short
            raise Stopped(getattr(signal, result.stop_signal))  # exit status 128 + its number (Ctrl-C: 130)
    raise_held()  # a signal after the last frame: every output is whole, but say that it came
