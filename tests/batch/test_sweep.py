"""``handik sweep`` in one local process: the grid, the numbers of serial ``handik evaluate``, resuming, faults."""

import csv
import json

import pytest

from handik.batch.engine import LocalEngine
from handik.batch.sweep import Sweep, grid_points, key_of, parse_seeds, parse_set, plan_sweep, run_sweep
from handik.cli.main import main

# a quick evaluation: 12 frames of the fast scenario, 64 points
QUICK = ["--scenario", "fast", "--step", "10", "--points", "64"]
METRICS = ("joint_error_deg", "constraint_error_mm", "joint_position_error_mm", "within_20mm", "within_30mm",
           "within_40mm", "frames")  # fmt: skip


def test_parse_the_grid():
    assert parse_set("damping=1e-6,1e-5") == [{"damping": 1e-6}, {"damping": 1e-5}]
    assert parse_set("damping/subspace_damping=1e-9/1e-9, 1e-5/3e-4") == [
        {"damping": 1e-9, "subspace_damping": 1e-9},
        {"damping": 1e-5, "subspace_damping": 3e-4},
    ]
    assert parse_set("rounds=8,16") == [{"rounds": 8}, {"rounds": 16}]
    assert parse_set("use_normals=on,false") == [{"use_normals": True}, {"use_normals": False}]
    assert parse_set("points=64") == [{"points": 64}]
    assert grid_points(["damping=1,2", "points=64,128"]) == [
        {"damping": 1.0, "points": 64}, {"damping": 1.0, "points": 128},
        {"damping": 2.0, "points": 64}, {"damping": 2.0, "points": 128},
    ]  # fmt: skip
    assert parse_seeds("0-3,8") == [0, 1, 2, 3, 8] and parse_seeds("5") == [5]
    for text, message in (("damping", "expected KEY=V1,V2"), ("dumping=1", "unknown setting 'dumping'; choose from"),
                          ("rounds=1.5", "'1.5' is not a int"), ("use_normals=maybe", "'maybe' is not a bool"),
                          ("damping/rounds=1", "'1' has 1 values for 2 names"), ("n_points=64", "unknown setting"),
                          ("method=full", "unknown setting")):  # fmt: skip
        with pytest.raises(ValueError, match=message):
            parse_set(text)
    with pytest.raises(ValueError, match="a setting is given twice"):
        grid_points(["damping=1", "damping=2"])
    for text in ("", "0-x", "1,1", "-1"):
        with pytest.raises(ValueError, match="--seeds"):
            parse_seeds(text)


def test_the_grid_is_checked_before_it_runs():
    with pytest.raises(ValueError, match="unknown scenario 'nope'"):
        Sweep(scenarios=("nope",)).check()
    with pytest.raises(ValueError, match="unknown method 'pca-7'"):
        Sweep(methods=("pca-7",)).check()
    with pytest.raises(ValueError, match=r"damping must be a non-negative number, got -1\.0"):
        Sweep(points=({"damping": -1.0},)).check()
    with pytest.raises(ValueError, match="dropout is a probability"):
        Sweep(points=({"dropout": 2.0},)).check()


