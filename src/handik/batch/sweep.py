"""``handik sweep``: the paper's evaluation over a grid of scenarios, noise seeds, methods and settings.

One point of the grid is one evaluation, one task: a built-in scenario rendered with the sensor
noise of one seed and segmented once, then tracked by every method asked for with the point's
tracker settings, exactly as ``handik evaluate`` does it (the same library calls in the same
order, so the errors are the same to the last digit). With an output folder ``DIR``:

- ``DIR/runs/KEY.json``: each evaluation's parameters and results, written whole as soon as it
  finishes; KEY is ``SCENARIO-seedN-`` and a hash of the parameters. A re-run skips every point
  whose file is there with the same parameters, so a killed sweep loses nothing finished;
- ``DIR/sweep.csv`` and ``DIR/sweep.json``: one row per evaluation and method (:func:`rows_of`),
  in grid order;
- ``DIR/sweep.png``: the joint-angle error over the first setting that varies, one line per
  method, the mean over the seeds with their range (:func:`plot_sweep`).

The settings (``--set KEY=V1,V2``) are the scalar fields of
:class:`handik.tracker.TrackerConfig` (``damping``, ``subspace_damping``, ``rounds``, ...) and
the evaluation's own :data:`EVALUATION_DEFAULTS` (``step``, ``points``, the sensor noise, the
scenario's seed).
"""

from __future__ import annotations

import hashlib
import itertools
import time
from collections.abc import Callable, Sequence
from contextlib import closing
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from handik.batch.engine import LocalEngine, Outcome, RayEngine, Task, open_engine
from handik.batch.table import columns_of, write_table
from handik.evaluate.experiments import COMPARED_METHODS, prepare_synthetic, run_experiment, scenario_truth
from handik.evaluate.report import results_json
from handik.files import dumps_json, read_json, write_json_atomic
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.synergy.pca import SynergyModel
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import SCENARIO_NAMES
from handik.tracker import BACKENDS, TrackerConfig

# the evaluation's own settings, as handik evaluate's defaults (--step, --points, --axial-sigma-m-at-1m,
# --dropout; scenario_seed: which postures a drawn scenario, natural, draws)
EVALUATION_DEFAULTS = {"step": 1, "points": 256, "axial_sigma_m_at_1m": 0.0015, "dropout": 0.01, "scenario_seed": 0}
RUNS, TABLE_CSV, TABLE_JSON, PLOT = "runs", "sweep.csv", "sweep.json", "sweep.png"
OUTPUT_FILES = (TABLE_CSV, TABLE_JSON, PLOT)
METRICS = ("joint_error_deg", "constraint_error_mm", "joint_position_error_mm", "within_20mm", "within_30mm",
           "within_40mm", "frames", "fps")  # fmt: skip


def tracker_settings() -> dict[str, type]:
    """The :class:`TrackerConfig` fields ``--set`` may set, with their types (the scalar ones;
    ``method`` is ``--methods``, ``n_points`` is ``points``)."""
    default = {f.name: getattr(TrackerConfig(), f.name) for f in fields(TrackerConfig)}
    return {name: type(value) for name, value in default.items()
            if name not in ("method", "n_points") and isinstance(value, (bool, int, float, str))}  # fmt: skip


def settable() -> dict[str, type]:
    """Every name ``--set`` takes, with its type."""
    return {**{key: type(value) for key, value in EVALUATION_DEFAULTS.items()}, **tracker_settings()}


_TRUE, _FALSE = ("1", "true", "yes", "on"), ("0", "false", "no", "off")


def _value(key: str, text: str, kind: type):
    try:
        if kind is bool:
            if text.lower() not in _TRUE + _FALSE:
                raise ValueError
            return text.lower() in _TRUE
        return kind(text)
    except ValueError:
        raise ValueError(f"--set {key}: {text!r} is not a {kind.__name__}") from None


