import json

import numpy as np
import pytest

from handik.cli.main import main
from handik.evaluate.experiments import COMPARED_METHODS, prepare_synthetic, run_experiment
from handik.evaluate.metrics import joint_angle_error_deg, keypoint_errors_mm, summarise
from handik.evaluate.report import write_report
from handik.hand.keypoints import keypoints
from handik.hand.layout import KEYPOINT_NAMES
from handik.io.results import FRAME_COLUMNS
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.scenarios import scenario


def test_keypoints_follow_the_joints(model):
    theta = model.zero_pose()
    kp = keypoints(model, theta)
    assert kp.shape == (21, 3) and KEYPOINT_NAMES[4] == "thumb_tip" and KEYPOINT_NAMES[8] == "index_tip"
    from handik.hand.kinematics import joint_positions

    joints = joint_positions(model, theta)
    np.testing.assert_allclose(kp[[0, 1, 2, 3, 5, 6, 7]], joints[[0, 1, 2, 3, 4, 5, 6]], atol=1e-15)
    # the middle fingertip is one hand length from the wrist in the flat hand (0.185 m)
    assert np.linalg.norm(kp[12] - kp[0]) == pytest.approx(0.185, abs=0.01)
    assert keypoints(model, np.stack([theta, theta])).shape == (2, 21, 3)


def test_metrics_literal_values(model):
    truth = model.zero_pose()
    theta = truth.copy()
    theta[6:] += np.deg2rad(2.0)
    assert joint_angle_error_deg(theta, truth) == pytest.approx(2.0)
    shifted = truth.copy()
    shifted[0] += 0.01
    np.testing.assert_allclose(keypoint_errors_mm(model, shifted, truth), 10.0)
    s = summarise(model, np.stack([shifted, truth]), np.stack([truth, truth]), np.array([1.0, 3.0]))
    assert (s.frames, s.joint_error_deg, s.constraint_error_mm) == (2, 0.0, 2.0)
    assert s.joint_position_error_mm == pytest.approx(5.0)
    assert s.within_20mm == 1.0


@pytest.fixture(scope="module")
def small_runs(model):
    truth = scenario("fast", model).theta[::4]
    frames = prepare_synthetic(truth, model, CameraIntrinsics.default(), seed=0)
    return frames, run_experiment(frames, model)


def test_every_compared_method_runs_and_reports(model, small_runs, tmp_path):
    frames, runs = small_runs
    assert list(runs) == list(COMPARED_METHODS)  # (the paper's, and adaptive-soft)
    for run in runs.values():
        assert run.summary.frames == len(frames.truth)
        assert np.isfinite(run.summary.joint_error_deg) and run.fps > 0
    path = write_report(tmp_path / "report", runs, frames, model, "test", {"scenario": "fast"})
    text = path.read_text()
    assert "| adaptive-3+3 |" in text and "hard_frame.png" in text
    for figure in ("error_curves.png", "error_bars.png", "hard_frame.png"):
        assert (tmp_path / "report" / figure).stat().st_size > 10_000
    data = json.loads((tmp_path / "report" / "results.json").read_text())
    assert set(data["methods"]) == set(COMPARED_METHODS)


def test_track_cli_matches_the_in_memory_evaluation(model, small_runs, tmp_path, capsys):
    """A recording written by handik synth and tracked by handik track gives the same errors."""
    frames, runs = small_runs
    from handik.io.pose_csv import write_pose_csv

    write_pose_csv(tmp_path / "gt.csv", frames.truth)
    assert main(["synth", str(tmp_path / "gt.csv"), "--out", str(tmp_path / "rec")]) == 0
    for method, label in (("full", "full"), ("adaptive", "adaptive-3+3")):
        out = tmp_path / f"{method}.csv"
        assert main(["track", str(tmp_path / "rec"), "--method", method, "--out", str(out), "--no-monitor",
                     "--no-reinitialise", "--summary", str(tmp_path / f"{method}.json")]) == 0  # fmt: skip
        summary = json.loads((tmp_path / f"{method}.json").read_text())
        assert summary["frames"] == len(frames.truth)
        assert summary["joint_error_deg"] == pytest.approx(runs[label].summary.joint_error_deg, rel=1e-9)
        assert summary["constraint_error_mm"] == pytest.approx(runs[label].summary.constraint_error_mm, rel=1e-9)
        header = out.read_text().splitlines()[0].split(",")
        assert tuple(header) == FRAME_COLUMNS


