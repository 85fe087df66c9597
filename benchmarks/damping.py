"""How the frame-to-frame damping changes every method's error, over noise seeds.

Run: ``python benchmarks/damping.py [--pairs 1e-9/1e-9,1e-5/3e-4] [--seeds 0,1,2]
[--scenario benchmark] [--scenario-seed 0] [--noisy] [--step 2]`` (prints; no asserts; about 10 s per seed and
pair on 2 cores with the default sensor noise). Each pair is ``damping/subspace_damping`` of
:class:`handik.tracker.TrackerConfig`: the paper's ``D`` in the full space (the ``full`` method
and every refinement) and per coefficient of a synergy subspace. ``--noisy`` renders with
Kinect-like noise (6 mm at 1 m, 5 % dropout) and keeps 64 points, as in ``docs/evaluation.md``.
Every method of the paper tracks the same prepared frames from the first true pose; the table
gives each method's mean joint-angle error per pair, its mean over the seeds and the spread.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from handik.evaluate.experiments import PAPER_METHODS, prepare_synthetic, run_method
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pairs", default="1e-9/1e-9,1e-5/3e-4", help="damping/subspace_damping, comma-separated")
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--scenario", default="benchmark")
    parser.add_argument("--noisy", action="store_true")
    parser.add_argument("--scenario-seed", type=int, default=0, help="Which postures `natural` draws.")
    parser.add_argument("--step", type=int, default=2)
    parser.add_argument("--methods", default=",".join(PAPER_METHODS))
    args = parser.parse_args()
    pairs = [tuple(float(v) for v in pair.split("/")) for pair in args.pairs.split(",")]
    seeds = [int(s) for s in args.seeds.split(",")]
    methods = args.methods.split(",")
    model, camera = HandModel.default(), CameraIntrinsics.default()
    truth = scenario(args.scenario, model, args.scenario_seed).theta[:: args.step]
    noise = SensorNoise(axial_sigma_m_at_1m=0.006, dropout=0.05) if args.noisy else None
    errors = {}  # (pair, method) -> per seed
    for seed in seeds:
        frames = prepare_synthetic(truth, model, camera, noise, n_points=64 if args.noisy else 256, seed=seed)
        for damping, subspace_damping in pairs:
            for method in methods:
                config = replace(PAPER_METHODS[method], damping=damping, subspace_damping=subspace_damping)
                run = run_method(method, config, frames, model)
                errors.setdefault((damping, subspace_damping, method), []).append(run.summary.joint_error_deg)
    print(f"{args.scenario} (scenario seed {args.scenario_seed}), every {args.step}. frame, "
          f"{'noisy, 64' if args.noisy else 'default noise, 256'} points, noise seeds {args.seeds}: "
          "mean joint-angle error (deg)")  # fmt: skip
    print(f"{'damping':>8} {'subspace':>9} {'method':<14} {'mean':>6} {'min':>6} {'max':>6}  per seed")
    for (damping, subspace_damping, method), values in errors.items():
        v = np.array(values)
        print(f"{damping:>8g} {subspace_damping:>9g} {method:<14} {v.mean():6.2f} {v.min():6.2f} {v.max():6.2f}  "
              + " ".join(f"{x:.2f}" for x in v))  # fmt: skip


if __name__ == "__main__":
    main()
