"""Property-based checks: corrupted files and frames give a clear error or a skipped frame,
never a crash or a hang."""

import json

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handik.io.pose_csv import read_theta_csv
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.recording import read_depth_png, write_depth_png
from handik.tracker import Tracker, TrackerConfig

SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@SETTINGS
@given(st.binary(max_size=400))
def test_depth_png_reader_on_random_bytes(tmp_path, data):
    path = tmp_path / "frame.png"
    path.write_bytes(data)
    try:
        raw = read_depth_png(path)
    except ValueError as exc:
        assert str(path) in str(exc)
    else:
        assert raw.dtype == np.uint16 and raw.ndim == 2


@SETTINGS
@given(st.integers(0, 2000), st.integers(1, 60))
def test_depth_png_reader_on_truncated_files(tmp_path, cut, size):
    path = tmp_path / "frame.png"
    write_depth_png(path, np.arange(size * size, dtype=np.uint16).reshape(size, size))
    data = path.read_bytes()
    path.write_bytes(data[: min(cut, len(data) - 1)])
    try:
        read_depth_png(path)
    except ValueError as exc:
        assert str(path) in str(exc)


json_values = st.recursive(
    st.none() | st.booleans() | st.floats(allow_nan=True) | st.integers() | st.text(max_size=5),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=8),
    max_leaves=20,
)


@SETTINGS
@given(json_values)
def test_intrinsics_reader_on_random_json(tmp_path, value):
    path = tmp_path / "intrinsics.json"
    path.write_text(json.dumps(value))
    try:
        CameraIntrinsics.load_json(path)
    except ValueError as exc:
        assert str(path) in str(exc)


@SETTINGS
@given(st.dictionaries(st.sampled_from(["width", "height", "fx", "fy", "cx", "cy", "depth_unit_m"]),
                       st.floats(allow_nan=True, allow_infinity=True) | st.integers(-5, 5000), min_size=7))  # fmt: skip
def test_intrinsics_values(tmp_path, value):
    path = tmp_path / "intrinsics.json"
    path.write_text(json.dumps(value))
    try:
        camera = CameraIntrinsics.load_json(path)
    except ValueError as exc:
        assert str(path) in str(exc)
    else:
        assert camera.fx > 0 and camera.width >= 1 and camera.depth_unit_m > 0


@SETTINGS
@given(st.text(max_size=600))
def test_theta_csv_reader_on_random_text(tmp_path, text):
    path = tmp_path / "gt.csv"
    path.write_text(text)
    try:
        _, theta = read_theta_csv(path)
    except ValueError as exc:
        assert str(path) in str(exc)
    else:
        assert theta.shape[1] == 26 and np.all(np.isfinite(theta))


@settings(max_examples=25, deadline=None)
@given(
    st.sampled_from(["zeros", "nan", "inf", "noise", "speck", "far", "negative"]),
    st.integers(0, 2**32 - 1),
)
def test_tracker_survives_corrupted_frames(kind, seed):
    model_camera = CameraIntrinsics(80, 60, 60.0, 60.0, 39.5, 29.5, 0.001)
    rng = np.random.default_rng(seed)
    depth = {
        "zeros": np.zeros((60, 80)),
        "nan": np.full((60, 80), np.nan),
        "inf": np.where(rng.random((60, 80)) < 0.5, np.inf, 0.5),
        "noise": rng.uniform(0.1, 2.0, (60, 80)),
        "speck": np.where(rng.random((60, 80)) < 0.02, 0.5, 0.0),
        "far": np.full((60, 80), 5.0),
        "negative": -rng.random((60, 80)),
    }[kind]
    from handik.hand.model import HandModel

    tracker = Tracker(HandModel.default(), model_camera, config=TrackerConfig(method="full", n_points=64))
    for _ in range(2):
        result = tracker.process(depth)
        assert result.status in ("no-hand", "initialised", "ok", "lost", "reinitialised")
        if result.status != "no-hand":
            assert np.all(np.isfinite(result.theta))
