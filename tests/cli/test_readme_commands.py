"""Every command of the README's command table, run once on a tiny recording (the CI smoke test).

The table's commands are parsed from README.md; :data:`RUNS` holds one invocation per command
form found there, with small options so that all of them take well under a minute together, and
the first test checks that the two agree (a command added to the table needs a run here). Run
in-process, each as a user types it (``main([...])``), each checked for exit status 0 and for
what it should have written.

Not run, with the reason: a live camera (``realsense://``: hardware) and ``--view`` (a rerun
viewer window: the viewer extra and a display). ``--save-rrd`` runs where the viewer extra is
installed (CI installs it), ``--video FILE.mp4`` where the video extra is.
"""

from __future__ import annotations

import importlib.util
import json
import re
from pathlib import Path

import numpy as np
import pytest

from handik.cli.main import main

README = Path(__file__).resolve().parents[2] / "README.md"
EXEMPT = {
    "realsense://": "a live RealSense camera: hardware",
    "--view": "a rerun viewer window: the viewer extra and a display",
}


def table_commands() -> list[str]:
    """The command forms of the README's "## Commands" table: every ``handik ...`` code span of
    its rows (the first column's, split at " / ", and those its second column names, such as
    "then `handik track SOURCE --hand-model my-hand.json`")."""
    section = README.read_text().split("## Commands", 1)[1].split("\n## ", 1)[0]
    forms = []
    for line in section.splitlines():
        if line.startswith("| `handik"):
            forms += re.findall(r"`(handik [^`]+)`", line)
    return forms


# README form -> the command line run for it ({rec}: a tiny recording with ground truth, {tmp}: a
# folder for outputs, {postures}: a small posture table; each run's outputs are checked below)
RUNS = {
    "handik demo": "demo --step 100 --out {tmp}/demo",
    "handik evaluate [--scenario S] [--json] [--out DIR] [--backend reference] [--synergy-model m.npz]": (
        "evaluate --scenario fast --step 40 --json --out {tmp}/evaluate --backend reference --synergy-model "
        "{tmp}/m.npz --points 64"
    ),
    "handik evaluate RECORDING [--ground-truth FILE]": (
        "evaluate {rec} --ground-truth {rec}/ground_truth.csv --points 64"
    ),
    "handik synth --scenario NAME --out DIR": "synth --scenario scene-body --out {tmp}/scene",
    "handik synth POSTURES.csv --out DIR [--overwrite] [--left]": (
        "synth {rec}/ground_truth.csv --out {tmp}/synth --overwrite --left"
    ),
    "handik segment RECORDING --out DIR": "segment {rec} --out {tmp}/segment",
    "handik track SOURCE --method adaptive-soft --out results.csv --summary s.json": (
        "track {rec} --method adaptive-soft --out {tmp}/results.csv --summary {tmp}/s.json --keypoints "
        "{tmp}/kp.csv --stream udp://127.0.0.1:9 --bvh {tmp}/motion.bvh --overlay {tmp}/overlay --video "
        "{tmp}/video.gif --hand-scale 1.0 --synergy-model {tmp}/m.npz --ground-truth {rec}/ground_truth.csv "
        "--max-frames 4"
    ),
    "handik calibrate SOURCE --out my-hand.json [--frames 10]": (
        "calibrate {rec} --out {tmp}/my-hand.json --frames 2 --points 200"
    ),
    "handik track SOURCE --hand-model my-hand.json": (
        "track {rec} --hand-model {tmp}/my-hand.json --out {tmp}/calibrated.csv --calibrate 2"
    ),
    "handik hand-model --out hand.json [--left] [--scale S]": "hand-model --out {tmp}/hand.json --left --scale 0.9",
    "handik postures info FILE": "postures info {postures}",
    "handik postures build FILE --components L --out m.npz": (
        "postures build {postures} --components 6 --out {tmp}/m.npz"
    ),
    "handik learn RECORDING... --out model.npz [--synergy-model anchor.npz]": (
        "learn {rec} {rec} --out {tmp}/learned.npz --synergy-model {tmp}/m.npz"
    ),
    "handik bench pca [--json]": "bench pca --json --repeats 20 --sizes 100",
    "handik bench track [--json]": (
        "bench track --json --methods adaptive --k 64 --resolutions 320x240 --backends fast --frames 3 "
        "--warmup 1 --monitor off"
    ),
    "handik bench kernels [--json]": "bench kernels --json --k 64 --repeats 3",
    "handik fit-demo": "fit-demo --trials 2 --points 200",
    "handik batch track INPUT... --out DIR [--ray local\\|auto\\|ADDRESS\\|off] [--workers N]": (
        "batch track {rec} {tmp}/synth --out {tmp}/batch --ray off --max-frames 2 --points 64"
    ),
    "handik sweep --scenario benchmark,natural --seeds 0-7 --set damping=1e-6,1e-5,1e-4 --out DIR": (
        "sweep --scenario fast --seeds 0 --set damping=1e-6,1e-5 --methods full --step 40 --points 64 --ray off "
        "--out {tmp}/sweep"
    ),
}
# the order they run in: what a run reads is written by an earlier one (m.npz, my-hand.json)
ORDER = [
    "handik hand-model --out hand.json [--left] [--scale S]",
    "handik postures info FILE",
    "handik postures build FILE --components L --out m.npz",
    *[form for form in RUNS if not form.startswith(("handik hand-model", "handik postures"))],
]


