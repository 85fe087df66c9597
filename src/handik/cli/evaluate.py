"""``handik evaluate`` and ``handik demo``: the paper's comparison of methods, with a report."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from handik.files import dumps_json


def run_evaluation(
    scenario_name: str,
    step: int,
    points: int,
    out: Path | None,
    seed: int,
    quiet: bool,
    axial_sigma_m_at_1m: float = 0.0015,
    dropout: float = 0.01,
    backend: str = "fast",
    recording: Path | None = None,
    ground_truth: Path | None = None,
    synergy_model: Path | None = None,
) -> dict:
    """Render the scenario (or read ``recording`` and its ground truth), track it with every
    method (the synergy methods in the subspaces of ``synergy_model``, default the posture
    database's), write the report; returns the JSON dict."""
    import numpy as np

    from handik.evaluate.experiments import prepare_recording, prepare_synthetic, run_experiment, scenario_truth
    from handik.evaluate.report import REPORT_FILES, results_json, summary_table, write_report
    from handik.hand.model import HandModel
    from handik.outputs import claim, output_folder
    from handik.sensor.camera import CameraIntrinsics
    from handik.synthetic.render import SensorNoise
    from handik.tracker import BACKENDS

    # refused before anything is written (handik.outputs); created and locked for the command
    outputs = [output_folder("--out", out, REPORT_FILES)]
    click.get_current_context().with_resource(claim(outputs, inputs=[recording, ground_truth, synergy_model]))
    model = HandModel.default()
    synergy = None
    if synergy_model is not None:
        from handik.synergy.pca import SynergyModel

        synergy = SynergyModel.load(synergy_model)
    say = (lambda *a, **k: None) if quiet else click.echo
    t0 = time.perf_counter()
    if backend == "fast":  # a first run compiles the kernels as a step of its own (out of the bars and the fps)
        from handik.run.warmup import compile_kernels

        compile_kernels(lambda text: click.echo(text, err=True), model)
        t0 = time.perf_counter()

    def bar(length: int, label: str):
        return click.progressbar(length=length, label=label, file=sys.stderr, show_pos=True)

    if recording is not None:
        from handik.io.pose_csv import read_theta_csv
        from handik.sensor.recording import Recording

        rec = Recording(recording)
        camera = rec.camera
        if ground_truth is not None:
            _, truth = read_theta_csv(ground_truth)
        elif rec.ground_truth is not None:
            truth = rec.ground_truth
        else:
            raise ValueError(f"{rec.path}: no ground_truth.csv; give one with --ground-truth FILE")
        title = f"handik evaluation: {rec.path.name}"
        n = len(range(0, len(rec), step))
        with bar(n, f"segmenting {n} frames of {rec.path} ({camera.width}x{camera.height}, k={points})") as shown:
            frames = prepare_recording(rec, truth, points, seed, shown.update, step)
        setup = {"recording": str(rec.path), "frames": len(frames.truth), "frame step": step, "target points": points,
                 "camera": f"{camera.width}x{camera.height}, fx {camera.fx:g}", "backend": backend}  # fmt: skip
    else:
        camera = CameraIntrinsics.default()
        truth = scenario_truth(scenario_name, model, step)
        title = f"handik evaluation: {scenario_name}"
        noise = SensorNoise(axial_sigma_m_at_1m=axial_sigma_m_at_1m, dropout=dropout)
        source_frames = np.arange(0, len(truth) * step, step)
        size = f"{camera.width}x{camera.height}, k={points}"
        label = f"rendering and segmenting {len(truth)} frames of '{scenario_name}' ({size})"
        with bar(len(truth), label) as shown:
            frames = prepare_synthetic(truth, model, camera, noise, n_points=points, seed=seed,
                                       source_frames=source_frames, progress=shown.update)  # fmt: skip
        setup = {"scenario": scenario_name, "frames": len(truth), "frame step": step, "target points": points,
                 "camera": f"{camera.width}x{camera.height}, fx {camera.fx:g}", "seed": seed,
                 "depth noise at 1 m (m)": axial_sigma_m_at_1m, "dropout": dropout, "backend": backend}  # fmt: skip
    from handik.evaluate.experiments import COMPARED_METHODS

    n = len(frames.truth) * len(COMPARED_METHODS)
    with bar(n, f"tracking with {len(COMPARED_METHODS)} methods ({time.perf_counter() - t0:.0f} s so far)") as shown:
        runs = run_experiment(frames, model, synergy, n_points=points, backend=BACKENDS[backend],
                              progress=shown.update)  # fmt: skip
    say("")
    say(summary_table(runs))
    if out is not None:
        report = write_report(out, runs, frames, model, title, setup)
        say(f"\nreport: {report} ({time.perf_counter() - t0:.0f} s in all)")
    return results_json(runs)


@click.command()
@click.argument("recording", required=False, type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--ground-truth", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Ground-truth CSV of RECORDING (default: its ground_truth.csv).")  # fmt: skip
@click.option("--scenario", "scenario_name", default="benchmark", show_default=True,
              help="Built-in scenario (without RECORDING).")  # fmt: skip
@click.option("--step", default=1, show_default=True, type=click.IntRange(min=1), help="Use every n-th frame.")
@click.option("--points", default=256, show_default=True, type=click.IntRange(min=1), help="Target points per frame.")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), help="Report folder.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON object keyed by method label.")
@click.option("--seed", default=0, show_default=True)
@click.option("--axial-sigma-m-at-1m", default=0.0015, show_default=True, type=click.FloatRange(min=0),
              help="Depth noise at 1 m (grows with z^2), of the rendered scenario (not for RECORDING).")  # fmt: skip
