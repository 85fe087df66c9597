"""How the frame-to-frame damping changes every method's error, over noise seeds.

Run: ``python benchmarks/damping.py [--pairs 1e-9/1e-9,1e-5/3e-4] [--seeds 0,1,2]
[--scenario benchmark] [--scenario-seed 0] [--noisy] [--step 2]`` (prints; no asserts; about 10 s per seed and
pair on 2 cores with the default sensor noise). Each pair is ``damping/subspace_damping`` of
:class:`handik.tracker.TrackerConfig`: the paper's ``D`` in the full space (the ``full`` method
and every refinement) and per coefficient of a synergy subspace. ``--noisy`` renders with
Kinect-like noise (6 mm at 1 m, 5 % dropout) and keeps 64 points, as in ``docs/evaluation.md``.
Every method of the paper tracks the same prepared frames from the first true pose; the table
gives each method's mean joint-angle error per pair, its mean over the seeds and the spread.
It is a sweep (:mod:`handik.batch.sweep`, ``handik sweep --set damping/subspace_damping=...``):
one evaluation per seed and pair, on Ray workers where Ray is installed (``--ray``, ``--workers``
as for ``handik sweep``; ``--ray off``: in this process).
"""

from __future__ import annotations

import argparse
import sys

from handik.batch.sweep import Sweep, evaluate_grid, seed_summary
from handik.evaluate.experiments import PAPER_METHODS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", default="1e-9/1e-9,1e-5/3e-4", help="damping/subspace_damping, comma-separated")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--scenario", default="benchmark")
    parser.add_argument("--noisy", action="store_true")
    parser.add_argument("--scenario-seed", type=int, default=0, help="Which postures `natural` draws.")
    parser.add_argument("--step", type=int, default=2)
    parser.add_argument("--methods", default=",".join(PAPER_METHODS))
    parser.add_argument("--ray", default="local", help="local, auto, a cluster's ADDRESS, or off (as handik sweep)")
    parser.add_argument("--workers", type=int, default=None)
    args = parser.parse_args()
    pairs = [tuple(float(v) for v in pair.split("/")) for pair in args.pairs.split(",")]
    noise = {"axial_sigma_m_at_1m": 0.006, "dropout": 0.05} if args.noisy else {}  # else the default SensorNoise
    sweep = Sweep(
        scenarios=(args.scenario,),
        seeds=tuple(int(s) for s in args.seeds.split(",")),
        methods=tuple(args.methods.split(",")),
        points=tuple({"damping": d, "subspace_damping": s} for d, s in pairs),
        fixed={"step": args.step, "points": 64 if args.noisy else 256, "scenario_seed": args.scenario_seed, **noise},
    )
    run = evaluate_grid(sweep, args.ray, args.workers, say=lambda line: print(line, file=sys.stderr))
    print(f"{args.scenario} (scenario seed {args.scenario_seed}), every {args.step}. frame, "
          f"{'noisy, 64' if args.noisy else 'default noise, 256'} points, noise seeds {args.seeds}: "
          "mean joint-angle error (deg)")  # fmt: skip
    print(f"{'damping':>8} {'subspace':>9} {'method':<14} {'mean':>6} {'min':>6} {'max':>6}  per seed")
    for e in seed_summary(run.rows, sweep.swept):
        print(f"{e['damping']:>8g} {e['subspace_damping']:>9g} {e['method']:<14} {e['mean']:6.2f} {e['min']:6.2f} "
              f"{e['max']:6.2f}  " + " ".join(f"{x:.2f}" for x in e["values"]))  # fmt: skip


if __name__ == "__main__":
    main()
