"""``handik calibrate``: the user's own hand (its size and proportions) from a recording."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("source")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True,
              help="Hand model JSON to write (track with it: --hand-model FILE).")  # fmt: skip
@click.option("--hand-model", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Hand model JSON to start from instead of the default hand.")  # fmt: skip
@click.option("--frames", "n_frames", default=10, show_default=True, type=click.IntRange(min=1),
              help="Frames fitted, spread over the recording (of a camera: the first ones tracked well).")  # fmt: skip
@click.option("--points", default=1000, show_default=True, type=click.IntRange(min=16),
              help="Target points per frame fitted (many: a fingertip holds few of them).")  # fmt: skip
def calibrate(source, out, hand_model, n_frames, points) -> None:
    """Fit the hand in SOURCE (any source `handik track` reads) and write its model to --out.

    SOURCE is tracked with full DoF and the fit monitor; --frames of the frames the monitor
    trusted are fitted together: first the hand's global scale, then each phalanx's length and
    the palm's length and width. Best from a recording of the open hand turning to show its
    sides: a curled finger's length is not seen.
    """
    from handik.hand.model import HandModel
    from handik.hand.proportions import PROPORTION_NAMES
    from handik.outputs import claim, output_file
    from handik.run.calibrate import calibrate_hand
    from handik.sensor.sources import check_source, open_source

    check_source(source)  # (pyrealsense2 for a RealSense source, before the output is created)
    click.get_current_context().with_resource(claim([output_file("--out", out)], inputs=[source, hand_model]))
    model = HandModel.load_json(hand_model) if hand_model is not None else HandModel.default()
    from handik.run.warmup import compile_kernels

    compile_kernels(lambda text: click.echo(text, err=True))  # a first run: a step of its own
    with open_source(source) as frames:
        click.echo(f"tracking {frames.name} to find {n_frames} frames to fit ...", err=True)
        found = calibrate_hand(frames, model, n_frames, points)
    found.model.save_json(out)
    far = [f"{name} {f:.2f}" for name, f in zip(PROPORTION_NAMES, found.proportions.factors, strict=True)
           if abs(f - 1) >= 0.05]  # fmt: skip
    click.echo(f"fitted {len(found.frames)} frames (of {found.trusted} tracked well, {found.tracked} in all): "
               f"scale {found.scale:.3f}; mean point distance {1e3 * found.distance_before_m:.2f} mm with the hand "
               f"given, {1e3 * found.distance_m:.2f} mm with the one fitted")  # fmt: skip
    click.echo("proportions 5 % or more off the given hand's: " + (", ".join(far) if far else "none"))
    click.echo(f"saved to {out}; track with it: handik track SOURCE --hand-model {out}")
