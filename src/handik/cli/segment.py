"""``handik segment``: segment every frame of a recording and write overlay images."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("recording", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), help="Folder for the overlay PNGs.")
@click.option("--points", default=512, show_default=True, help="Target points per frame.")
@click.option("--max-depth-m", default=1.5, show_default=True, help="Far end of the working volume.")
@click.option("--hand-depth-m", default=0.15, show_default=True, help="Depth band kept behind the nearest surface.")
@click.option("--fit", is_flag=True,
              help="Also fit the hand to each frame on its own, from scratch; print the mean distance of the points "
              "to the fitted surface and draw the fitted hand's outline (green) in the overlays.")  # fmt: skip
def segment(recording: Path, out: Path | None, points: int, max_depth_m: float, hand_depth_m: float, fit: bool) -> None:
    """Segment the hand in each frame of RECORDING; print what was kept, write overlays to --out."""
    from handik.outputs import claim, output_folder
    from handik.preprocess.overlay import write_overlay
    from handik.preprocess.segment import SegmentConfig, segment_hand
    from handik.sensor.recording import Recording

    rec = Recording(recording)
    config = SegmentConfig(max_depth_m=max_depth_m, hand_depth_m=hand_depth_m, n_points=points)
    overlays = [f"{path.stem}_overlay.png" for path in rec.depth_files]
    # refused before anything is written (handik.outputs); created and locked for the command
    click.get_current_context().with_resource(claim([output_folder("--out", out, overlays)], inputs=[recording]))
    from handik.run.warmup import compile_kernels

    compile_kernels(lambda text: click.echo(text, err=True))  # a first run: a step of its own
    if fit:
        from handik.hand.model import HandModel
        from handik.synthetic.render import render_hand
        from handik.tracker import Tracker, TrackerConfig

        model = HandModel.default()
    header = f"{'frame':<16} {'status':<8} {'hand px':>8} {'forearm px':>10} {'points':>6} {'span cm':>8}"
    click.echo(header + (f" {'fit mm':>7}" if fit else ""))
    for i, path in enumerate(rec.depth_files):
        depth = rec.depth(i)
        result = segment_hand(depth, rec.camera, config, rec.colour(i))
        P, span = result.points, result.span_m
        status = "ok" if result.found else f"no-hand ({result.reason})"
        line = (
            f"{path.name:<16} {status:<8} {int(result.mask.sum()):8d} {result.forearm_pixels:10d} "
            f"{len(P):6d} {span * 100:8.1f}"
        )
        model_mask = None
        if fit and result.found:
            # every frame on its own: a new tracker, whose first frame is fitted from scratch
            tracker = Tracker(model, rec.camera, config=TrackerConfig(method="full", n_points=points))
            fitted = tracker.track_points(result.points)
            line += f" {fitted.constraint_error_mm:7.2f}"
            model_mask = render_hand(model, fitted.theta, rec.camera).depth_m > 0
        click.echo(line)
        if out is not None:
            write_overlay(out / overlays[i], depth, result, model_mask)
    if out is not None:
        click.echo(f"overlays written to {out}")
