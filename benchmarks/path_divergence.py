"""Where the fast and the reference path part on a long sequence, and why (issue #9).

Run: ``python benchmarks/path_divergence.py [--method full] [--step 2] [--seed 0]`` (prints; no asserts;
about a minute and a half for ``full`` on 2 cores). Both paths track the same prepared frames of
the ``benchmark`` scenario; the script prints both mean joint-angle errors, the first frames at
which the estimates differ by more than 1e-12 ... 1e-3, and for the first frame past 1e-9 the
spectrum of the damped normal equations there: a near-singular direction amplifies the
rounding differences of the two summation orders.
"""

from __future__ import annotations

import argparse
from dataclasses import replace

import numpy as np

from handik.evaluate.experiments import PAPER_METHODS, prepare_synthetic, run_method
from handik.hand.layout import PARAM_NAMES
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.scenarios import scenario
from handik.solve.ik import IKSolver
from handik.tracker import default_synergy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", default="full", choices=sorted(PAPER_METHODS))
    parser.add_argument("--step", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0, help="Sensor-noise seed.")
    args = parser.parse_args()
    model, camera = HandModel.default(), CameraIntrinsics.default()
    truth = scenario("benchmark", model).theta[:: args.step]
    frames = prepare_synthetic(truth, model, camera, n_points=256, seed=args.seed)
    synergy = default_synergy()
    runs = {}
    for path in ("fast", "reference"):
        config = replace(PAPER_METHODS[args.method], path=path)
        runs[path] = run_method(args.method, config, frames, model, synergy.basis, synergy.mean)
        print(f"{path:<10} joint-angle error {runs[path].summary.joint_error_deg:.6f} deg")
    difference = np.abs(runs["fast"].theta - runs["reference"].theta).max(axis=1)
    for tolerance in (1e-12, 1e-9, 1e-6, 1e-3):
        beyond = np.flatnonzero(difference > tolerance)
        first = int(beyond[0]) if len(beyond) else None
        print(f"difference > {tolerance:g}: {len(beyond)} frames, the first: {first}")
    beyond = np.flatnonzero(difference > 1e-9)
    if not len(beyond) or beyond[0] == 0:
        return
    frame = int(beyond[0])
    config = replace(PAPER_METHODS[args.method], path="reference")
    systems = []
    # the full-space system (of the refinement, for a subspace method), with its damping
    full_space = config.ik_config() if args.method == "full" else config.refine_config()
    solver = IKSolver(model, full_space, "reference")
    original = np.linalg.solve

    def keep(A, b):
        systems.append(A.copy())
        return original(A, b)

    np.linalg.solve = keep
    try:
        solver.solve(frames.points[frame], runs["reference"].theta[frame - 1])
    finally:
        np.linalg.solve = original
    A = systems[-1]
    eigenvalues, vectors = np.linalg.eigh(A)
    print(f"\nframe {frame}, last system of its solve: eigenvalues {eigenvalues[0]:.2e}, {eigenvalues[1]:.2e}, "
          f"{eigenvalues[2]:.2e} ... {eigenvalues[-1]:.2e}")  # fmt: skip
    for k in range(3):
        top = np.argsort(-np.abs(vectors[:, k]))[:2]
        print(f"  direction {k}: " + ", ".join(f"{PARAM_NAMES[t]} {vectors[t, k]:+.3f}" for t in top))


if __name__ == "__main__":
    main()
