from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from handik.cli import main as main_module
from handik.cli.postures import parse_column_map, postures
from handik.io.pose_csv import write_pose_csv
from handik.synergy.corpus import default_postures
from handik.synergy.pca import SynergyModel

FINGERFIST = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "postures" / "fingerfist.txt"


def _table(output: str) -> list[list[str]]:
    """The rows of the spectrum table: lines of numbers only."""
    rows = [line.split() for line in output.splitlines()]
    return [row for row in rows if row and all(t.replace(".", "", 1).isdigit() for t in row)]


def test_info_default_prints_the_spectrum_and_errors():
    result = CliRunner().invoke(postures, ["info", "default"])
    assert result.exit_code == 0, result.output
    assert result.output.startswith("default: 6000 postures (default)")
    rows = _table(result.output)
    assert [row[0] for row in rows] == ["1", "2", "3", "4", "5", "6"]
    model = SynergyModel.fit(default_postures())
    assert rows[0][1:3] == [f"{100 * model.explained_variance_ratio_[0]:.2f}"] * 2
    assert rows[4][2] == f"{100 * model.cumulative_variance_ratio_[4]:.2f}"
    assert "Principal angles" not in result.output


def test_info_compares_a_file_with_the_default(tmp_path):
    path = tmp_path / "p.csv"
    drawn = default_postures(seed=5)[:2000]
    write_pose_csv(path, np.hstack([np.zeros((len(drawn), 6)), drawn]))  # another draw of the same generator
    result = CliRunner().invoke(postures, ["info", str(path), "--max-components", "3"])
    assert result.exit_code == 0, result.output
    rows = _table(result.output)
    assert len(rows) == 3 and all(len(row) == 8 for row in rows)
    angles = result.output.splitlines()[-1]
    assert angles.startswith("Principal angles between the top-3 subspaces of the file and the default: ")
    assert max(float(a) for a in angles.split(": ")[1].removesuffix(" deg").split(", ")) < 5.0


def test_build_writes_a_loadable_model(tmp_path):
    out = tmp_path / "model.npz"
    result = CliRunner().invoke(postures, ["build", "default", "--components", "3", "--out", str(out)])
    assert result.exit_code == 0, result.output
    model = SynergyModel.load(out)
    assert model.n_components_ == 3 and model.source == "default" and model.n_samples_ == 6000
    assert f"explaining {100 * model.cumulative_variance_ratio_[2]:.2f} % of the variance" in result.output


def test_glove_column_map_and_its_errors(tmp_path):
    path = tmp_path / "glove.csv"
    raw = np.random.default_rng(0).uniform(0.0, 90.0, (40, 3))
    path.write_text("a,b,c\n" + "\n".join(",".join(map(repr, row.tolist())) for row in raw) + "\n")
    runner = CliRunner()
    ok = runner.invoke(postures, ["info", str(path), "--units", "deg", "--column-map",
                                  "index_mcp_flex=a, index_pip_flex=1:0.5, middle_mcp_flex=c:1:-5"])  # fmt: skip
    assert ok.exit_code == 0, ok.output
    assert "not in the column map, set to zero: thumb_cmc_abd" in ok.output
    assert parse_column_map("x=1:2") == {"x": ("1", 2.0, 0.0)}
    bad = runner.invoke(postures, ["info", str(path), "--column-map", "index_mcp_flex"])
    assert bad.exit_code == 2 and "expected NAME=COLUMN[:GAIN[:OFFSET]], got 'index_mcp_flex'" in bad.output
    missing = runner.invoke(postures, ["info", str(path), "--format", "glove"])
    assert missing.exit_code == 2 and "glove files need --column-map" in missing.output


def test_bad_files_become_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(main_module.COMMANDS, "postures", ("handik.cli.postures", "postures"))
    path = tmp_path / "short.txt"
    path.write_text(" ".join(["0"] * 20) + "\n")
    assert main_module.main(["postures", "info", str(path)]) == 2
    err = capsys.readouterr().err
    assert err == f"handik: error: {path}: row 1 has 20 columns, expected 26 (6 pose values and 20 angles)\n"


@pytest.mark.skipif(not FINGERFIST.exists(), reason="../shared/data is not present")
def test_info_on_fingerfist():
    result = CliRunner().invoke(postures, ["info", str(FINGERFIST)])
    assert result.exit_code == 0, result.output
    print(result.output)
    rows = _table(result.output)
    assert rows[0][1] == "71.26" and rows[4][3] == "93.68"  # file variance %, file cumulative %
    assert "22275 of 120000 angle values lay outside" in result.output
