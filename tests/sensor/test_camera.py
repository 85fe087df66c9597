import json

import numpy as np
import pytest

from handik.sensor.camera import CameraIntrinsics


@pytest.fixture
def camera():
    return CameraIntrinsics(640, 480, 476.007, 476.5, 313.683, 242.755, 0.000125)


def test_backproject_then_project_is_identity(camera):
    rng = np.random.default_rng(0)
    depth = rng.uniform(0.3, 1.2, size=(480, 640))
    points = camera.backproject(depth)
    uv = camera.project(points)
    u, v = np.meshgrid(np.arange(640), np.arange(480))
    np.testing.assert_allclose(uv[..., 0], u, atol=1e-9)
    np.testing.assert_allclose(uv[..., 1], v, atol=1e-9)
    np.testing.assert_array_equal(points[..., 2], depth)


def test_literal_backprojection(camera):
    depth = np.zeros((480, 640))
    depth[100, 200] = 0.5
    points = camera.backproject(depth)
    np.testing.assert_allclose(points[100, 200], [(200 - 313.683) / 476.007 * 0.5, (100 - 242.755) / 476.5 * 0.5, 0.5])
    assert np.isnan(points[0, 0]).all()
    np.testing.assert_allclose(camera.backproject_pixels([200], [100], [0.5])[0], points[100, 200])


def test_raw_conversion_rounds_and_rejects_out_of_range(camera):
    depth = np.array([[0.5, 0.50006, np.nan, -1.0, 9.0]])
    raw = CameraIntrinsics(5, 1, 1, 1, 0, 0, 0.000125).to_raw(depth)
    np.testing.assert_array_equal(raw, [[4000, 4000, 0, 0, 0]])  # 9 m > 65535 counts of 0.125 mm
    assert raw.dtype == np.uint16


def test_json_round_trip(camera, tmp_path):
    camera.save_json(tmp_path / "intrinsics.json")
    assert CameraIntrinsics.load_json(tmp_path / "intrinsics.json") == camera
    data = json.loads((tmp_path / "intrinsics.json").read_text())
    assert set(data) == {"width", "height", "fx", "fy", "cx", "cy", "depth_unit_m"}


def test_reads_the_shared_recording_format(tmp_path):
    (tmp_path / "intrinsics.json").write_text(
        '{"width": 640, "height": 480, "fx": 476.007, "fy": 476.007, "cx": 313.683, "cy": 242.755, '
        '"depth_unit_m": 0.000125}'
    )
    camera = CameraIntrinsics.load_json(tmp_path / "intrinsics.json")
    assert camera.width == 640 and camera.depth_unit_m == 0.000125


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("{", "cannot read intrinsics"),
        ('{"width": 640}', "intrinsics lack height, fx, fy, cx, cy, depth_unit_m"),
        (
            '{"width": 640, "height": 480, "fx": -1, "fy": 1, "cx": 0, "cy": 0, "depth_unit_m": 0.001}',
            r"fx = -1 px is implausible for an image of 640x480 px \(expected 64 to 6400 px",
        ),
        (
            '{"width": 64.5, "height": 480, "fx": 1, "fy": 1, "cx": 0, "cy": 0, "depth_unit_m": 0.001}',
            r"width must be a whole number of pixels in 1\.\.4096, got 64\.5",
        ),
        (
            '{"width": 640, "height": 480, "fx": "a", "fy": 1, "cx": 0, "cy": 0, "depth_unit_m": 0.001}',
            "fx must be a finite number",
        ),
        ("[1, 2]", "must be a JSON object"),
        ('{"width": 1' + "0" * 400 + "}", r"the number 100000000000\.\.\. is too large"),
        ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
        ('{"width": NaN}', "NaN is not a JSON number"),
    ],
)
def test_bad_intrinsics_name_the_file(tmp_path, text, message):
    path = tmp_path / "intrinsics.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        CameraIntrinsics.load_json(path)
    assert str(path) in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(ValueError, match="no intrinsics file"):
        CameraIntrinsics.load_json(tmp_path / "intrinsics.json")


def test_default_and_scaled():
    camera = CameraIntrinsics.default()
    assert (camera.width, camera.height, camera.fx) == (320, 240, 238.0)
    big = camera.scaled(640, 480)
    assert big.fx == 476.0 and big.cx == pytest.approx(319.5)


def test_grid_is_the_camera_of_every_step_th_pixel(camera):
    grid = camera.grid(4, 2)
    assert (grid.width, grid.height) == (160, 120)
    np.testing.assert_allclose(grid.project([[0.1, -0.05, 0.6]]) * 4 + 2, camera.project([[0.1, -0.05, 0.6]]))
    # a camera at the edge of a plausible range stays usable on a grid (its rounded size is not checked again)
    edge = CameraIntrinsics(641, 480, 64.2, 64.2, -320.5, 240.0, 0.001)
    assert edge.grid(4, 2).cx == (-320.5 - 2) / 4
    with pytest.raises(ValueError, match="a grid needs step >= 1"):
        camera.grid(0)
