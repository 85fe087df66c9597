"""``handik synth``: render a ground-truth CSV, a built-in scenario or a real-like scene into a
recording folder."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("postures", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), help="Recording folder to write.")
@click.option("--scenario", help="A built-in scenario or scene instead of a CSV (see --list).")
@click.option("--list", "list_only", is_flag=True, help="List the built-in scenarios and scenes and exit.")
@click.option("--width", default=320, show_default=True, help="Image width (pixels).")
@click.option("--height", default=240, show_default=True, help="Image height (pixels).")
@click.option("--fx", type=float, help="Focal length x (pixels) [default: SR305-like for the width].")
@click.option("--fy", type=float, help="Focal length y (pixels) [default: fx].")
@click.option("--cx", type=float, help="Principal point x (pixels) [default: image centre].")
@click.option("--cy", type=float, help="Principal point y (pixels) [default: image centre].")
@click.option("--depth-unit-m", default=0.000125, show_default=True, help="Metres per depth count.")
@click.option("--noise", type=click.Choice(["sensor", "none"]), default="sensor", show_default=True)
@click.option("--axial-sigma-m-at-1m", default=0.0015, show_default=True, help="Depth noise at 1 m (grows with z^2).")
@click.option("--dropout", default=0.01, show_default=True, help="Probability of a missing pixel on the hand.")
@click.option("--hand-scale", default=1.0, show_default=True, help="Size of the rendered hand (1 = default adult).")
@click.option("--left", is_flag=True,
              help="Render a left hand (the default hand mirrored; the ground truth is its theta, as for "
                   "handik track --hand left).")  # fmt: skip
@click.option("--seed", default=0, show_default=True, help="Noise seed.")
@click.option("--overwrite", is_flag=True,
              help="Replace an existing recording folder at --out (the new one is written beside it and takes its "
                   "place when complete).")  # fmt: skip
@click.option("--colour", is_flag=True,
              help="Scenes: also write color/, a registered colour image (the hand and arm skin-coloured, the rest "
                   "not), for the skin test.")  # fmt: skip
@click.pass_context
def synth(ctx, postures, out, scenario, list_only, width, height, fx, fy, cx, cy, depth_unit_m, noise,
          axial_sigma_m_at_1m, dropout, hand_scale, left, seed, overwrite, colour) -> None:  # fmt: skip
    """Render POSTURES.csv (columns frame, tx..rz, 20 angles) or --scenario NAME into --out.

    The scenes (scene-*, grasp-*, no-hand-*) are real-like: the hand with an arm, a body, a table, a held
    object, specks, or no hand at all, each with its own camera; they also write labels/, each
    pixel's label as an 8-bit PNG (0 nothing measured, 1 hand, 2 arm, 3 other)."""
    from handik.synthetic.scenarios import DESCRIPTIONS
    from handik.synthetic.scenes import SCENE_DESCRIPTIONS

    if list_only:
        click.echo("scenarios (the hand alone, any camera):")
        for name, text in DESCRIPTIONS.items():
            click.echo(f"  {name:<16} {text}")
        click.echo("real-like scenes (their own camera; labels/ beside the depth):")
        for name, text in SCENE_DESCRIPTIONS.items():
            click.echo(f"  {name:<16} {text}")
        return
    if out is None:
        raise click.UsageError("--out is required")
    if (postures is None) == (scenario is None):
        raise click.UsageError("give either POSTURES.csv or --scenario NAME")
    _claim_recording(ctx, out, postures, overwrite)
    from handik.run.warmup import compile_kernels

    compile_kernels(lambda text: click.echo(text, err=True))  # a first run: a step of its own (the renderer's)
    if scenario in SCENE_DESCRIPTIONS:
        _synth_scene(ctx, scenario, out, noise, axial_sigma_m_at_1m, dropout, hand_scale, seed, colour, left)
        return
    if colour:
        raise click.UsageError("--colour is for the scenes (scene-*, grasp-*, no-hand-*)")

    import numpy as np

    from handik.hand.model import HandModel
    from handik.io.pose_csv import read_theta_csv
    from handik.outputs import staged_folder
    from handik.sensor.camera import CameraIntrinsics
    from handik.synthetic.render import SensorNoise
    from handik.synthetic.scenarios import scenario as make_scenario
    from handik.synthetic.synth import synthesize

    model = HandModel.default("left" if left else "right", scale=hand_scale)
    theta = make_scenario(scenario, model).theta if scenario else read_theta_csv(postures)[1]
    base = CameraIntrinsics.default(width, height)
    fx = base.fx if fx is None else fx
    camera = CameraIntrinsics(
        width, height, fx, fx if fy is None else fy, base.cx if cx is None else cx, base.cy if cy is None else cy,
        depth_unit_m,
    )  # fmt: skip
    sensor = (
        SensorNoise.none() if noise == "none" else SensorNoise(axial_sigma_m_at_1m=axial_sigma_m_at_1m, dropout=dropout)
    )
    with click.progressbar(length=len(theta), label="rendering") as bar, staged_folder(out) as staging:
        result = synthesize(theta, staging, camera, model, sensor, seed, progress=bar.update)
    empty = int((result.hand_pixels == 0).sum())
    which = ", a left hand" if left else ""
    missing = f", {empty} frames without the hand in view" if empty else ""
    click.echo(
        f"wrote {result.frames} frames ({width}x{height}{which}) to {out}: median "
        f"{int(np.median(result.hand_pixels))} hand pixels per frame{missing}"
    )