def parse_set(text: str) -> list[dict]:
    """The grid points of one ``--set``: ``"damping=1e-6,1e-5"`` -> ``[{damping: 1e-6},
    {damping: 1e-5}]``; several names joined by ``/`` take their values together
    (``"damping/subspace_damping=1e-9/1e-9,1e-5/3e-4"``: two points, not four)."""
    names, sep, values = text.partition("=")
    keys = [k.strip() for k in names.split("/")]
    known = settable()
    if not sep or not all(keys) or not values.strip():
        raise ValueError(f"--set {text!r}: expected KEY=V1,V2,... (or K1/K2=A1/B1,A2/B2)")
    for key in keys:
        if key not in known:
            raise ValueError(f"--set: unknown setting {key!r}; choose from {', '.join(sorted(known))}")
    points = []
    for item in values.split(","):
        parts = item.strip().split("/")
        if len(parts) != len(keys):
            raise ValueError(f"--set {names}: {item!r} has {len(parts)} values for {len(keys)} names")
        points.append({key: _value(key, part.strip(), known[key]) for key, part in zip(keys, parts, strict=True)})
    return points


def grid_points(sets: Sequence[str]) -> list[dict]:
    """The product of several ``--set`` (each point's values, the first ``--set`` varying slowest)."""
    grids = [parse_set(text) for text in sets]
    keys = [key for grid in grids for key in grid[0]]
    if len(set(keys)) != len(keys):
        raise ValueError(f"--set: a setting is given twice ({', '.join(keys)})")
    return [{k: v for point in combo for k, v in point.items()} for combo in itertools.product(*grids)]


def parse_seeds(text: str) -> list[int]:
    """``"0-3,8"`` -> ``[0, 1, 2, 3, 8]`` (noise seeds)."""
    seeds = []
    try:
        for item in filter(None, (part.strip() for part in text.split(","))):
            first, dash, last = item.partition("-")
            seeds += list(range(int(first), int(last) + 1)) if dash else [int(item)]
    except ValueError:
        raise ValueError(f"--seeds {text!r}: expected seeds such as 0-7 or 0,2,5") from None
    if not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {text!r}: expected distinct seeds of 0 or more, such as 0-7")
    return seeds


@dataclass(frozen=True)
class Sweep:
    """A grid of evaluations.

    Attributes
    ----------
    scenarios : tuple of str
        Built-in scenarios (:data:`handik.synthetic.scenarios.SCENARIO_NAMES`).
    seeds : tuple of int
        Sensor-noise seeds (``handik evaluate --seed``).
    methods : tuple of str
        Labels of :data:`handik.evaluate.experiments.COMPARED_METHODS`, tracked in this order.
    points : tuple of dict
        The settings of each grid point (:func:`grid_points`; ``({},)``: only the defaults).
    fixed : dict
        Evaluation settings for every point (keys of :data:`EVALUATION_DEFAULTS`).
    backend : {"fast", "reference"}
    synergy_model : str or None
        A synergy model ``.npz`` for the methods' subspaces (absolute path; None: the default).
    """

    scenarios: tuple[str, ...] = ("benchmark",)
    seeds: tuple[int, ...] = (0,)
    methods: tuple[str, ...] = tuple(COMPARED_METHODS)
    points: tuple[dict, ...] = ({},)
    fixed: dict = field(default_factory=dict)
    backend: str = "fast"
    synergy_model: str | None = None

    @property
    def swept(self) -> list[str]:
        """The names the grid points set, in their order."""
        return list(dict.fromkeys(key for point in self.points for key in point))

    def check(self) -> None:
        """``ValueError`` for a scenario, method or setting that does not exist or that the tracker refuses."""
        for name in self.scenarios:
            if name not in SCENARIO_NAMES:
                raise ValueError(f"unknown scenario {name!r}; choose from {', '.join(SCENARIO_NAMES)}")
        for label in self.methods:
            if label not in COMPARED_METHODS:
                raise ValueError(f"unknown method {label!r}; choose from {', '.join(COMPARED_METHODS)}")
        if not (self.scenarios and self.seeds and self.methods and self.points):
            raise ValueError("a sweep needs at least one scenario, seed, method and grid point")
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown backend {self.backend!r}; choose from {', '.join(BACKENDS)}")
        for key in self.fixed:
            if key not in EVALUATION_DEFAULTS:
                raise ValueError(f"{key!r} is no evaluation setting; choose from {', '.join(EVALUATION_DEFAULTS)}")
        for params in self.evaluations():
            _check_evaluation(params)

    def evaluations(self) -> list[dict]:
        """The parameters of every evaluation (one task each), in grid order: scenario, then
        grid point, then seed."""
        tracker = tracker_settings()
        out = []
        for scenario, point, seed in itertools.product(self.scenarios, self.points, self.seeds):
            evaluation = {**EVALUATION_DEFAULTS, **self.fixed, **{k: v for k, v in point.items() if k not in tracker}}
            out.append({"scenario": scenario, "seed": seed, **evaluation, "backend": self.backend,
                        "synergy_model": self.synergy_model, "methods": list(self.methods),
                        "settings": {k: v for k, v in point.items() if k in tracker}})  # fmt: skip
        return out


