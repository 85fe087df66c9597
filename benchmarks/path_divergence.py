"""Where the fast and the reference backend part on a long sequence, and why.

Run: ``python benchmarks/path_divergence.py [--method full] [--step 2] [--seed 0]`` (prints; no
asserts; a few minutes for ``full`` on 2 cores). Both backends track the same prepared frames of
the ``benchmark`` scenario; the script prints both mean joint-angle errors, the first frames at
which the estimates differ by more than 1e-12 ... 1e-3, and for the first frame past 1e-9 the
spectrum of the damped full-space normal equations at the reference estimate there: a
near-singular direction amplifies the rounding differences of the two summation orders.
"""

from __future__ import annotations

import argparse

import numpy as np

from handik.evaluate.experiments import PAPER_METHODS, prepare_synthetic, run_method
from handik.geometry.capsules import closest_points
from handik.hand.jacobian import normal_equations
from handik.hand.kinematics import capsules, kinematics
from handik.hand.layout import PARAM_NAMES
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.scenarios import scenario
from handik.tracker import BACKENDS


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", default="full", choices=sorted(PAPER_METHODS))
    parser.add_argument("--step", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0, help="Sensor-noise seed.")
    args = parser.parse_args()
    model, camera = HandModel.default(), CameraIntrinsics.default()
    truth = scenario("benchmark", model).theta[:: args.step]
    frames = prepare_synthetic(truth, model, camera, n_points=256, seed=args.seed)
    runs = {}
    for name, backend in BACKENDS.items():
        runs[name] = run_method(args.method, PAPER_METHODS[args.method], frames, model, backend=backend)
        print(f"{name:<10} joint-angle error {runs[name].summary.joint_error_deg:.6f} deg")
    difference = np.abs(runs["fast"].theta - runs["reference"].theta).max(axis=1)
    for tolerance in (1e-12, 1e-9, 1e-6, 1e-3):
        beyond = np.flatnonzero(difference > tolerance)
        first = int(beyond[0]) if len(beyond) else None
        print(f"difference > {tolerance:g}: {len(beyond)} frames, the first: {first}")
    beyond = np.flatnonzero(difference > 1e-9)
    if not len(beyond) or beyond[0] == 0:
        return
    frame = int(beyond[0])
    config = PAPER_METHODS[args.method]
    # the full-space system (of the refinement, for a subspace method) with its damping, at
    # the reference estimate of that frame
    full_space = config.ik_config() if args.method == "full" else config.refine_config()
    theta, points = runs["reference"].theta[frame], frames.points[frame]
    seg, surface, _, _ = closest_points(points, *capsules(model, theta))
    joints = model.arrays.segment_joints[seg]
    F = kinematics(model, theta).frames[joints]
    local = np.einsum("kji,kj->ki", F[:, :3, :3], surface - F[:, :3, 3])
    H, _, _ = normal_equations(model, theta, joints, local, points, np.full(len(points), 1.0 / len(points)))
    A = H + full_space.damping * np.eye(len(H))
    eigenvalues, vectors = np.linalg.eigh(A)
    print(f"\nframe {frame}, damped normal equations there: eigenvalues {eigenvalues[0]:.2e}, {eigenvalues[1]:.2e}, "
          f"{eigenvalues[2]:.2e} ... {eigenvalues[-1]:.2e}")  # fmt: skip
    for k in range(3):
        top = np.argsort(-np.abs(vectors[:, k]))[:2]
        print(f"  direction {k}: " + ", ".join(f"{PARAM_NAMES[t]} {vectors[t, k]:+.3f}" for t in top))


if __name__ == "__main__":
    main()