def _claim_recording(ctx, out, postures, overwrite) -> None:
    """Refuse --out where the policy does (handik.outputs) or where --overwrite would delete
    files that are no part of a recording; lock it for the command."""
    from handik.outputs import OutputError, claim, replaced_folder
    from handik.synthetic.synth import foreign_files

    if overwrite and out.is_dir():
        foreign = foreign_files(out)
        if foreign:
            raise OutputError(f"{out} (--out) holds {foreign[0]}, which is no part of a recording; not replacing it")
    ctx.with_resource(claim([replaced_folder("--out", out, overwrite)], inputs=[postures]))


_CAMERA_OPTIONS = ("width", "height", "fx", "fy", "cx", "cy", "depth_unit_m")


def _synth_scene(ctx, name, out, noise, axial_sigma_m_at_1m, dropout, hand_scale, seed, colour=False,
                 left=False) -> None:  # fmt: skip
    import numpy as np

    from handik.hand.model import HandModel
    from handik.outputs import staged_folder
    from handik.synthetic.render import SensorNoise
    from handik.synthetic.scenes import scene
    from handik.synthetic.synth import synthesize_scene

    given = [o for o in _CAMERA_OPTIONS if ctx.get_parameter_source(o) == click.core.ParameterSource.COMMANDLINE]
    if given:
        names = ", ".join("--" + o.replace("_", "-") for o in given)
        raise click.UsageError(f"scene {name} has its own camera; {names} cannot be set for it")
    model = HandModel.default("left" if left else "right", scale=hand_scale)
    chosen = scene(name, model)
    sensor = (
        SensorNoise.none() if noise == "none" else SensorNoise(axial_sigma_m_at_1m=axial_sigma_m_at_1m, dropout=dropout)
    )
    with click.progressbar(length=chosen.frames, label="rendering") as bar, staged_folder(out) as staging:
        result = synthesize_scene(chosen, staging, model, sensor, seed, progress=bar.update, colour=colour)
    cam = chosen.camera
    hand = "no hand" if chosen.theta is None else f"median {int(np.median(result.hand_pixels))} hand pixels per frame"
    click.echo(
        f"wrote {result.frames} frames ({cam.width}x{cam.height}, depth unit {cam.depth_unit_m * 1e3:g} mm) of "
        f"{name} to {out}: {hand}; labels in {out / 'labels'}"
    )