def _check_evaluation(params: dict) -> None:
    for key in ("step", "points"):
        if params[key] < 1:
            raise ValueError(f"{key} must be 1 or more, got {params[key]}")
    for key in ("axial_sigma_m_at_1m", "dropout"):
        if not (np.isfinite(params[key]) and params[key] >= 0):
            raise ValueError(f"{key} must be a non-negative number, got {params[key]}")
    if params["dropout"] > 1:
        raise ValueError(f"dropout is a probability (0 to 1), got {params['dropout']}")
    for label in params["methods"]:  # the tracker's own checks of its settings
        replace(COMPARED_METHODS[label], n_points=params["points"], **params["settings"])


def key_of(params: dict) -> str:
    """The file name (without ``.json``) of an evaluation's result."""
    digest = hashlib.sha1(dumps_json(params, sort_keys=True).encode()).hexdigest()[:12]
    return f"{params['scenario']}-seed{params['seed']}-{digest}"


def label_of(params: dict, swept: Sequence[str] = ()) -> str:
    """The evaluation as a person reads it: ``benchmark seed 3 damping=1e-05``."""
    values = {key: params["settings"].get(key, params.get(key)) for key in swept}
    shown = [f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in values.items()]
    return " ".join([params["scenario"], f"seed {params['seed']}", *shown])


def evaluate_point(params: dict, analyse: Callable | None = None) -> dict:
    """One evaluation (a task of a sweep), as ``handik evaluate`` runs it for a scenario.

    Parameters
    ----------
    params : dict
        One of :meth:`Sweep.evaluations`.
    analyse : callable, optional
        ``analyse(params, frames, runs) -> JSON-able``: more results from the prepared frames
        and the methods' runs (a benchmark's own tables), kept as ``extra``.

    Returns
    -------
    dict
        ``{"params", "methods": {label: results (handik evaluate --json)}, "seconds", "extra"}``.
    """
    started = time.perf_counter()
    model, camera = HandModel.default(), CameraIntrinsics.default()
    synergy = SynergyModel.load(params["synergy_model"]) if params["synergy_model"] is not None else None
    truth = scenario_truth(params["scenario"], model, params["step"], params["scenario_seed"])
    noise = SensorNoise(axial_sigma_m_at_1m=params["axial_sigma_m_at_1m"], dropout=params["dropout"])
    frames = prepare_synthetic(truth, model, camera, noise, n_points=params["points"], seed=params["seed"])
    methods = {label: replace(COMPARED_METHODS[label], **params["settings"]) for label in params["methods"]}
    runs = run_experiment(frames, model, synergy, methods, n_points=params["points"],
                          backend=BACKENDS[params["backend"]])  # fmt: skip
    extra = analyse(params, frames, runs) if analyse is not None else None
    return {"params": params, "methods": results_json(runs), "seconds": time.perf_counter() - started, "extra": extra}


def rows_of(result: dict, swept: Sequence[str] = ()) -> list[dict]:
    """One evaluation's rows, one per method: its parameters (the scenario, the seed, the
    evaluation settings, each swept tracker setting), the method and its errors."""
    params = result["params"]
    base = {"scenario": params["scenario"], "scenario_seed": params["scenario_seed"], "seed": params["seed"],
            **{key: params[key] for key in EVALUATION_DEFAULTS if key != "scenario_seed"},
            **{key: params["settings"][key] for key in swept if key in params["settings"]}}  # fmt: skip
    return [{**base, "method": label, **{key: values.get(key) for key in METRICS}}
            for label, values in result["methods"].items()]  # fmt: skip


@dataclass
class SweepPlan:
    """The evaluations of a sweep (:func:`plan_sweep`): the ``tasks`` to run and the ``results``
    found complete (by key), in grid order (``keys``)."""

    sweep: Sweep
    out: Path | None
    keys: list[str]
    labels: dict[str, str]
    tasks: list[Task]
    results: dict[str, dict]


