"""``handik learn``: learn a synergy model by demonstration (paper section 5.3)."""

from __future__ import annotations

from pathlib import Path

import click


@click.command()
@click.argument("recordings", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", type=click.Path(dir_okay=False, path_type=Path), required=True, help="Synergy model .npz.")
@click.option("--correctives", default=1, show_default=True, help="Directions learned per recording.")
@click.option("--buffer-size", default=250, show_default=True, help="Residual samples kept (N).")
@click.option(
    "--initial",
    type=click.Choice(["flat", "default-mean"]),
    default="flat",
    show_default=True,
    help="Starting posture: the flat hand or the default corpus's mean.",
)
@click.option("--synergy-model", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Synergy model .npz to start from (its directions the anchor, its mean the starting posture); "
                   "the directions learned are added to it.")  # fmt: skip
def learn(recordings, out, correctives, buffer_size, initial, synergy_model) -> None:
    """Learn one synergy per RECORDING (each one demonstrated movement) and save them to --out."""
    import numpy as np

    from handik.hand.layout import N_POSTURE, POSTURE_NAMES
    from handik.outputs import claim, output_file
    from handik.run.learn import learn_from_recordings
    from handik.synergy.pca import SynergyModel

    click.get_current_context().with_resource(claim([output_file("--out", out)], inputs=[*recordings, synergy_model]))
    anchor = SynergyModel.load(synergy_model) if synergy_model is not None else None
    from handik.run.warmup import compile_kernels

    compile_kernels(lambda text: click.echo(text, err=True))  # a first run: a step of its own
    start = np.zeros(N_POSTURE) if initial == "flat" else SynergyModel.default().mean_
    synergy = learn_from_recordings(recordings, start, correctives, buffer_size, anchor=anchor)
    synergy.save(out)
    n = synergy.n_components_
    click.echo(f"learned {n} {'synergy' if n == 1 else 'synergies'} from {len(recordings)} "
               f"{'recording' if len(recordings) == 1 else 'recordings'}; saved to {out}")  # fmt: skip
    for k, direction in enumerate(synergy.components_):
        top = np.argsort(-np.abs(direction))[:3]
        names = ", ".join(f"{POSTURE_NAMES[i]} {direction[i]:+.2f}" for i in top)
        click.echo(f"  synergy {k + 1}: variance {synergy.explained_variance_[k]:.4f} rad^2; mostly {names}")