def test_evaluate_json(capsys):
    assert main(["evaluate", "--scenario", "fast", "--step", "6", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert set(data) == {"full", "pca-6", "pca-refine", "adaptive-3+3", "adaptive-3+6", "adaptive-soft-3+3"}
    for value in data.values():
        assert {"joint_error_deg", "constraint_error_mm", "joint_position_error_mm", "fps"} <= set(value)


def test_evaluate_a_recording_gives_the_in_memory_errors(model, small_runs, tmp_path, capsys):
    """handik evaluate RECORDING --ground-truth FILE: the same numbers as the synthetic run of
    the same frames (rendered by handik synth, without noise here, so compared with a run on
    the recording's own frames), and a broken frame is only one frame less."""
    frames, _ = small_runs
    from handik.evaluate.experiments import prepare_recording
    from handik.io.pose_csv import write_pose_csv
    from handik.sensor.recording import Recording

    write_pose_csv(tmp_path / "gt.csv", frames.truth)
    assert main(["synth", str(tmp_path / "gt.csv"), "--out", str(tmp_path / "rec")]) == 0
    capsys.readouterr()
    assert main(["evaluate", str(tmp_path / "rec"), "--ground-truth", str(tmp_path / "gt.csv"), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    rec = Recording(tmp_path / "rec")
    expected = run_experiment(prepare_recording(rec, frames.truth), model)
    for label, run in expected.items():
        assert data[label]["joint_error_deg"] == pytest.approx(run.summary.joint_error_deg, rel=1e-9)
    (rec.depth_files[3]).write_bytes(b"not a png")
    prepared = prepare_recording(Recording(tmp_path / "rec"), frames.truth)
    reasons = [s.reason for s in prepared.segmentations]
    assert reasons[3].startswith("skipped:") and reasons.count("") == len(frames.truth) - 1
    assert main(["evaluate", str(tmp_path / "rec"), "--json"]) == 0  # its own ground_truth.csv
    assert main(["evaluate", "--ground-truth", str(tmp_path / "gt.csv")]) == 2


def test_track_skips_a_broken_frame_and_keeps_the_others(model, tmp_path, capsys):
    truth = scenario("fast", model).theta[:6]
    from handik.io.pose_csv import write_pose_csv

    write_pose_csv(tmp_path / "gt.csv", truth)
    assert main(["synth", str(tmp_path / "gt.csv"), "--out", str(tmp_path / "rec")]) == 0
    (tmp_path / "rec" / "000003.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    capsys.readouterr()
    out = tmp_path / "r.csv"
    assert main(["track", str(tmp_path / "rec"), "--method", "full", "--out", str(out), "--summary",
                 str(tmp_path / "s.json")]) == 0  # fmt: skip
    err = capsys.readouterr().err
    assert "skipped frame 3:" in err and "000003.png: cannot read PNG" in err
    rows = out.read_text().splitlines()[1:]
    assert len(rows) == 6
    statuses = [row.split(",")[27] for row in rows]
    assert statuses[3] == "skipped" and statuses.count("ok") == 5
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["frames_by_status"] == {"ok": 5, "skipped": 1}
    assert summary["skipped"][0]["frame"] == 3


def test_track_writes_keypoints_and_streams_udp(model, tmp_path, capsys):
    import socket

    from handik.io.pose_csv import write_pose_csv

    truth = scenario("fast", model).theta[:4]
    write_pose_csv(tmp_path / "gt.csv", truth)
    assert main(["synth", str(tmp_path / "gt.csv"), "--out", str(tmp_path / "rec")]) == 0
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    receiver.settimeout(5.0)
    port = receiver.getsockname()[1]
    out, kp = tmp_path / "r.csv", tmp_path / "kp.csv"
    assert main(["track", str(tmp_path / "rec"), "--method", "full", "--out", str(out), "--keypoints", str(kp),
                 "--stream", f"udp://127.0.0.1:{port}"]) == 0  # fmt: skip
    messages = [json.loads(receiver.recv(65536)) for _ in range(4)]
    receiver.close()
    assert [m["frame"] for m in messages] == [0, 1, 2, 3]
    from handik.io.pose_csv import read_theta_csv

    _, theta = read_theta_csv(out)
    rows = [line.split(",") for line in kp.read_text().splitlines()]
    # (then the hand and each keypoint's visible and trusted flags)
    assert rows[0][:5] == ["frame", "status", "wrist_x", "wrist_y", "wrist_z"] and len(rows[0]) == 2 + 63 + 1 + 42
    for i, row in enumerate(rows[1:]):
        expected = keypoints(model, theta[i])
        np.testing.assert_allclose(np.array(row[2:65], dtype=float).reshape(21, 3), expected, atol=1e-6)
        np.testing.assert_allclose(np.array(messages[i]["keypoints"]), expected, atol=1e-12)
        np.testing.assert_allclose(messages[i]["theta"], theta[i], atol=1e-12)


@pytest.mark.slow
def test_a_killed_run_leaves_a_valid_csv_of_every_finished_frame(model, tmp_path):
    import os
    import signal
    import subprocess
    import sys
    import time

    from handik.io.pose_csv import read_theta_csv, write_pose_csv

    write_pose_csv(tmp_path / "gt.csv", scenario("benchmark", model).theta[:200])
    assert main(["synth", str(tmp_path / "gt.csv"), "--out", str(tmp_path / "rec")]) == 0
    out = tmp_path / "r.csv"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "handik.cli.main",
            "track",
            str(tmp_path / "rec"),
            "--method",
            "full",
            "--out",
            str(out),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and (not out.exists() or len(out.read_text().splitlines()) < 11):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    lines = out.read_text().splitlines()
    assert 11 <= len(lines) < 201  # killed halfway
    assert all(len(line.split(",")) == len(FRAME_COLUMNS) for line in lines)
    frames, theta = read_theta_csv(out)
    np.testing.assert_array_equal(frames, np.arange(len(lines) - 1))
    assert np.all(np.isfinite(theta))


def test_a_report_of_fewer_frames_than_the_running_mean(model, tmp_path):
    """Two frames (a 3-frame recording, every 2nd): the curves' running mean is shortened to
    them (the 9-frame mean made the x and y of the plot differ in length: an error, no report)."""
    from handik.sensor.camera import CameraIntrinsics
    from handik.synthetic.render import SensorNoise
    from handik.synthetic.scenarios import scenario
    from handik.synthetic.synth import synthesize

    synthesize(scenario("spread", model).theta[:3], tmp_path / "rec", CameraIntrinsics.default(), model,
               SensorNoise(), seed=1)  # fmt: skip
    assert main(["evaluate", str(tmp_path / "rec"), "--step", "2", "--out", str(tmp_path / "report")]) == 0
    assert (tmp_path / "report" / "error_curves.png").stat().st_size > 10_000


def test_hard_frame_figure_shows_every_method_from_the_camera(model, small_runs, tmp_path):
    """The hardest frame is the one of the highest mean joint-angle error (a method without an
    estimate there counted by the others); the figure draws every method's hand in its colour
    (its outline and skeleton: hundreds of pixels each) over the depth in grey."""
    from matplotlib.colors import to_rgb
    from PIL import Image

    from handik.evaluate.report import COLOURS, hard_frame, plot_hard_frame

    frames, runs = small_runs
    errors = np.mean([run.joint_error_deg for run in runs.values()], axis=0)
    frame = plot_hard_frame(runs, frames, model, tmp_path / "hard.png")
    assert frame == hard_frame(runs) == int(np.argmax(errors))
    picture = np.asarray(Image.open(tmp_path / "hard.png").convert("RGB"), dtype=int)
    for label in runs:
        colour = np.rint(np.array(to_rgb(COLOURS[label])) * 255)
        assert (np.abs(picture - colour).max(axis=-1) <= 12).sum() > 300, label
    grey = (picture[..., 0] == picture[..., 1]) & (picture[..., 1] == picture[..., 2]) & (picture[..., 0] > 60)
    assert grey.sum() > 5000  # the depth image (near is light) under the hands

    lost = runs["full"].joint_error_deg.copy()
    runs["full"].joint_error_deg[:] = np.nan  # no estimate anywhere: the other methods decide
    try:
        others = np.mean([run.joint_error_deg for k, run in runs.items() if k != "full"], axis=0)
        assert hard_frame(runs) == int(np.argmax(others))
    finally:
        runs["full"].joint_error_deg[:] = lost
