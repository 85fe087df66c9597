"""Why the paper's ordering of methods does or does not hold on a scenario (issue #6).

Run: ``python benchmarks/ordering.py [--scenario benchmark] [--step 2] [--seeds 0,1,2,3]``
(prints; no asserts; about a minute per seed on 2 cores). For each method of the paper:

1. the joint-angle error per part of the ``benchmark`` scenario, beside how well the fixed PCA
   spaces can represent each part at all (the error of the true postures projected onto them);
2. the error per finger and frame, split by how much of the finger the sensor sees (its share
   of the target points at the true pose): where each method loses, on seen or on hidden fingers;
3. the spread of the mean error over sensor-noise seeds (how much of a difference between two
   methods is only the noise draw).

The seeds are a sweep (:mod:`handik.batch.sweep`): one evaluation per seed, on Ray workers where
Ray is installed (``--ray``, ``--workers`` as for ``handik sweep``; ``--ray off``: in this
process); tables 1 and 2 are made in the first seed's evaluation, from its frames and runs.
"""

from __future__ import annotations

import argparse
import sys
from functools import partial

import numpy as np

from handik.batch.sweep import Sweep, evaluate_grid, seed_summary
from handik.geometry.capsules import closest_points
from handik.hand.kinematics import capsules
from handik.hand.layout import FINGERS, N_POSE
from handik.hand.model import HandModel
from handik.solve.subspace import Subspace
from handik.synergy.pca import SynergyModel
from handik.synthetic.scenarios import benchmark_parts

VISIBILITY = ((0.0, 0.005, "hidden (<0.5% of points)"), (0.005, 0.05, "glimpsed (0.5-5%)"), (0.05, 1.01, "seen (>5%)"))


def finger_shares(model, frames, truth) -> np.ndarray:
    """(n, 5): each finger's share of a frame's target points, matched at the true pose."""
    finger_of = np.array([next((i for i, f in enumerate(FINGERS) if s.startswith(f)), -1) for s in model.segment_names])
    share = np.zeros((len(truth), len(FINGERS)))
    for i, (points, pose) in enumerate(zip(frames.points, truth, strict=True)):
        if len(points):
            finger = finger_of[closest_points(points, *capsules(model, pose))[0]]
            share[i] = [(finger == f).mean() for f in range(len(FINGERS))]
    return share


def part_and_visibility_tables(params, frames, runs, first_seed: int) -> str | None:
    """Tables 1 and 2 (the module docstring) of the first seed's evaluation (None for the others)."""
    if params["seed"] != first_seed:
        return None
    model, truth, step = HandModel.default(), frames.truth, params["step"]
    lines = [f"{params['scenario']}, every {step}. frame, k = {params['points']}, noise seed {params['seed']}\n"]
    if params["scenario"] == "benchmark":
        synergy = SynergyModel.default()
        parts = [(name, start // step, -(-stop // step)) for name, start, stop in benchmark_parts(model)]
        lines.append("1. joint-angle error (deg) per part; 'projection' rows: the truth projected onto the space")
        lines.append(f"{'':<22}" + "".join(f"{name:>15}" for name, _, _ in parts))
        for label, run in runs.items():
            lines.append(f"{label:<22}" + "".join(f"{run.joint_error_deg[a:b].mean():15.2f}" for _, a, b in parts))
        for l in (3, 6):
            space = Subspace.from_posture_basis(synergy.components_[:l].T, synergy.mean_)
            error = np.degrees(np.abs(space.project(truth)[:, N_POSE:] - truth[:, N_POSE:])).mean(axis=1)
            lines.append(f"{f'projection pca-{l}':<22}" + "".join(f"{error[a:b].mean():15.2f}" for _, a, b in parts))
    share = finger_shares(model, frames, truth)
    counts = [int(((share >= lo) & (share < hi)).sum()) for lo, hi, _ in VISIBILITY]
    lines.append("\n2. joint-angle error (deg) per finger and frame, by how much of the finger is seen")
    lines.append(
        f"{'':<22}" + "".join(f"{f'{name} n={c}':>28}" for (_, _, name), c in zip(VISIBILITY, counts, strict=True))
    )
    for label, run in runs.items():
        theta = np.array([r.theta for r in run.results])
        per_finger = np.degrees(np.abs(theta[:, N_POSE:] - truth[:, N_POSE:])).reshape(len(truth), 5, 4).mean(axis=2)
        cells = [per_finger[(share >= lo) & (share < hi)].mean() for lo, hi, _ in VISIBILITY]
        lines.append(f"{label:<22}" + "".join(f"{c:28.2f}" for c in cells))
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="benchmark")
    parser.add_argument("--step", type=int, default=2)
    parser.add_argument("--points", type=int, default=256)
    parser.add_argument("--seeds", default="0,1,2,3")
    parser.add_argument("--ray", default="local", help="local, auto, a cluster's ADDRESS, or off (as handik sweep)")
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    sweep = Sweep(scenarios=(args.scenario,), seeds=tuple(seeds), fixed={"step": args.step, "points": args.points})
    analyse = partial(part_and_visibility_tables, first_seed=seeds[0])
    run = evaluate_grid(sweep, args.ray, args.workers, analyse, say=lambda line: print(line, file=sys.stderr))
    print(run.results[0]["extra"])
    print(f"\n3. mean joint-angle error (deg) over noise seeds {seeds}: mean [min - max]")
    for e in seed_summary(run.rows, sweep.swept):
        print(f"{e['method']:<22}{e['mean']:8.2f}  [{e['min']:.2f} - {e['max']:.2f}]")


if __name__ == "__main__":
    main()
