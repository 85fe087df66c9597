import json

import pytest
from click.testing import CliRunner

from handik.cli.bench import bench
from handik.synergy.eigen import BACKENDS


@pytest.mark.slow
def test_bench_pca_json_has_every_backend_and_size():
    result = CliRunner().invoke(bench, ["pca", "--json", "--repeats", "3", "--sizes", "20,50"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert [(r["backend"], r["n"]) for r in rows] == [(b, n) for b in BACKENDS for n in (20, 50)]
    assert all(set(r) == {"backend", "n", "us_per_update"} and r["us_per_update"] > 0 for r in rows)


def test_bench_pca_table_and_bad_sizes():
    result = CliRunner().invoke(bench, ["pca", "--repeats", "2", "--sizes", "30"])
    assert result.exit_code == 0, result.output
    lines = result.stdout.splitlines()  # (the progress lines are on stderr)
    assert lines[1].split() == ["backend", "N", "=", "30"]
    assert [line.split()[0] for line in lines[2:7]] == list(BACKENDS)
    assert "Median of 2 updates per cell" in result.output
    bad = CliRunner().invoke(bench, ["pca", "--sizes", "ten"])
    assert bad.exit_code == 2 and "expected comma-separated integers" in bad.output


@pytest.mark.slow
def test_bench_track_json_has_the_documented_keys():
    args = ["track", "--json", "--methods", "adaptive,full", "--k", "64", "--resolutions", "160x120",
            "--frames", "3", "--warmup", "1", "--threads", "1"]  # fmt: skip
    result = CliRunner().invoke(bench, args)
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert [(r["method"], r["backend"], r["monitor"]) for r in rows] == [
        ("adaptive", "fast", True), ("adaptive", "fast", False), ("adaptive", "reference", True),
        ("adaptive", "reference", False), ("full", "fast", True), ("full", "fast", False),
        ("full", "reference", True), ("full", "reference", False),
    ]  # fmt: skip
    for r in rows:
        assert {"fps", "ms_per_stage", "k", "method", "resolution", "backend", "searched_frames"} <= set(r)
        assert r["k"] == 64 and r["resolution"] == "160x120" and r["fps"] > 0 and r["frames"] == 3
        stages = {"preprocess", "track", "refine", "adapt", "monitor", "recover", "correspondences",
                  "normal_equations", "solve", "energy"}  # fmt: skip
        assert stages == set(r["ms_per_stage"])
        assert (r["ms_per_stage"]["monitor"] > 0) == r["monitor"]
    fast, reference = rows[0], rows[2]
    assert (
        fast["joint_error_deg"] == reference["joint_error_deg"]
        or abs(fast["joint_error_deg"] - reference["joint_error_deg"]) < 1e-6
    )


def test_bench_track_table_and_bad_options():
    args = ["track", "--methods", "pca", "--k", "64", "--resolutions", "160x120", "--frames", "2", "--warmup", "0",
            "--backends", "fast"]  # fmt: skip
    result = CliRunner().invoke(bench, args)
    assert result.exit_code == 0, result.output
    assert "pca" in result.output and "fps" in result.output
    assert "correspondences normal_equations" in result.output  # whole names in the header
    bad_options = (("--methods", "sparse", "unknown method"), ("--resolutions", "big", "WIDTHxHEIGHT"),
                   ("--backends", "gpu", "fast and/or reference"), ("--k", "x", "integers"))  # fmt: skip
    for option, value, message in bad_options:
        bad = CliRunner().invoke(bench, ["track", option, value])
        assert bad.exit_code == 2 and message in bad.output, bad.output
