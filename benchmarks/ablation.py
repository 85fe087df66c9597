"""The energy terms beyond the paper, each on and off, per condition, beside the paper's methods.

Run: ``python benchmarks/ablation.py [--conditions benchmark,benchmark-kinect,natural,grasp]
[--seeds 0] [--step 2] [--markdown]`` (prints; no asserts; about 3-6 s per method, condition
and seed on 2 cores). One run gives the whole table: each condition is rendered and segmented
once per noise seed, and every configuration tracks the same frames from the first true pose,
the fit monitor off (the paper's protocol).

Conditions: ``benchmark`` (the paper's sequence, demo noise, 256 points), ``benchmark-kinect``
(Kinect-like noise: 6 mm at 1 m, 5 % dropout, 64 points), ``natural`` (demo noise) and ``grasp``
(the three scenes ``grasp-cylinder``, ``grasp-mug``, ``grasp-sphere`` with their objects,
segmented with the scenes' stand-in colour image; the mean over their frames).

Configurations: the paper's five methods; then ``adaptive-soft`` (3 + 3) with the soft prior
alone, and with each term of issue 16 added on its own (silhouette, free space, collisions,
velocity prior) and all together (``+ all``: the default method as it ships); and ``full``
with all the terms (which of them help without the soft prior). Errors: mean joint-angle
error (deg), constraint error (mm, data to model) and joint-position error (mm) over the frames
with a hand.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from handik.evaluate.experiments import PAPER_METHODS, PreparedFrames, prepare_scene, prepare_synthetic, run_method
from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.synthetic.scenes import scene
from handik.tracker import TrackerConfig
from handik.tracker.config import TERMS as TERM_NAMES

KINECT = SensorNoise(axial_sigma_m_at_1m=0.006, dropout=0.05)
GRASP_SCENES = ("grasp-cylinder", "grasp-mug", "grasp-sphere")
# the terms' weights, each the best of 3-4 tried on sequences outside the table (`natural` with
# noise seeds 5-7 and Kinect-like 5-6, `scene-cylinder`, `scene-mug`; docs/evaluation.md)
TERMS = {
    "silhouette": {"silhouette_weight": 0.3},
    "free space": {"free_space_weight": 0.1},
    "collisions": {"collision_weight": 1.0},
    "velocity": {"velocity_weight": 1e-5},
}


def configurations(terms: dict = TERMS) -> dict[str, TrackerConfig]:
    """Label -> tracker configuration of every row of the table."""
    # the soft prior alone (the terms off), then each term added
    default = TrackerConfig(method="adaptive-soft", n_components=3, n_correctives=3, monitor=None,
                            **dict.fromkeys(TERM_NAMES, 0.0))  # fmt: skip
    everything = {k: v for weights in terms.values() for k, v in weights.items()}
    rows = dict(PAPER_METHODS)
    rows["adaptive-soft (soft prior alone)"] = default
    for name, weights in terms.items():
        rows[f"adaptive-soft + {name}"] = replace(default, **weights)
    rows["adaptive-soft + all"] = replace(default, **everything)  # (the default since issue 16: TERM_DEFAULTS)
    rows["full + all"] = replace(PAPER_METHODS["full"], **everything)
    return rows


def prepare(condition: str, model: HandModel, seed: int, step: int) -> list[PreparedFrames]:
    """The sequences of one condition, rendered with its noise (seeded) and segmented."""
    camera = CameraIntrinsics.default()
    if condition == "grasp":
        return [prepare_scene(scene(name, model), model, SensorNoise(), seed=seed).every(step) for name in GRASP_SCENES]
    name, kinect = condition.removesuffix("-kinect"), condition.endswith("-kinect")
    truth = scenario(name, model).theta[::step]
    return [prepare_synthetic(truth, model, camera, KINECT if kinect else SensorNoise(), 64 if kinect else 256, seed)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--conditions", default="benchmark,benchmark-kinect,natural,grasp")
    parser.add_argument("--seeds", default="0")
    parser.add_argument("--step", type=int, default=2, help="Every n-th frame of each sequence.")
    parser.add_argument("--only", default="", help="Comma-separated row labels to run (default: all).")
    parser.add_argument("--markdown", action="store_true", help="Also print the tables as Markdown.")
    args = parser.parse_args()
    model = HandModel.default()
    rows = configurations()
    if args.only:
        rows = {k: v for k, v in rows.items() if k in args.only.split(",")}
    seeds = [int(s) for s in args.seeds.split(",")]
    conditions = args.conditions.split(",")
    table: dict[tuple[str, str], list] = {}
    t0 = time.perf_counter()
    for condition in conditions:
        for seed in seeds:
            for frames in prepare(condition, model, seed, args.step):
                points = 64 if condition.endswith("-kinect") else 256
                for label, config in rows.items():
                    run = run_method(label, replace(config, n_points=points), frames, model)
                    found = [i for i, r in enumerate(run.results) if r.has_hand]
                    constraint = [run.results[i].constraint_error_mm for i in found]
                    part = (run.joint_error_deg[found], constraint, run.summary.joint_position_error_mm, len(found))
                    table.setdefault((condition, label), []).append(part)
        print(f"# {condition}: done after {time.perf_counter() - t0:.0f} s", flush=True)
    print(f"\nseeds {','.join(map(str, seeds))}, every {args.step}. frame; joint-angle deg / constraint mm / "
          f"joint-position mm")  # fmt: skip
    header = f"{'configuration':<34}" + "".join(f"{c:>24}" for c in conditions)
    print(header)
    cells = {}
    for label in rows:
        line = f"{label:<34}"
        for condition in conditions:
            parts = table[(condition, label)]
            joint = np.concatenate([p[0] for p in parts]).mean()
            constraint = np.concatenate([p[1] for p in parts]).mean()
            position = np.average([p[2] for p in parts], weights=[p[3] for p in parts])
            cells[(label, condition)] = (joint, constraint, position)
            line += f"{joint:>10.2f}{constraint:>6.2f}{position:>8.1f}"
        print(line)
    if args.markdown:
        print("\n| configuration | " + " | ".join(conditions) + " |")
        print("|---|" + "---|" * len(conditions))
        for label in rows:
            best = ""
            print(f"| {label} | " + " | ".join(
                "{:.2f}° / {:.2f} / {:.1f}".format(*cells[(label, c)]) for c in conditions) + f" |{best}")  # fmt: skip


if __name__ == "__main__":
    main()
