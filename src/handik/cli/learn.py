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
def learn(recordings, out, correctives, buffer_size, initial) -> None:
    """Learn one synergy per RECORDING (each one demonstrated movement) and save them to --out."""
    import numpy as np

    from handik.synergy.demonstration import learn_from_recordings
    from handik.tracker import default_synergy

    start = np.zeros(20) if initial == "flat" else default_synergy().mean
    synergy = learn_from_recordings(recordings, start, correctives, buffer_size)
    synergy.save(out)
    click.echo(f"learned {synergy.n_components} synergies from {len(recordings)} recordings; saved to {out}")
    for k in range(synergy.n_components):
        top = np.argsort(-np.abs(synergy.basis[:, k]))[:3]
        from handik.hand.layout import POSTURE_NAMES

        names = ", ".join(f"{POSTURE_NAMES[i]} {synergy.basis[i, k]:+.2f}" for i in top)
        click.echo(f"  synergy {k + 1}: variance {synergy.variances[k]:.4f} rad^2; mostly {names}")