def test_sweep_gives_the_numbers_of_serial_evaluate(tmp_path, capsys):
    out = tmp_path / "out"
    methods = "full,pca-6,adaptive-soft-3+3"
    # damping 1e-5 is the default (evaluate's), 1e-4 is not
    assert main(["sweep", *QUICK, "--seeds", "0-1", "--methods", methods, "--set", "damping=1e-5,1e-4",
                 "--out", str(out), "--ray", "off"]) == 0  # fmt: skip
    table = capsys.readouterr().out
    assert main(["evaluate", *QUICK, "--seed", "1", "--json"]) == 0
    serial = json.loads(capsys.readouterr().out)
    with open(out / "sweep.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(r["damping"], r["seed"], r["method"]) for r in rows[:6]] == [
        ("1e-05", s, m) for s in "01" for m in methods.split(",")
    ]
    assert len(rows) == 12 and list(rows[0])[:9] == ["scenario", "scenario_seed", "seed", "step", "points",
                                                     "axial_sigma_m_at_1m", "dropout", "damping", "method"]  # fmt: skip
    document = json.loads((out / "sweep.json").read_text())
    for i, (csv_row, json_row) in enumerate(zip(rows, document["rows"], strict=True)):
        if json_row["seed"] != 1:
            continue
        for key in METRICS:
            assert float(csv_row[key]) == json_row[key]  # the CSV keeps every digit
            if json_row["damping"] == 1e-5:
                assert json_row[key] == serial[json_row["method"]][key], (i, key)  # to the last digit
    full = [r for r in document["rows"] if r["seed"] == 1 and r["method"] == "full"]
    assert full[0]["joint_error_deg"] != full[1]["joint_error_deg"]  # the setting reached the tracker
    assert document["swept"] == ["damping"] and document["failed"] == [] and document["interrupted"] is False
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(list((out / "runs").glob("fast-seed*-*.json"))) == 4
    assert "scenario  damping  method" in table and "per seed (joint-angle error, deg)" in table


def test_a_rerun_skips_finished_evaluations(tmp_path, capsys):
    out = tmp_path / "out"
    command = ["sweep", *QUICK, "--seeds", "0", "--methods", "pca-6", "--out", str(out), "--ray", "off"]
    assert main(command) == 0
    (first,) = (out / "runs").iterdir()
    before, table = first.stat(), (out / "sweep.csv").read_text()
    capsys.readouterr()
    assert main(command) == 0
    assert "1 finished before, skipped; 0 to run" in capsys.readouterr().err
    assert (out / "sweep.csv").read_text() == table and first.stat().st_mtime_ns == before.st_mtime_ns
    command[command.index("--seeds") + 1] = "0-1"  # one more seed: only it runs
    assert main(command) == 0
    assert "1 finished before, skipped; 1 to run" in capsys.readouterr().err
    with open(out / "sweep.csv", newline="") as f:
        assert [r["seed"] for r in csv.DictReader(f)] == ["0", "1"]
    first.write_text("{")  # a damaged result: run again
    assert main(command) == 0
    assert "1 finished before, skipped; 1 to run" in capsys.readouterr().err


def fail_on_seed_1(params, frames, runs):
    if params["seed"] == 1:
        raise FloatingPointError("the fit diverged")
    return len(frames.truth)


def test_a_failed_evaluation_is_reported_and_the_others_finish(tmp_path):
    sweep = Sweep(scenarios=("fast",), seeds=(0, 1, 2), methods=("pca-6",), fixed={"step": 10, "points": 64})
    plan = plan_sweep(sweep, tmp_path, analyse=fail_on_seed_1)
    assert all(params["analyse"] == "fail_on_seed_1" for params, _ in (t.args for t in plan.tasks))
    assert [t.key for t in plan.tasks] == [key_of(t.args[0]) for t in plan.tasks]
    run = run_sweep(plan, LocalEngine())
    assert [label for label, _ in run.failed] == ["fast seed 1"]
    assert run.failed[0][1].startswith("FloatingPointError: the fit diverged (at test_sweep.py:")
    assert [r["seed"] for r in run.rows] == [0, 2] and [r["extra"] for r in run.results] == [12, 12]
    document = json.loads((tmp_path / "sweep.json").read_text())
    assert document["failed"] == [{"evaluation": "fast seed 1", "reason": run.failed[0][1]}]


def test_bad_settings_are_one_line(tmp_path, capsys):
    assert main(["sweep", *QUICK, "--set", "dumping=1", "--out", str(tmp_path / "o"), "--ray", "off"]) == 2
    assert capsys.readouterr().err.startswith("handik: error: --set: unknown setting 'dumping'; choose from ")
    assert not (tmp_path / "o").exists()
