import numpy as np
import pytest
from PIL import Image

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


def test_synth_writes_a_scene_with_its_camera_and_labels(tmp_path, capsys):
    assert main(["synth", "--list"]) == 0
    listed = capsys.readouterr().out
    assert "scene-body" in listed and "no-hand-torso" in listed
    assert main(["synth", "--scenario", "scene-jumps", "--out", str(tmp_path / "rec")]) == 0
    assert "wrote 62 frames (320x240, depth unit 0.125 mm) of scene-jumps" in capsys.readouterr().out
    rec = Recording(tmp_path / "rec")
    assert len(rec) == 62 and rec.ground_truth.shape == (62, 26)
    labels = np.asarray(Image.open(tmp_path / "rec" / "labels" / "000000.png"))
    assert labels.shape == (240, 320) and set(np.unique(labels)) <= {0, 1, 2, 3} and (labels == 1).any()
    # where the label says nothing was measured, the depth is 0
    assert np.all(rec.depth(0)[labels == 0] == 0)
    # a scene's camera is its own
    assert main(["synth", "--scenario", "no-hand-wall", "--out", str(tmp_path / "w"), "--width", "640"]) == 2
    assert "scene no-hand-wall has its own camera; --width cannot be set for it" in capsys.readouterr().err
