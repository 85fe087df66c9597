import json

from click.testing import CliRunner

from handik.cli.bench import bench
from handik.synergy.eigen import BACKENDS


def test_bench_pca_json_has_every_backend_and_size():
    result = CliRunner().invoke(bench, ["pca", "--json", "--repeats", "3", "--sizes", "20,50"])
    assert result.exit_code == 0, result.output
    rows = json.loads(result.output)
    assert [(r["backend"], r["n"]) for r in rows] == [(b, n) for b in BACKENDS for n in (20, 50)]
    assert all(set(r) == {"backend", "n", "us_per_update"} and r["us_per_update"] > 0 for r in rows)


def test_bench_pca_table_and_bad_sizes():
    result = CliRunner().invoke(bench, ["pca", "--repeats", "2", "--sizes", "30"])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    assert lines[1].split() == ["backend", "N", "=", "30"]
    assert [line.split()[0] for line in lines[2:7]] == list(BACKENDS)
    assert "Median of 2 updates per cell" in result.output
    bad = CliRunner().invoke(bench, ["pca", "--sizes", "ten"])
    assert bad.exit_code == 2 and "expected comma-separated integers" in bad.output
