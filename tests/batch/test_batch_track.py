"""``handik batch track`` in one local process: the outputs of serial ``handik track``, faults, resuming."""

import csv
import json
import os
import shutil
import signal
import sys

import pytest

from handik.batch.engine import RAY_EXTRA, LocalEngine
from handik.batch.track import TrackSettings, find_recordings, plan_batch, track_batch, track_recording
from handik.cli.main import main
from handik.stop import Stopped, stop_signals

NAMES = ["rec-a", "rec-b", "rec-c"]


def rows(out):
    with open(out / "summary.csv", newline="") as f:
        return list(csv.DictReader(f))


def without_timing(summary):
    return {k: v for k, v in summary.items() if k not in ("fps", "fps_warm", "first_frame_ms", "seconds")}


def test_the_batch_writes_what_serial_track_writes(takes, serial, track_args, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # without Ray: one local process, and a line that says so
    out = tmp_path / "out"
    assert main(["batch", "track", str(takes), "--out", str(out), *track_args]) == 0
    for name, (serial_csv, serial_summary) in serial.items():
        assert (out / name / "track.csv").read_bytes() == serial_csv  # byte for byte
        assert without_timing(json.loads((out / name / "summary.json").read_text())) == without_timing(serial_summary)
    table = rows(out)
    assert [r["name"] for r in table] == NAMES and {r["status"] for r in table} == {"ok"}
    assert [r["input"] for r in table] == [str(takes / "rec-a"), str(takes / "rec-b"), str(takes / "rec-c.npz")]
    assert float(table[1]["joint_error_deg"]) == serial["rec-b"][1]["joint_error_deg"]  # every digit kept
    assert int(table[2]["frames"]) == 4 and table[0]["resumed"] == "false" and table[0]["reason"] == ""
    assert json.loads((out / "summary.json").read_text())["rows"][1]["joint_error_deg"] == float(
        table[1]["joint_error_deg"]
    )
    err = capsys.readouterr().err
    assert f"Ray is not installed ({RAY_EXTRA}): the tasks run one after another in this process" in err
    assert f"[1/3] {takes / 'rec-a'}: ok, " in err and "(1 done, 0 failed, 2 to go, ETA 0:" in err
    assert f"[3/3] {takes / 'rec-c.npz'}: ok, " in err and "(3 done, 0 failed)" in err
    assert sorted(p.name for p in out.iterdir()) == ["batch.json", *NAMES, "summary.csv", "summary.json"]


def test_keypoints_and_bvh_as_serial_track_writes_them(takes, track_args, tmp_path):
    serial = tmp_path / "serial"
    serial.mkdir()
    assert main(["track", str(takes / "rec-a"), "--out", str(serial / "t.csv"), "--keypoints", str(serial / "k.csv"),
                 "--bvh", str(serial / "m.bvh"), *track_args]) == 0  # fmt: skip
    out = tmp_path / "out"
    assert main(["batch", "track", str(takes / "rec-a"), "--out", str(out), "--keypoints", "--bvh", "--ray", "off",
                 *track_args]) == 0  # fmt: skip
    assert (out / "rec-a" / "keypoints.csv").read_bytes() == (serial / "k.csv").read_bytes()
    assert (out / "rec-a" / "motion.bvh").read_bytes() == (serial / "m.bvh").read_bytes()


def test_a_broken_recording_is_reported_and_the_others_finish(takes, serial, broken, track_args, tmp_path, capsys):
    out, missing = tmp_path / "out", tmp_path / "nothing"
    args = [str(takes / "rec-a"), str(broken), str(missing), str(takes / "rec-c.npz")]
    assert main(["batch", "track", *args, "--out", str(out), "--ray", "off", *track_args]) == 2
    table = {r["name"]: r for r in rows(out)}
    assert table["broken"]["status"] == "failed" and table["nothing"]["status"] == "failed"
    why = f"{broken / 'intrinsics.json'}: cannot read intrinsics ("
    assert table["broken"]["reason"].startswith(why)
    assert table["nothing"]["reason"] == f"{missing}: no such file or folder"
    assert table["rec-a"]["status"] == table["rec-c"]["status"] == "ok"
    assert (out / "rec-a" / "track.csv").read_bytes() == serial["rec-a"][0]
    assert (out / "rec-c" / "track.csv").read_bytes() == serial["rec-c"][0]
    assert not (out / "broken").exists() and not (out / "nothing").exists()  # a failure leaves no folder
    assert not [p for p in out.iterdir() if p.name.startswith(".")]
    err = capsys.readouterr().err.strip().splitlines()
    assert f"[2/4] {broken}: FAILED: {why}" in "\n".join(err)
    assert err[-1].startswith(f"handik: error: 2 of 4 recordings failed: {broken}: {why}")
    assert err[-1].endswith(f"; {missing}: {missing}: no such file or folder")


def test_a_rerun_skips_what_is_complete_and_redoes_the_rest(takes, serial, track_args, tmp_path, capsys):
    out = tmp_path / "out"
    command = ["batch", "track", str(takes), "--out", str(out), "--ray", "off", *track_args]
    assert main(command) == 0
    kept = (out / "rec-a" / "track.csv").stat()
    shutil.rmtree(out / "rec-b")  # never finished
    (out / "rec-c" / "summary.json").unlink()  # half-written (the summary is written last)
    partial = out / ".rec-b.partial-0123abcd"  # what a task killed half-way leaves
    partial.mkdir()
    (partial / "track.csv").write_text("frame\n0\n")
    capsys.readouterr()
    assert main(command) == 0
    assert "3 recordings into" in (err := capsys.readouterr().err) and "1 complete before, skipped; 2 to track" in err
    again = (out / "rec-a" / "track.csv").stat()
    assert (again.st_ino, again.st_mtime_ns) == (kept.st_ino, kept.st_mtime_ns)  # not recomputed, not rewritten
    for name in NAMES:
        assert (out / name / "track.csv").read_bytes() == serial[name][0]
    assert not partial.exists()
    assert [r["resumed"] for r in rows(out)] == ["true", "false", "false"]
    assert main(command) == 0  # all complete: nothing to run, no engine started
    err = capsys.readouterr().err
    assert "3 complete before, skipped; 0 to track" in err and "--ray off" not in err
    assert {r["status"] for r in rows(out)} == {"ok"} and float(rows(out)[2]["frames"]) == 4


def stop_half_way(source, folder, settings):
    """A task that Ctrl-C stops in the middle of the second recording."""

    def progress(done, total):
        if "rec-b" in source and done == 2:
            raise KeyboardInterrupt

    return track_recording(source, folder, settings, progress=progress)


def test_a_stopped_batch_keeps_what_finished_and_resumes(takes, serial, track_args, tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    settings = TrackSettings(method="full", points=64, reinitialise=False)  # what track_args say
    plan = plan_batch(find_recordings([takes]), out, settings, task=stop_half_way)
    with pytest.raises(KeyboardInterrupt):
        track_batch(plan, LocalEngine())
    assert [r["status"] for r in rows(out)] == ["ok", "not run", "not run"]
    assert json.loads((out / "summary.json").read_text())["interrupted"] is True
    assert sorted(p.name for p in out.iterdir()) == ["batch.json", "rec-a", "summary.csv", "summary.json"]
    assert main(["batch", "track", str(takes), "--out", str(out), "--ray", "off", *track_args]) == 0
    assert "1 complete before, skipped; 2 to track" in capsys.readouterr().err
    for name in NAMES:
        assert (out / name / "track.csv").read_bytes() == serial[name][0]


def signal_half_way(source, folder, settings):
    """A task that SIGTERM reaches in the middle of the second recording."""

    def progress(done, total):
        if "rec-b" in source and done == 2:
            os.kill(os.getpid(), signal.SIGTERM)

    return track_recording(source, folder, settings, progress=progress)


def test_a_stop_signal_in_a_later_recording_stops_the_batch(takes, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    settings = TrackSettings(method="full", points=64, reinitialise=False)
    plan = plan_batch(find_recordings([takes]), out, settings, task=signal_half_way)
    # (the first recording's run held signals back for its summary: only until its folder was whole)
    with stop_signals(), pytest.raises(Stopped, match="SIGTERM"):
        track_batch(plan, LocalEngine())
    assert [r["status"] for r in rows(out)] == ["ok", "not run", "not run"]
    assert sorted(p.name for p in out.iterdir()) == ["batch.json", "rec-a", "summary.csv", "summary.json"]


def test_a_batch_of_other_settings_or_inputs_is_refused(takes, track_args, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["batch", "track", str(takes / "rec-a"), "--out", str(out), "--ray", "off", *track_args]) == 0
    capsys.readouterr()
    assert main(["batch", "track", str(takes / "rec-a"), "--out", str(out), "--ray", "off", *track_args,
                 "--method", "pca"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert err == f"handik: error: {out} holds a batch tracked with other settings (method 'full', now 'pca'); " \
                  "choose another --out"  # fmt: skip
    other = tmp_path / "other" / "rec-a"
    shutil.copytree(takes / "rec-b", other)
    assert main(["batch", "track", str(other), "--out", str(out), "--ray", "off", *track_args]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"handik: error: {out / 'rec-a'} holds the results of {takes / 'rec-a'}, not of {other}; "
                   "choose another --out")  # fmt: skip


def test_outputs_inside_inputs_and_inputs_inside_the_output_are_refused(takes, track_args, tmp_path, capsys):
    inside = takes / "rec-a" / "out"
    assert main(["batch", "track", str(takes / "rec-a"), "--out", str(inside), *track_args]) == 2
    assert f"is inside the input folder {takes / 'rec-a'}" in capsys.readouterr().err
    assert not inside.exists()
    out = tmp_path / "out"
    shutil.copytree(takes / "rec-a", out / "x")
    assert main(["batch", "track", str(out / "x"), "--out", str(out), *track_args]) == 2
    assert capsys.readouterr().err.strip() == (f"handik: error: {out / 'x'} is inside --out {out}; handik never "
                                               "writes over or into its inputs")  # fmt: skip
    assert sorted(p.name for p in out.iterdir()) == ["x"]


def test_finding_recordings(takes, tmp_path):
    expected = [("rec-a", takes / "rec-a"), ("rec-b", takes / "rec-b"), ("rec-c", takes / "rec-c.npz")]
    for specs in ([takes], [str(takes / "rec-*")], [takes / "rec-a", takes, str(takes / "*")]):
        assert [(r.name, r.path) for r in find_recordings(specs)] == expected
    clash = tmp_path / "x" / "rec-a"
    clash.mkdir(parents=True)
    (clash / "intrinsics.json").write_text("{}")
    with pytest.raises(ValueError, match=r"rec-a and .*x/rec-a would both be written to rec-a/; rename one"):
        find_recordings([takes, clash])
    with pytest.raises(ValueError, match=r"^realsense://: a live camera is tracked by handik track"):
        find_recordings(["realsense://"])
    with pytest.raises(ValueError, match=r"^no recording matches .*/none-\*$"):
        find_recordings([str(tmp_path / "none-*")])
    (tmp_path / "y").mkdir()
    (tmp_path / "y" / "summary.csv.npz").write_bytes(b"")
    with pytest.raises(ValueError, match=r"may not be named summary.csv \(the batch's own file\)"):
        find_recordings([tmp_path / "y"])
