import numpy as np
import pytest

from handik.cli.main import main
from handik.io.pose_csv import write_pose_csv
from handik.sensor.recording import Recording
from handik.synthetic.scenarios import scenario


def test_synth_scenario_and_csv(tmp_path, capsys, model):
    assert main(["synth", "--list"]) == 0
    assert "benchmark" in capsys.readouterr().out
    theta = scenario("fast", model).theta[:5]
    write_pose_csv(tmp_path / "gt.csv", theta)
    assert (
        main(["synth", str(tmp_path / "gt.csv"), "--out", str(tmp_path / "rec"), "--width", "160", "--height", "120"])
        == 0
    )
    assert "wrote 5 frames (160x120)" in capsys.readouterr().out
    rec = Recording(tmp_path / "rec")
    np.testing.assert_array_equal(rec.ground_truth, theta)
    assert rec.camera.fx == 119.0


def test_synth_errors(tmp_path, capsys):
    assert main(["synth", "--out", str(tmp_path / "x")]) == 2
    assert "give either POSTURES.csv or --scenario NAME" in capsys.readouterr().err
    (tmp_path / "bad.csv").write_text("frame,tx\n")
    assert main(["synth", str(tmp_path / "bad.csv"), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("handik: error:") and "bad.csv: missing columns" in err and "\n" not in err
    assert main(["synth", "--scenario", "nope", "--out", str(tmp_path / "x")]) == 2


@pytest.mark.slow
def test_segment_writes_overlays(tmp_path, capsys):
    assert main(["synth", "--scenario", "fast", "--out", str(tmp_path / "rec"), "--noise", "none"]) == 0
    capsys.readouterr()
    assert main(["segment", str(tmp_path / "rec"), "--out", str(tmp_path / "ov")]) == 0
    out = capsys.readouterr().out
    assert "000000.png" in out and "overlays written" in out
    assert len(list((tmp_path / "ov").glob("*_overlay.png"))) == len(Recording(tmp_path / "rec"))


def test_segment_fit_prints_the_fit_and_draws_the_model(tmp_path, capsys, model):
    """--fit: each frame fitted from scratch; the mean point distance per frame, and the
    fitted hand's outline (green) in the overlay."""
    write_pose_csv(tmp_path / "gt.csv", scenario("spread", model).theta[[0, 40]])
    assert main(["synth", str(tmp_path / "gt.csv"), "--out", str(tmp_path / "rec")]) == 0
    capsys.readouterr()
    assert main(["segment", str(tmp_path / "rec"), "--fit", "--points", "200", "--out", str(tmp_path / "ov")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[-2:] == ["fit", "mm"]
    fits = [float(line.split()[-1]) for line in lines[1:3]]
    assert all(0 < f < 5.0 for f in fits), fits
    from PIL import Image

    image = np.array(Image.open(tmp_path / "ov" / "000000_overlay.png"))
    assert (np.all(image == (40, 230, 60), axis=-1)).sum() > 100