def test_every_command_of_the_readme_table_is_run():
    assert sorted(table_commands()) == sorted(RUNS)
    assert sorted(ORDER) == sorted(RUNS) and len(set(ORDER)) == len(ORDER)
    text = README.read_text().split("## Commands", 1)[1].split("\n## ", 1)[0]
    for exempt in EXEMPT:  # what is not run is named in the table (so the reason here is about it)
        assert exempt in text


@pytest.fixture(scope="module")
def workspace(tmp_path_factory, model):
    """A tiny recording (6 frames of the spread scenario) and a small posture table."""
    from handik.io.pose_csv import write_pose_csv
    from handik.synergy.corpus import default_postures
    from handik.synthetic.scenarios import scenario
    from handik.synthetic.synth import synthesize

    tmp = tmp_path_factory.mktemp("readme")
    synthesize(scenario("spread", model).theta[:6], tmp / "rec")
    write_pose_csv(tmp / "postures.csv", np.hstack([np.zeros((200, 6)), default_postures(seed=3)[:200]]))
    (tmp / "out").mkdir()
    return {"rec": str(tmp / "rec"), "tmp": str(tmp / "out"), "postures": str(tmp / "postures.csv")}


def _args(form: str, workspace: dict) -> list[str]:
    args = RUNS[form].format(**workspace).split()  # (pytest's folders have no spaces)
    if "--save-rrd" not in args and form.startswith("handik track SOURCE --method") and _has("rerun"):
        args += ["--save-rrd", f"{workspace['tmp']}/run.rrd"]
    return args


def _has(module: str) -> bool:
    return importlib.util.find_spec(module) is not None


@pytest.mark.slow
def test_every_readme_command_runs_on_a_tiny_recording(workspace, capsys):
    out = Path(workspace["tmp"])
    for form in ORDER:
        args = _args(form, workspace)
        status = main(args)
        printed = capsys.readouterr()
        assert status == 0, f"{form}: {' '.join(args)}\n{printed.err[-2000:]}"
    for name in ("demo/report.md", "demo/hard_frame.png", "evaluate/report.md", "scene/labels", "synth/000005.png",
                 "segment", "results.csv", "s.json", "kp.csv", "motion.bvh", "overlay/000003.png", "video.gif",
                 "my-hand.json", "calibrated.csv", "hand.json", "m.npz", "learned.npz", "batch/summary.csv",
                 "sweep/sweep.csv"):  # fmt: skip
        assert (out / name).exists(), name
    summary = json.loads((out / "s.json").read_text())
    assert summary["frames"] == 4 and summary["method"] == "adaptive-soft"
    if _has("rerun"):
        assert (out / "run.rrd").stat().st_size > 0