def plan_sweep(sweep: Sweep, out: str | Path | None = None, analyse: Callable | None = None) -> SweepPlan:
    """Check ``sweep`` and find its evaluations that ``out/runs`` holds already (skipped).

    ``analyse`` (see :func:`evaluate_point`) is part of each evaluation's parameters by its name.
    The caller has claimed ``out`` (:func:`handik.outputs.claim`); None: nothing is kept."""
    sweep.check()
    out = Path(out) if out is not None else None
    plan = SweepPlan(sweep, out, [], {}, [], {})
    for params in sweep.evaluations():
        if analyse is not None:
            params["analyse"] = getattr(analyse, "__qualname__", None) or type(analyse).__name__
        key = key_of(params)
        plan.keys.append(key)
        plan.labels[key] = label_of(params, sweep.swept)
        before = _finished(out / RUNS / f"{key}.json", params) if out is not None else None
        if before is not None:
            plan.results[key] = before
        else:
            plan.tasks.append(Task(key, plan.labels[key], evaluate_point, (params, analyse)))
    return plan


def _finished(path: Path, params: dict) -> dict | None:
    if not path.is_file():
        return None
    try:
        result = read_json(path, "sweep result")
    except ValueError:  # damaged: run it again
        return None
    return result if isinstance(result, dict) and result.get("params") == params else None


@dataclass
class SweepRun:
    """Results of :func:`run_sweep`.

    Attributes
    ----------
    results : list of dict
        Every finished evaluation (:func:`evaluate_point`'s dict), in grid order.
    rows : list of dict
        The table: one row per evaluation and method (:func:`rows_of`).
    failed : list of (label, reason)
    resumed : int
        Evaluations found finished before.
    interrupted : bool
    """

    results: list[dict] = field(default_factory=list)
    rows: list[dict] = field(default_factory=list)
    failed: list[tuple[str, str]] = field(default_factory=list)
    resumed: int = 0
    interrupted: bool = False


def run_sweep(plan: SweepPlan, engine: LocalEngine | RayEngine | None,
              on_outcome: Callable[[Outcome], None] | None = None) -> SweepRun:  # fmt: skip
    """Run the evaluations of ``plan`` on ``engine`` (None: there must be none left), keeping
    each result in ``out/runs`` as it finishes; then write the table and the plot (also when
    stopped: of what finished). ``KeyboardInterrupt`` is raised again after that."""
    if engine is None and plan.tasks:
        raise ValueError("a sweep with evaluations to run needs an engine")
    results = dict(plan.results)
    run = SweepRun(resumed=len(plan.results))
    if plan.out is not None:
        (plan.out / RUNS).mkdir(exist_ok=True)
    try:
        if plan.tasks:
            with closing(engine.run(plan.tasks)) as outcomes:
                for outcome in outcomes:
                    if outcome.ok:
                        results[outcome.task.key] = outcome.value
                        if plan.out is not None:
                            write_json_atomic(plan.out / RUNS / f"{outcome.task.key}.json", outcome.value)
                    else:
                        run.failed.append((outcome.task.label, outcome.error))
                    if on_outcome is not None:
                        on_outcome(outcome)
    except KeyboardInterrupt:
        run.interrupted = True
        raise
    finally:
        run.results = [results[key] for key in plan.keys if key in results]
        swept = plan.sweep.swept
        run.rows = [row for result in run.results for row in rows_of(result, swept)]
        if plan.out is not None:
            write_sweep(plan.out, run, swept, engine.description if engine else None)
    return run


def evaluate_grid(sweep: Sweep, ray: str = "local", workers: int | None = None, analyse: Callable | None = None,
                  say: Callable[[str], None] | None = None) -> SweepRun:  # fmt: skip
    """Every evaluation of ``sweep`` on the engine ``ray`` names (:func:`open_engine`), nothing
    kept on disk (the studies in ``benchmarks/``); ``say`` gets the engine's line and each
    evaluation's end. ``RuntimeError`` if any evaluation failed."""
    plan = plan_sweep(sweep, None, analyse)
    with open_engine(ray, workers) as engine:
        if say is not None:
            say(engine.note or f"{len(plan.tasks)} evaluations on {engine.description}")
        report = None if say is None else (lambda o: say(f"{o.task.label}: {'ok' if o.ok else o.error}"))
        run = run_sweep(plan, engine, report)
    if run.failed:
        raise RuntimeError("; ".join(f"{label}: {why}" for label, why in run.failed))
    return run


