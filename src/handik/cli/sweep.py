"""``handik sweep``: ``handik evaluate`` over a grid of scenarios, seeds, methods and settings."""

from __future__ import annotations

import time
from pathlib import Path

import click

from handik.cli.batch import engine_options, run_tasks


def seed_table(rows, swept) -> str:
    """The joint-angle error over the seeds, one line per scenario, setting and method."""
    from handik.batch.sweep import seed_summary

    names = ["scenario", *swept, "method"]
    entries = seed_summary(rows, swept)
    cells = [[f"{e[k]:g}" if isinstance(e[k], float) else str(e[k]) for k in names] for e in entries]
    widths = [max([len(name)] + [len(c[i]) for c in cells]) for i, name in enumerate(names)]
    lines = ["  ".join(f"{name:<{w}}" for name, w in zip(names, widths, strict=True))
             + f"  {'mean':>6} {'min':>6} {'max':>6}  per seed (joint-angle error, deg)"]  # fmt: skip
    for e, c in zip(entries, cells, strict=True):
        per_seed = " ".join(f"{v:.2f}" for v in e["values"])
        lines.append("  ".join(f"{v:<{w}}" for v, w in zip(c, widths, strict=True))
                     + f"  {e['mean']:6.2f} {e['min']:6.2f} {e['max']:6.2f}  {per_seed}")  # fmt: skip
    return "\n".join(lines)


@click.command()
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Folder for the table (sweep.csv, .json), the plot (sweep.png), each run (runs/).")  # fmt: skip
@click.option("--scenario", "scenarios", default="benchmark", show_default=True,
              help="Built-in scenarios, comma-separated.")  # fmt: skip
@click.option("--seeds", default="0", show_default=True, help="Sensor-noise seeds: 0-7, or 0,2,5.")
@click.option("--methods", default=None, help="Methods, comma-separated [default: every method of handik evaluate].")
@click.option("--set", "sets", multiple=True, metavar="KEY=V1,V2",
              help="A tracker setting (damping, subspace_damping, rounds, ...) or an evaluation setting (points, "
                   "step, axial_sigma_m_at_1m, dropout, scenario_seed) over values; repeat for a product; "
                   "K1/K2=A1/B1,A2/B2 takes pairs.")  # fmt: skip
@click.option("--step", default=1, show_default=True, type=click.IntRange(min=1), help="Use every n-th frame.")
@click.option("--points", default=256, show_default=True, type=click.IntRange(min=1), help="Target points per frame.")
@click.option("--axial-sigma-m-at-1m", default=0.0015, show_default=True, help="Depth noise at 1 m (grows with z^2).")
@click.option("--dropout", default=0.01, show_default=True, help="Probability of a missing pixel on the hand.")
@click.option("--scenario-seed", default=0, show_default=True, help="Which postures a drawn scenario (natural) draws.")
@click.option("--backend", type=click.Choice(["fast", "reference"]), default="fast", show_default=True,
              help="Kernels: compiled, or their NumPy/SciPy specifications (the same results, slower).")  # fmt: skip
@click.option("--synergy-model", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Synergy model .npz (handik postures build, handik learn) for the methods' subspaces.")  # fmt: skip
@engine_options
def sweep(out, scenarios, seeds, methods, sets, step, points, axial_sigma_m_at_1m, dropout, scenario_seed, backend,
          synergy_model, ray_address, workers, retries) -> None:  # fmt: skip
    """Evaluate every point of a grid, one task per scenario, seed and setting, each as handik
    evaluate does it (the same errors to the last digit), e.g.

    handik sweep --scenario benchmark,natural --seeds 0-7 --set damping=1e-6,1e-5,1e-4 --out d/

    One row per evaluation and method in --out/sweep.csv and sweep.json, a plot in sweep.png.
    A run again into the same --out skips the evaluations it finished (runs/); one that fails
    is reported with its reason, the others finish, and the exit status is then 2.
    """
    from handik.batch.sweep import OUTPUT_FILES, Sweep, grid_points, parse_seeds, plan_sweep, run_sweep
    from handik.evaluate.experiments import COMPARED_METHODS
    from handik.outputs import claim, output_folder

    grid = Sweep(
        scenarios=tuple(s.strip() for s in scenarios.split(",") if s.strip()),
        seeds=tuple(parse_seeds(seeds)),
        methods=tuple(m.strip() for m in methods.split(",") if m.strip()) if methods else tuple(COMPARED_METHODS),
        points=tuple(grid_points(sets)) if sets else ({},),
        fixed={"step": step, "points": points, "axial_sigma_m_at_1m": axial_sigma_m_at_1m, "dropout": dropout,
               "scenario_seed": scenario_seed},
        backend=backend,
        synergy_model=str(synergy_model.resolve()) if synergy_model else None,
    )  # fmt: skip
    grid.check()  # before anything is written
    click.get_current_context().with_resource(claim([output_folder("--out", out, OUTPUT_FILES)], [synergy_model]))
    started = time.perf_counter()
    plan = plan_sweep(grid, out)
    total = len(plan.keys)
    before = f"; {len(plan.results)} finished before, skipped" if plan.results else ""
    click.echo(f"{total} evaluations ({len(grid.scenarios)} scenarios x {len(grid.points)} settings x "
               f"{len(grid.seeds)} seeds, {len(grid.methods)} methods each){before}; {len(plan.tasks)} to run",
               err=True)  # fmt: skip
    run = run_tasks(plan.tasks, lambda engine, progress: run_sweep(plan, engine, progress),
                    (ray_address, workers, retries), f"stopped; {out / 'sweep.csv'} holds what finished, a run again "
                    "resumes")  # fmt: skip
    click.echo(seed_table(run.rows, grid.swept))
    click.echo(f"\n{len(run.results)} evaluations in {time.perf_counter() - started:.0f} s; "
               f"table {out / 'sweep.csv'}, plot {out / 'sweep.png'}")  # fmt: skip
    if run.failed:
        listed = "; ".join(f"{label}: {why}" for label, why in run.failed[:3])
        more = f"; and {len(run.failed) - 3} more" if len(run.failed) > 3 else ""
        raise ValueError(f"{len(run.failed)} of {total} evaluations failed: {listed}{more}")
