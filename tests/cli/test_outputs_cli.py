"""Every command's outputs go through one policy (handik.outputs): a run never writes over or
into its inputs, over a non-regular file, two outputs to one path or an output another run
writes. Each refusal is one line and exit status 2, before anything is written, and every
input file is byte-identical afterwards."""

import fcntl
import hashlib
import os
import signal
import stat
from contextlib import contextmanager

import pytest

from handik.cli.main import main
from handik.io.pose_csv import write_pose_csv
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.recording import Recording
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.synthetic.synth import synthesize

FRAMES = 4
TRACK = ["--method", "full", "--points", "64", "--no-reinitialise"]


@contextmanager
def within(seconds: float):
    """Fail the test instead of hanging (a FIFO opened for writing blocks until a reader comes)."""

    def hung(signum, frame):
        pytest.fail(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, hung)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(autouse=True)
def timeout():
    with within(120):  # the first tracking run of a fresh install also compiles the kernels
        yield


@pytest.fixture
def rec(tmp_path, model):
    folder = tmp_path / "rec"
    synthesize(scenario("fast", model).theta[:FRAMES], folder, CameraIntrinsics.default(160, 120), model,
               SensorNoise(), seed=1)  # fmt: skip
    return folder


def digest(*paths):
    """sha256 of every file under ``paths`` (folders with all they hold)."""
    files = [f for p in paths for f in ([p] if p.is_file() else sorted(p.rglob("*"))) if f.is_file()]
    return {str(f): hashlib.sha256(f.read_bytes()).hexdigest() for f in files}


