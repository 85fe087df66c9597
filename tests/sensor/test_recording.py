import numpy as np
import pytest

from handik.sensor.camera import CameraIntrinsics
from handik.sensor.recording import (
    Recording,
    file_numbers,
    natural_key,
    read_depth_png,
    write_depth_png,
    write_recording,
)
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.synthetic.synth import render_sequence, synthesize


def test_synth_round_trip(model, tmp_path):
    theta = scenario("fast", model).theta[::10]
    camera = CameraIntrinsics.default(160, 120)
    result = synthesize(theta, tmp_path / "rec", camera, model, SensorNoise(), seed=3)
    assert result.frames == len(theta) and np.all(result.hand_pixels > 100)
    rec = Recording(tmp_path / "rec")
    assert len(rec) == len(theta) and rec.camera == camera
    np.testing.assert_array_equal(rec.ground_truth, theta)
    expected = list(render_sequence(theta, camera, model, SensorNoise(), seed=3))
    for i in range(len(rec)):
        np.testing.assert_array_equal(rec.raw(i), camera.to_raw(expected[i]))
        np.testing.assert_allclose(rec.depth(i), expected[i], atol=1e-12)


def test_natural_order():
    names = ["110.png", "30.png", "frame2.png", "frame10.png", "50.png"]
    assert sorted(names, key=natural_key) == ["30.png", "50.png", "110.png", "frame2.png", "frame10.png"]


def test_file_numbers_name_the_frames_where_every_name_has_one():
    from pathlib import Path

    def numbers(*names):
        return file_numbers([Path(n) for n in names])

    assert numbers("0.png", "20.png", "120.png") == [0, 20, 120]
    assert numbers("000007.png", "frame_0012.png", "cam2_0013.png") == [7, 12, 13]  # the last run of digits
    assert numbers("0.png", "left.png") is None  # a name without a number: numbered by order
    assert numbers("a_3.png", "b_3.png") is None  # two names, one number: numbered by order


def test_bad_pngs_are_named(tmp_path):
    (tmp_path / "truncated.png").write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00")
    with pytest.raises(ValueError, match=r"truncated\.png: cannot read PNG"):
        read_depth_png(tmp_path / "truncated.png")
    write_depth_png(tmp_path / "small.png", np.zeros((10, 12), dtype=np.uint16))
    with pytest.raises(ValueError, match=r"small\.png: image is 12x10, intrinsics say 320x240"):
        read_depth_png(tmp_path / "small.png", CameraIntrinsics.default())
    with pytest.raises(ValueError, match="no such file"):
        read_depth_png(tmp_path / "missing.png")


def test_bad_folders_are_named(tmp_path):
    with pytest.raises(ValueError, match="not a recording folder"):
        Recording(tmp_path / "nothing")
    with pytest.raises(ValueError, match="no intrinsics file"):
        Recording(tmp_path)
    CameraIntrinsics.default().save_json(tmp_path / "intrinsics.json")
    with pytest.raises(ValueError, match="no depth PNGs"):
        Recording(tmp_path)
    write_recording(tmp_path, CameraIntrinsics.default(), [np.zeros((240, 320))] * 2, np.zeros((2, 26)))
    (tmp_path / "ground_truth.csv").write_text((tmp_path / "ground_truth.csv").read_text().rsplit("\n", 2)[0] + "\n")
    with pytest.raises(ValueError, match="1 rows for 2 depth frames"):
        Recording(tmp_path)


def test_reads_the_real_recordings(shared_data):
    rec = Recording(shared_data / "depth" / "sr305-open-hand")
    assert [p.name for p in rec.depth_files][:3] == ["30.png", "50.png", "70.png"]
    assert rec.numbers == list(range(30, 171, 20))
    spread = Recording(shared_data / "depth" / "sr305-spread-fingers")  # (it has no 120.png)
    assert spread.numbers == [0, 20, 40, 60, 80, 100, 140, 160, 180, 200, 220]
    depth = rec.depth(0)
    assert depth.shape == (480, 640) and 0.3 < np.median(depth[depth > 0]) < 1.5
