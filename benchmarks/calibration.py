"""The user's own hand: segment lengths in millimetres before and after ``handik calibrate``.

Run: ``python benchmarks/calibration.py [--seeds 1,2,3] [--frames 10] [--noisy]`` (prints; no
asserts; about 35 s per seed on 2 cores; measured: ``docs/model_to_data.md``). For each seed a
synthetic user's hand is drawn, each of its 17 lengths (15 phalanges, the palm's length and
width) within ±15 % of the default's; the ``spread`` scenario is rendered with it (every 3rd
frame, demo noise, Kinect-like with ``--noisy``) into a recording, and
:func:`handik.run.calibrate.calibrate_hand` fits the default hand to it, as ``handik calibrate
REC --out hand.json --frames N`` does (it tracks the recording, no ground truth is used).
Printed: the mean and the largest length error (mm) of the default hand and of the calibrated
one against the user's, how many of the 17 lengths are within 3 mm, and the worst length after
calibration.
"""

from __future__ import annotations

import argparse
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from handik.hand.model import HandModel
from handik.hand.proportions import N_PROPORTIONS, PROPORTION_NAMES, lengths_m, with_proportions
from handik.run.calibrate import CHAIN_WEIGHT, calibrate_hand
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.sources import open_source
from handik.solve.calibrate import ScaleConfig
from handik.solve.proportions import ProportionConfig
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.synthetic.synth import synthesize


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1,2,3")
    parser.add_argument("--frames", type=int, default=10, help="Calibration frames (handik calibrate --frames).")
    parser.add_argument("--noisy", action="store_true")
    parser.add_argument(
        "--scale-terms",
        type=float,
        nargs=2,
        default=None,
        metavar=("SILHOUETTE", "FREE_SPACE"),
        help="The scale fit's model-to-data weights (default: ScaleConfig's).",
    )
    parser.add_argument(
        "--free-space",
        type=float,
        default=None,
        help="The proportions' free-space weight (default: ProportionConfig's).",
    )
    parser.add_argument("--huber", type=float, default=None,
                        help="The proportions' Huber knee, m (default: ProportionConfig's).")  # fmt: skip
    args = parser.parse_args()
    model = HandModel.default()
    noise = SensorNoise(axial_sigma_m_at_1m=0.006, dropout=0.05) if args.noisy else SensorNoise()
    scale_config = (
        None
        if args.scale_terms is None
        else ScaleConfig(silhouette_weight=args.scale_terms[0], free_space_weight=args.scale_terms[1])
    )
    proportion_config = None
    if args.free_space is not None or args.huber is not None:
        base = ProportionConfig(chain_weight=CHAIN_WEIGHT)
        proportion_config = replace(
            base,
            free_space_weight=base.free_space_weight if args.free_space is None else args.free_space,
            huber_m=base.huber_m if args.huber is None else args.huber,
        )
    print(f"{'seed':<6}{'default: mean, max mm':>24}{'calibrated: mean, max mm':>28}{'within 3 mm':>13}  worst after")
    for seed in (int(s) for s in args.seeds.split(",")):
        rng = np.random.default_rng(seed)
        user = with_proportions(model, rng.uniform(0.85, 1.15, N_PROPORTIONS))
        truth = lengths_m(user)
        with tempfile.TemporaryDirectory() as tmp:
            recording = Path(tmp) / "rec"
            motion = scenario("spread", user).theta[::3]
            synthesize(motion, recording, CameraIntrinsics.default(), user, noise, seed=seed)
            with open_source(recording) as source:
                found = calibrate_hand(source, model, n_frames=args.frames, scale_config=scale_config,
                                       proportion_config=proportion_config)  # fmt: skip
        before = 1e3 * np.abs(lengths_m(model) - truth)
        after = 1e3 * np.abs(lengths_m(found.model) - truth)
        worst = int(np.argmax(after))
        print(f"{seed:<6}{before.mean():>14.2f}, {before.max():>6.2f}{after.mean():>18.2f}, {after.max():>6.2f}"
              f"{np.sum(after <= 3.0):>10d}/17  {PROPORTION_NAMES[worst]} {after[worst]:.2f} mm")  # fmt: skip


if __name__ == "__main__":
    main()
