"""``handik evaluate`` and ``handik demo``: the paper's comparison of methods, with a report."""

from __future__ import annotations

import json
import time
from pathlib import Path

import click


def run_evaluation(
    scenario_name: str,
    step: int,
    points: int,
    out: Path | None,
    seed: int,
    quiet: bool,
    axial_sigma_m_at_1m: float = 0.0015,
    dropout: float = 0.01,
) -> dict:
    """Render the scenario, track it with every method, write the report; returns the JSON dict."""
    from handik.evaluate.experiments import prepare_synthetic, run_experiment
    from handik.evaluate.report import results_json, summary_table, write_report
    from handik.hand.model import HandModel
    from handik.sensor.camera import CameraIntrinsics
    from handik.sensor.render import SensorNoise
    from handik.sensor.scenarios import scenario

    model = HandModel.default()
    camera = CameraIntrinsics.default()
    truth = scenario(scenario_name, model).theta[::step]
    say = (lambda *a, **k: None) if quiet else click.echo
    say(
        f"rendering and segmenting {len(truth)} frames of '{scenario_name}' "
        f"({camera.width}x{camera.height}, k={points})"
    )
    t0 = time.perf_counter()
    noise = SensorNoise(axial_sigma_m_at_1m=axial_sigma_m_at_1m, dropout=dropout)
    frames = prepare_synthetic(truth, model, camera, noise, n_points=points, seed=seed)
    say(f"tracking with every method ({time.perf_counter() - t0:.0f} s so far)")
    runs = run_experiment(frames, model, None, None, n_points=points)
    say("")
    say(summary_table(runs))
    if out is not None:
        setup = {"scenario": scenario_name, "frames": len(truth), "frame step": step, "target points": points,
                 "camera": f"{camera.width}x{camera.height}, fx {camera.fx:g}", "seed": seed,
                 "depth noise at 1 m (m)": axial_sigma_m_at_1m, "dropout": dropout}  # fmt: skip
        path = write_report(out, runs, frames, model, f"handik evaluation: {scenario_name}", setup)
        say(f"\nreport: {path} ({time.perf_counter() - t0:.0f} s in all)")
    return results_json(runs)


@click.command()
@click.option("--scenario", "scenario_name", default="benchmark", show_default=True, help="Built-in scenario.")
@click.option("--step", default=1, show_default=True, help="Use every n-th frame.")
@click.option("--points", default=256, show_default=True, help="Target points per frame.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), help="Report folder.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object keyed by method label.")
@click.option("--seed", default=0, show_default=True)
@click.option("--axial-sigma-m-at-1m", default=0.0015, show_default=True, help="Depth noise at 1 m (grows with z^2).")
@click.option("--dropout", default=0.01, show_default=True, help="Probability of a missing pixel on the hand.")
def evaluate(scenario_name, step, points, out, as_json, seed, axial_sigma_m_at_1m, dropout) -> None:
    """Track a synthetic scenario with every method of the paper and compare the errors."""
    results = run_evaluation(scenario_name, step, points, out, seed, as_json, axial_sigma_m_at_1m, dropout)
    if as_json:
        click.echo(json.dumps(results, indent=2))


@click.command()
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("handik-demo"), show_default=True)
@click.option("--step", default=2, show_default=True, help="Use every n-th frame of the benchmark.")
def demo(out: Path, step: int) -> None:
    """The main job: the paper's comparison on the built-in benchmark, with a report."""
    run_evaluation("benchmark", step, 256, out, 0, quiet=False)
