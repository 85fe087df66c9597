"""Hostile option values (issue 17): each refused in one line before anything is written, or
the run says what it could not do."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from handik.preprocess.segment import span_m
from handik.sensor.recording import write_depth_png

TRACK = ("--method", "full", "--points", "64", "--no-monitor")


@pytest.mark.parametrize(
    ("options", "words"),
    [
        (["--points", "1"], "n_points (target points per frame) must be at least 16"),  # was "initialised" at 0.00 mm
        (["--points", "0"], "must be at least 16"),  # was "targets and theta0 must be finite"
        (["--points", "-5"], "got -5"),  # was "negative dimensions are not allowed"
        (["--hand-scale", "1e300"], "hand_scale must be a number from 0.5 to 2"),  # was tracked, RuntimeWarnings
        (["--hand-scale", "0.1"], "got 0.1"),
        (["--calibrate", "100"], "calibrated on 100 frames with a hand, but only 8 frames are to be tracked"),
        (["--calibrate", "5", "--max-frames", "3"], "only 3 frames are to be tracked"),
    ],
    ids=["points-1", "points-0", "points-negative", "scale-huge", "scale-small", "calibrate", "calibrate-max-frames"],
)
def test_track_options_refused(check, handik_cli, recording, tmp_path, options, words):
    inputs = check.Inputs(recording)
    result = handik_cli("track", recording, "--out", tmp_path / "o.csv", "--method", "full", "--no-monitor", *options)
    check.refused(result, words)
    assert not (tmp_path / "o.csv").exists()
    inputs.unchanged()


def test_calibration_that_never_happened_is_said(check, handik_cli, recording, tmp_path):
    # was: --calibrate N with fewer frames with a hand never calibrated and said nothing
    for name in ("000002.png", "000005.png", "000006.png"):  # frames without a hand
        write_depth_png(recording / name, np.zeros((60, 80), np.uint16))
    result = handik_cli("track", recording, "--out", tmp_path / "o.csv", "--summary", tmp_path / "s.json", *TRACK,
                        "--calibrate", "8")  # fmt: skip
    assert check.skipped(result) == []
    note = "note: the hand's size was not calibrated: 5 of the 8 frames with a hand it needs were tracked; tracked at"
    assert f"{note} scale 1\n" in result.err
    summary = json.loads((tmp_path / "s.json").read_text())
    assert "calibrated_scale" not in summary and "5 of the 8 frames" in summary["not_calibrated"]


def test_save_rrd_where_it_cannot_be_written_leaves_no_bvh(check, handik_cli, recording, tmp_path):
    # was: a traceback (RuntimeError from rerun) on a read-only file system, after the BVH was created
    pytest.importorskip("rerun")
    folder = Path("/proc") if os.geteuid() == 0 else tmp_path / "read-only"  # root writes into a chmod 555 folder
    if folder != Path("/proc"):
        folder.mkdir()
        folder.chmod(0o555)
    result = handik_cli("track", recording, "--out", tmp_path / "o.csv", *TRACK, "--save-rrd", folder / "x.rrd",
                        "--bvh", tmp_path / "o.bvh")  # fmt: skip
    # (refused by the output policy, before anything is written)
    check.refused(result, f"{folder / 'x.rrd'} (--save-rrd): cannot write it")
    assert not (tmp_path / "o.bvh").exists()


@pytest.mark.parametrize(
    ("options", "words"),
    [
        (["--width", "100000", "--height", "100000"], "width must be a whole number of pixels in 1..4096"),  # was
        # MemoryError after intrinsics.json was written
        (["--fx", "1e300"], "fx = 1e+300 px is implausible"),
        (["--cx", "-1e308"], "cx = -1e+308 px lies far outside"),
        (["--depth-unit-m", "10"], "depth_unit_m = 10.0 is implausible"),
        (["--hand-scale", "1e300"], "the hand's scale must be a number from 0.5 to 2"),  # was 174 empty frames
    ],
    ids=["huge", "fx", "cx", "depth-unit", "hand-scale"],
)
def test_synth_refuses_before_writing_anything(check, handik_cli, tmp_path, options, words):
    check.refused(handik_cli("synth", "--scenario", "spread", "--out", tmp_path / "out", *options), words)
    assert not (tmp_path / "out").exists()


def test_synth_csv_range_checked(check, handik_cli, small_recording, tmp_path):
    # was: an angle of 1e300 rendered (and printed a 300-digit error later)
    lines = (small_recording / "ground_truth.csv").read_text().splitlines()
    fields = lines[2].split(",")
    fields[10] = "1e300"
    lines[2] = ",".join(fields)
    (tmp_path / "poses.csv").write_text("\n".join(lines) + "\n")
    inputs = check.Inputs(tmp_path / "poses.csv")
    result = handik_cli("synth", tmp_path / "poses.csv", "--out", tmp_path / "out")
    check.refused(result, f"{tmp_path / 'poses.csv'}: line 3, column thumb_ip_flex: 1e+300 is more than pi")
    assert not (tmp_path / "out").exists()
    inputs.unchanged()


@pytest.mark.parametrize(("points", "words"), [("0", "got 0"), ("1", "must be at least 16")])
def test_segment_points_refused(check, handik_cli, recording, points, words):
    check.refused(handik_cli("segment", recording, "--points", points), words)


def test_segment_many_points_is_not_quadratic_in_memory(handik_cli, recording):
    # was: an n^2 x 3 array for the span (5000 points: 1.8 GB)
    result = handik_cli("segment", recording, "--points", "100000")
    assert result.status == 0 and len(result.out.splitlines()) == 9


def test_span_without_all_pairs():
    rng = np.random.default_rng(0)
    for points in (rng.normal(size=(300, 3)), np.c_[rng.normal(size=(500, 2)), np.zeros(500)],
                   np.outer(rng.normal(size=400), [1.0, 2.0, 3.0]), rng.normal(size=(7, 3))):  # fmt: skip
        brute = np.max(np.linalg.norm(points[:, None] - points[None], axis=-1))
        assert span_m(points) == pytest.approx(brute, rel=1e-12)
    assert span_m(np.zeros((0, 3))) == span_m(np.ones((1, 3))) == 0.0
    assert 0 < span_m(rng.normal(size=(100_000, 3))) < 12  # (all pairs at once would need 240 GB)


def test_segment_with_absurd_intrinsics_refused(check, handik_cli, recording):
    # was: ran and reported negative forearm pixels
    data = json.loads((recording / "intrinsics.json").read_text())
    (recording / "intrinsics.json").write_text(json.dumps({**data, "fx": 1e-3, "fy": 1e-3}))
    check.refused(handik_cli("segment", recording), "fx = 0.001 px is implausible")


@pytest.mark.parametrize("k", ["0", "5"])
def test_bench_track_tiny_k_refused_before_running(check, handik_cli, monkeypatch, k):
    # was: --k 0 ran the benchmark and reported 911 fps
    import handik.bench.track

    def not_now(*args, **kwargs):
        raise AssertionError("frames rendered before the settings were checked")

    monkeypatch.setattr(handik.bench.track, "benchmark_frames", not_now)
    check.refused(handik_cli("bench", "track", "--k", k, "--frames", "2", "--warmup", "0"), f"got {k}")
