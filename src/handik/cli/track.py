"""``handik track``: track a recording folder and write per-frame results."""

from __future__ import annotations

import time
from pathlib import Path

import click

METHOD_CHOICES = ("full", "pca", "pca-refine", "adaptive")


@click.command()
@click.argument("recording", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--method", type=click.Choice(METHOD_CHOICES), default="adaptive", show_default=True)
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="Per-frame CSV.")
@click.option("--summary", type=click.Path(dir_okay=False, path_type=Path), help="JSON summary.")
@click.option("--components", default=None, type=int, help="Anchor components l [3 adaptive, 6 pca].")
@click.option("--correctives", default=3, show_default=True, help="Corrective directions d (adaptive).")
@click.option("--points", default=256, show_default=True, help="Target points per frame.")
@click.option(
    "--init",
    type=click.Choice(["auto", "ground-truth", "automatic"]),
    default="auto",
    show_default=True,
    help="First-frame pose: the recording's ground truth (auto: if it has one), or found automatically.",
)
@click.option("--keypoints", "keypoints_csv", type=click.Path(dir_okay=False, path_type=Path),
              help="CSV of the 21 keypoints per frame (metres, camera frame).")  # fmt: skip
@click.option("--stream", help="Send one JSON message per frame to udp://HOST:PORT.")
@click.option("--reinitialise/--no-reinitialise", default=True, show_default=True,
              help="Refit from scratch when a frame's fit looks lost.")  # fmt: skip
def track(recording, method, out, summary, components, correctives, points, init, keypoints_csv, stream,
          reinitialise) -> None:  # fmt: skip
    """Track the hand through RECORDING (depth PNGs + intrinsics.json) and write --out."""
    from handik.evaluate.tracking import track_recording
    from handik.io.results import write_json_atomic

    started = time.perf_counter()
    with click.progressbar(length=1, label="tracking", show_pos=True) as bar:

        def progress(done: int, total: int) -> None:
            bar.length = total
            bar.update(1)

        result = track_recording(
            recording, out, method, components, correctives, points, init, progress, reinitialise=reinitialise,
            keypoints_csv=keypoints_csv, stream=stream,
        )  # fmt: skip
    info = result.summary()
    info["seconds"] = time.perf_counter() - started
    if summary is not None:
        write_json_atomic(summary, info)
    line = f"tracked {info['frames']} frames at {info['fps']:.0f} fps"
    if info["constraint_error_mm"] is not None:
        line += f", mean constraint error {info['constraint_error_mm']:.2f} mm"
    if "joint_error_deg" in info:
        line += f", joint-angle error {info['joint_error_deg']:.2f} deg against the ground truth"
    click.echo(line)
    for frame, why in result.skipped:
        click.echo(f"skipped frame {frame}: {why}", err=True)
    click.echo(f"per-frame results in {out}" + (f", summary in {summary}" if summary else ""))