def write_sweep(out: Path, run: SweepRun, swept: Sequence[str], engine: str | None) -> None:
    """``sweep.csv``, ``sweep.json`` and ``sweep.png`` of ``run`` in ``out``."""
    columns = columns_of(run.rows, ["scenario", "scenario_seed", "seed", *EVALUATION_DEFAULTS, *swept, "method"])
    extra = {"swept": list(swept), "engine": engine, "interrupted": run.interrupted,
             "failed": [{"evaluation": label, "reason": why} for label, why in run.failed]}  # fmt: skip
    write_table(out / TABLE_CSV, out / TABLE_JSON, run.rows, columns, extra)
    plot_sweep(run.rows, swept, out / PLOT)


def seed_summary(rows: Sequence[dict], swept: Sequence[str], metric: str = "joint_error_deg") -> list[dict]:
    """``metric`` over the seeds: one entry per scenario, swept values and method (in the
    order of ``rows``), with ``values`` (per seed), ``mean``, ``min`` and ``max``."""
    groups: dict[tuple, dict] = {}
    for row in rows:
        key = (row["scenario"], *(row.get(k) for k in swept), row["method"])
        entry = groups.setdefault(key, {"scenario": row["scenario"], **{k: row.get(k) for k in swept},
                                        "method": row["method"], "seeds": [], "values": []})  # fmt: skip
        value = row.get(metric)
        entry["seeds"].append(row["seed"])
        entry["values"].append(np.nan if value is None else value)
    for entry in groups.values():
        v = np.array(entry["values"], dtype=float)
        entry.update(mean=float(v.mean()), min=float(v.min()), max=float(v.max()))
    return list(groups.values())


def plot_sweep(rows: Sequence[dict], swept: Sequence[str], path: str | Path) -> None:
    """The joint-angle error (deg), mean over the seeds with their range, one panel per scenario:
    over the first swept setting with more than one value (one line per method and value of
    the other swept settings), else one bar per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    summary = seed_summary(rows, swept)
    scenarios = list(dict.fromkeys(entry["scenario"] for entry in summary)) or ["(no results)"]
    varying = [k for k in swept if len({repr(e[k]) for e in summary}) > 1 and
               all(isinstance(e[k], (int, float)) and not isinstance(e[k], bool) for e in summary)]  # fmt: skip
    x_key = varying[0] if varying else None
    fig, axes = plt.subplots(1, len(scenarios), figsize=(5.2 * len(scenarios), 3.8), squeeze=False)
    for ax, scenario in zip(axes[0], scenarios, strict=True):
        entries = [e for e in summary if e["scenario"] == scenario]
        if x_key is None:
            labels = [e["method"] for e in entries]
            means = [e["mean"] for e in entries]
            spread = [[e["mean"] - e["min"] for e in entries], [e["max"] - e["mean"] for e in entries]]
            ax.bar(range(len(entries)), means, yerr=spread, capsize=3, color="#4c72b0")
            ax.set_xticks(range(len(entries)), labels, rotation=30, ha="right", fontsize=8)
        else:
            lines: dict[str, list] = {}
            for e in entries:
                others = ", ".join(f"{k}={e[k]:g}" if isinstance(e[k], float) else f"{k}={e[k]}"
                                   for k in swept if k != x_key)  # fmt: skip
                lines.setdefault(e["method"] + (f", {others}" if others else ""), []).append(e)
            for label, line in lines.items():
                line.sort(key=lambda e: e[x_key])
                x = [e[x_key] for e in line]
                ax.plot(x, [e["mean"] for e in line], marker="o", lw=1.3, label=label)
                ax.fill_between(x, [e["min"] for e in line], [e["max"] for e in line], alpha=0.15)
            xs = [e[x_key] for e in entries]
            if min(xs) > 0 and max(xs) / min(xs) >= 10:  # settings such as a damping span decades
                ax.set_xscale("log")
            ax.set_xlabel(x_key)
            ax.legend(fontsize=7)
        seeds = sorted({s for e in entries for s in e["seeds"]})
        ax.set_title(f"{scenario}: {len(seeds)} noise seed{'s' if len(seeds) != 1 else ''}", fontsize=10)
        ax.set_ylabel("joint-angle error (deg)")
        ax.grid(alpha=0.3)
    fig.suptitle("mean over the seeds, shaded / bars: their range", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
