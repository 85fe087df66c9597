"""``handik hand-model``: write the default hand model as JSON (to edit, or to track with)."""

from __future__ import annotations

from pathlib import Path

import click


@click.command("hand-model")
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="Hand model JSON to write.")
@click.option("--left", is_flag=True, help="A left hand (the right one mirrored).")
@click.option("--scale", type=float, default=1.0, show_default=True,
              help="Global size (1: the default adult hand, 18.5 cm wrist to middle fingertip).")  # fmt: skip
def hand_model(out, left, scale) -> None:
    """Write the default hand model (16 joints, 21 capsules, limits) to --out as JSON; track with
    it: handik track SOURCE --hand-model FILE (handik calibrate fits one to a recording)."""
    from handik.hand.model import HandModel
    from handik.outputs import claim, output_file

    click.get_current_context().with_resource(claim([output_file("--out", out)]))
    model = HandModel.default("left" if left else "right", scale=scale)
    model.save_json(out)
    click.echo(f"{model.handedness} hand, scale {model.scale:g}: saved to {out}")
