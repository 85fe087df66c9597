"""SIGTERM and SIGHUP end ``handik track`` as Ctrl-C does: a real process is signalled mid-run
and every output (CSV, keypoints, BVH, summary) holds exactly the frames finished, equal to a
run of that many frames; with --calibrate too, where the BVH rows wait in memory for the size."""

import json
import signal
import subprocess
import sys
import time

import pytest

from handik.cli.main import main
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.synthetic.synth import synthesize

FRAMES = 40
# --search-every 1: a search on every frame, about 0.1-0.2 s each, so the run is surely still going
# when a few rows are there (the signal is sent on seeing the rows, not after a guessed time)
TRACK = ["--method", "full", "--points", "64", "--search-every", "1"]


@pytest.fixture(scope="module")
def rec(tmp_path_factory, model):
    folder = tmp_path_factory.mktemp("stop") / "rec"
    synthesize(scenario("fast", model).theta[:FRAMES], folder, CameraIntrinsics.default(160, 120), model,
               SensorNoise(), seed=3)  # fmt: skip
    out = folder.parent / "warm.csv"  # compile (or load) the kernels once, here, not in the signalled run
    assert main(["track", str(folder), "--out", str(out), *TRACK, "--max-frames", "1"]) == 0
    return folder


def outputs(folder):
    names = {"--out": "r.csv", "--keypoints": "k.csv", "--bvh": "m.bvh", "--summary": "s.json"}
    return {option: folder / name for option, name in names.items()}


def rows(path):
    return path.read_text().splitlines()[1:]


def signalled_run(rec, folder, signum, extra):
    """``handik track`` in a process of its own, sent ``signum`` once its CSV has 3 rows."""
    folder.mkdir()
    paths = outputs(folder)
    args = [x for option, path in paths.items() for x in (option, str(path))]
    command = [sys.executable, "-m", "handik.cli.main", "track", str(rec), *TRACK, *extra, *args]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (paths["--out"].exists() and len(rows(paths["--out"])) >= 3):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no rows after 120 s"
            time.sleep(0.02)
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()  # (no-op when it has ended)
    return proc.returncode, out, err


@pytest.mark.parametrize(
    "signum, calibrate",
    [(signal.SIGTERM, []), (signal.SIGTERM, ["--calibrate", "30"]), (signal.SIGHUP, [])],
    ids=["SIGTERM", "SIGTERM-calibrate", "SIGHUP"],
)
def test_a_stop_signal_keeps_every_output_consistent(rec, tmp_path, signum, calibrate):
    status, out, err = signalled_run(rec, tmp_path / "signalled", signum, calibrate)
    name = signal.Signals(signum).name
    assert status == 128 + signum, err
    assert f"tracked {len(rows(outputs(tmp_path / 'signalled')['--out']))} frames" in out
    paths = outputs(tmp_path / "signalled")
    n = len(rows(paths["--out"]))
    assert 3 <= n < FRAMES
    assert f"interrupted after {n} frames ({name})" in err and f"handik: aborted ({name})" in err
    summary = json.loads(paths["--summary"].read_text())
    assert summary["frames"] == n and summary["interrupted"] is True and summary["stop_signal"] == name
    # the same outputs as a run of those n frames alone, byte for byte (the BVH, with --calibrate,
    # of the hand as it was: the run ended before its size was calibrated; full DoF reports the
    # frames before the calibration as a run without it does, and --calibrate 30 with
    # --max-frames n < 30 is refused, since it could never calibrate)
    (tmp_path / "alone").mkdir()
    alone = outputs(tmp_path / "alone")
    args = [x for option, path in alone.items() for x in (option, str(path))]
    assert main(["track", str(rec), *TRACK, "--max-frames", str(n), *args]) == 0
    for option in ("--out", "--keypoints", "--bvh"):
        assert paths[option].read_text() == alone[option].read_text(), option
    assert f"Frames: {n}" in paths["--bvh"].read_text()
    expected = json.loads(alone["--summary"].read_text())
    for key in ("frames", "frames_by_status", "constraint_error_mm", "joint_error_deg", "hand_scale"):
        assert summary[key] == expected[key], key
    assert sorted(p.name for p in paths["--out"].parent.iterdir()) == ["k.csv", "m.bvh", "r.csv", "s.json"]