def refused(args, capsys, names):
    """Run ``handik args``: exit status 2 and one line of error naming ``names``."""
    assert main([str(a) for a in args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("handik: error: ") and err.count("\n") == 1, err
    assert str(names) in err, err
    return err


@pytest.mark.parametrize(
    "outputs, named",
    [
        (["--out", "{rec}/000001.png"], "{rec}/000001.png (--out) is inside the input folder"),
        (["--out", "r.csv", "--summary", "{rec}/intrinsics.json"], "{rec}/intrinsics.json (--summary) is inside"),
        (["--out", "r.csv", "--keypoints", "{rec}/ground_truth.csv"], "{rec}/ground_truth.csv (--keypoints)"),
        (["--out", "r.csv", "--bvh", "{rec}/000000.png"], "{rec}/000000.png (--bvh)"),
        (["--out", "r.csv", "--save-rrd", "{rec}/new.rrd"], "{rec}/new.rrd (--save-rrd)"),  # new, but inside
        (["--out", "hard.csv"], "hard.csv (--out) is the same file as {rec}/000002.png"),  # a hard link
        (["--out", "r.csv", "--summary", "soft.json"], "soft.json (--summary) is inside"),  # a symlink into it
        (["--out", "r.csv", "--ground-truth", "gt.csv", "--summary", "gt.csv"], "gt.csv (--summary) is an input"),
        (["--out", "hand.json", "--hand-model", "hand.json"], "hand.json (--out) is an input of this run"),
    ],
)
def test_track_never_writes_over_its_inputs(rec, tmp_path, capsys, model, monkeypatch, outputs, named):
    monkeypatch.chdir(tmp_path)
    os.link(rec / "000002.png", "hard.csv")
    os.symlink(rec / "intrinsics.json", "soft.json")
    (tmp_path / "gt.csv").write_bytes((rec / "ground_truth.csv").read_bytes())
    model.save_json("hand.json")
    inputs = [rec, tmp_path / "gt.csv", tmp_path / "hand.json"]
    before = digest(*inputs)
    err = refused(["track", rec, *TRACK, *(a.format(rec=rec) for a in outputs)], capsys, named.format(rec=rec))
    assert "handik never writes over or into its inputs" in err
    assert digest(*inputs) == before
    assert not (tmp_path / "r.csv").exists()  # nothing written, not even the outputs that were allowed


def test_postures_build_never_writes_over_its_database(tmp_path, capsys):
    db = tmp_path / "db.txt"
    db.write_text("\n".join(" ".join(["0.1"] * 26) for _ in range(30)) + "\n")
    before = digest(db)
    refused(["postures", "build", db, "-l", "3", "--out", db], capsys, f"{db} (--out) is an input of this run")
    assert digest(db) == before


def test_learn_segment_evaluate_never_write_into_their_recording(rec, capsys):
    before = digest(rec)
    refused(["learn", rec, "--out", rec / "model.npz"], capsys, f"{rec / 'model.npz'} (--out) is inside the input")
    refused(["segment", rec, "--out", rec], capsys, f"{rec} (--out) is an input of this run")
    refused(["evaluate", rec, "--out", rec / "report"], capsys, f"{rec / 'report'} (--out) is inside the input")
    assert digest(rec) == before


def test_synth_replaces_an_existing_recording_only_with_overwrite_and_never_mixes_frames(rec, tmp_path, capsys, model):
    poses = tmp_path / "poses.csv"
    write_pose_csv(poses, scenario("spread", model).theta[:2])  # fewer frames than the recording holds
    before = digest(rec)
    refused(["synth", poses, "--out", rec], capsys, f"{rec} (--out) exists and is not empty; --overwrite replaces it")
    assert digest(rec) == before
    (rec / "notes.txt").write_text("mine")
    refused(["synth", poses, "--out", rec, "--overwrite"], capsys, "notes.txt, which is no part of a recording")
    (rec / "notes.txt").unlink()
    (rec / "poses.csv").write_bytes(poses.read_bytes())
    refused(["synth", rec / "poses.csv", "--out", rec, "--overwrite"], capsys, "poses.csv")
    (rec / "poses.csv").unlink()
    assert digest(rec) == before
    assert main(["synth", str(poses), "--out", str(rec), "--overwrite", "--width", "80", "--height", "60"]) == 0
    assert sorted(p.name for p in rec.iterdir()) == ["000000.png", "000001.png", "ground_truth.csv", "intrinsics.json"]
    assert Recording(rec).camera.width == 80 and len(Recording(rec)) == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["poses.csv", "rec"]  # no staging or old folder left


def test_non_regular_outputs_are_refused_without_blocking(rec, tmp_path, capsys):
    os.mkfifo(tmp_path / "fifo")
    before = digest(rec)
    with within(20):
        refused(["track", rec, "--out", tmp_path / "fifo"], capsys, f"{tmp_path / 'fifo'} (--out) is a FIFO")
        refused(["track", rec, "--out", tmp_path / "r.csv", "--summary", tmp_path / "fifo"], capsys, "is a FIFO")
        refused(["track", rec, "--out", tmp_path / "r.csv", "--keypoints", "/dev/null"], capsys, "is a device")
        refused(["track", rec, "--out", tmp_path / "r.csv", "--summary", "/dev/null"], capsys, "/dev/null (--summary)")
        refused(["segment", rec, "--out", tmp_path / "fifo"], capsys, "is not a folder")
    assert stat.S_ISFIFO((tmp_path / "fifo").stat().st_mode) and stat.S_ISCHR(os.stat("/dev/null").st_mode)
    assert digest(rec) == before and not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize("other", ["--keypoints", "--summary", "--bvh"])
def test_two_outputs_at_one_path_are_refused(rec, tmp_path, capsys, other):
    x = tmp_path / "x.csv"
    refused(["track", rec, "--out", x, other, x, *TRACK], capsys, f"{x}: --out and {other} would both write it")
    assert not x.exists()


def test_a_second_run_writing_the_same_output_is_refused(rec, tmp_path, capsys):
    out = tmp_path / "r.csv"
    out.write_text("the first run's rows\n")
    with open(out, "rb") as first:  # the first run holds its outputs so
        fcntl.flock(first, fcntl.LOCK_EX | fcntl.LOCK_NB)
        refused(["track", rec, "--out", out, *TRACK], capsys, f"{out} (--out): another process is writing it")
    assert out.read_text() == "the first run's rows\n"


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600)])
def test_every_output_gets_the_mode_open_gives(rec, tmp_path, umask, mode):
    """0666 less the umask for all, the atomically written summary too (it was 0600)."""
    outputs = {"--out": "r.csv", "--summary": "s.json", "--keypoints": "k.csv", "--bvh": "m.bvh"}
    old = os.umask(umask)
    try:
        assert main(["track", str(rec), *TRACK, *(x for o, n in outputs.items() for x in (o, str(tmp_path / n)))]) == 0
    finally:
        os.umask(old)
    modes = {n: stat.S_IMODE((tmp_path / n).stat().st_mode) for n in outputs.values()}
    assert modes == dict.fromkeys(outputs.values(), mode)