@click.option("--dropout", default=0.01, show_default=True, type=click.FloatRange(0, 1),
              help="Probability of a missing pixel on the rendered hand (not for RECORDING).")  # fmt: skip
@click.option("--backend", type=click.Choice(["fast", "reference"]), default="fast", show_default=True,
              help="Kernels: compiled, or their NumPy/SciPy specifications (the same results, slower).")  # fmt: skip
@click.option("--synergy-model", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Synergy model .npz (handik postures build, handik learn) for the methods' subspaces.")  # fmt: skip
def evaluate(recording, ground_truth, scenario_name, step, points, out, as_json, seed, axial_sigma_m_at_1m, dropout,
             backend, synergy_model) -> None:  # fmt: skip
    """Track a synthetic scenario (or RECORDING with its ground truth) with every method of the
    paper, and adaptive-soft beyond it, and compare the errors."""
    if ground_truth is not None and recording is None:
        raise click.UsageError("--ground-truth needs a RECORDING")
    if recording is not None:  # a recording has its own noise: refuse what would be silently ignored
        ctx = click.get_current_context()
        given = [name for name in ("scenario_name", "axial_sigma_m_at_1m", "dropout")
                 if ctx.get_parameter_source(name) == click.core.ParameterSource.COMMANDLINE]  # fmt: skip
        if given:
            names = ", ".join({"scenario_name": "--scenario"}.get(n, "--" + n.replace("_", "-")) for n in given)
            raise click.UsageError(f"{names}: for a rendered scenario, not for RECORDING (its noise is its own)")
    results = run_evaluation(scenario_name, step, points, out, seed, as_json, axial_sigma_m_at_1m, dropout, backend,
                             recording, ground_truth, synergy_model)  # fmt: skip
    if as_json:
        click.echo(dumps_json(results, indent=2))


@click.command()
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), default=Path("handik-demo"), show_default=True)
@click.option("--step", default=2, show_default=True, type=click.IntRange(min=1),
              help="Use every n-th frame of the benchmark.")  # fmt: skip
@click.option("--synergy-model", type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Synergy model .npz (handik postures build, handik learn) for the methods' subspaces.")  # fmt: skip
def demo(out: Path, step: int, synergy_model: Path | None) -> None:
    """The main job: the paper's comparison on the built-in benchmark (and adaptive-soft beyond
    it), with a report."""
    run_evaluation("benchmark", step, 256, out, 0, quiet=False, synergy_model=synergy_model)
