"""``handik fit-demo``: full-DoF IK fitting from perturbed starts on random poses."""

from __future__ import annotations

import time

import click
import numpy as np

from handik.bench.fit import FitTrial, fit_trials


@click.command()
@click.option("--trials", default=20, show_default=True, help="Random poses to fit.")
@click.option("--points", default=1000, show_default=True, help="Surface points sampled per pose.")
@click.option("--start-error-deg", default=15.0, show_default=True, help="Start offset of every joint angle.")
@click.option("--start-offset-m", default=0.02, show_default=True, help="Start offset of the wrist position.")
@click.option("--seed", default=0, show_default=True, help="Random seed.")
def demo(trials: int, points: int, start_error_deg: float, start_offset_m: float, seed: int) -> None:
    """Fit the hand to points sampled on random ground-truth poses and print the errors.

    (The main demo, tracking a synthetic depth sequence with every method of the paper, is
    `handik demo`.)
    """
    from handik.run.warmup import compile_kernels

    compile_kernels(lambda text: click.echo(text, err=True))  # a first run: a step of its own
    run_fitting_demo(trials, points, start_error_deg, start_offset_m, seed)


def run_fitting_demo(
    trials: int, points: int, start_error_deg: float, start_offset_m: float, seed: int
) -> list[FitTrial]:
    """Run :func:`handik.bench.fit.fit_trials` and print one line per trial and a summary."""
    if trials < 1 or points < 10:
        raise ValueError("--trials must be at least 1 and --points at least 10")
    click.echo(
        f"Fitting the default hand to {points} surface points of {trials} random poses, "
        f"starting {start_error_deg:g} deg per joint and {start_offset_m * 100:g} cm away (seed {seed})."
    )
    click.echo(
        f"{'trial':>5}  {'surface error mm':>16}  {'joint error deg':>15}  {'iterations':>10}  {'ms':>7}  result"
    )
    started = time.perf_counter()
    results = fit_trials(
        trials, points=points, start_error_deg=start_error_deg, start_offset_m=start_offset_m, seed=seed
    )
    for r in results:
        click.echo(
            f"{r.trial:5d}  {r.surface_error_mm:16.5f}  {r.joint_error_deg:15.4f}  {r.iterations:10d}  "
            f"{r.seconds * 1e3:7.1f}  {r.reason}"
        )
    ok = sum(r.recovered for r in results)
    surface = np.array([r.surface_error_mm for r in results])
    joints = np.array([r.joint_error_deg for r in results])
    click.echo(
        f"\nRecovered {ok} of {trials} poses (mean surface error < 0.1 mm and mean joint error < 0.5 deg). "
        f"Median surface error {np.median(surface):.2e} mm, median joint error {np.median(joints):.2e} deg, "
        f"{time.perf_counter() - started:.1f} s in all."
    )
    return results
