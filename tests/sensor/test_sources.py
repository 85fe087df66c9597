"""Frame sources: recording folders, .npz depth stacks, dispatch, and RealSense without pyrealsense2."""

import json
import subprocess
import sys

import numpy as np
import pytest

from handik.sensor.camera import CameraIntrinsics
from handik.sensor.recording import Recording
from handik.sensor.sources import FolderSource, NpzSource, open_source, write_npz
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.synthetic.synth import synthesize


@pytest.fixture(scope="module")
def folder(tmp_path_factory, model):
    """A 4-frame synthetic recording folder (160x120) with ground truth."""
    out = tmp_path_factory.mktemp("rec") / "rec"
    synthesize(scenario("fast", model).theta[:4], out, CameraIntrinsics.default(160, 120), model, SensorNoise(), seed=1)
    return out


def raw_stack(path):
    rec = Recording(path)
    return np.stack([rec.raw(i) for i in range(len(rec))])


def test_folder_source_yields_the_recordings_frames(folder):
    rec = Recording(folder)
    with open_source(folder) as source:
        assert isinstance(source, FolderSource) and source.kind == "folder" and not source.is_live
        assert source.length == 4 and source.camera == rec.camera and source.name == str(folder)
        np.testing.assert_array_equal(source.ground_truth, rec.ground_truth)
        frames = list(source)
    assert [f.index for f in frames] == [0, 1, 2, 3] and all(f.ok for f in frames)
    for f in frames:
        np.testing.assert_array_equal(f.depth, rec.depth(f.index))
        assert f.colour is None and f.timestamp_s is None


def test_folder_source_reports_a_broken_frame_and_goes_on(folder, tmp_path):
    import shutil

    broken = tmp_path / "broken"
    shutil.copytree(folder, broken)
    (broken / "000002.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    frames = list(open_source(broken))
    assert [f.ok for f in frames] == [True, True, False, True]
    assert "000002.png: cannot read PNG" in str(frames[2].depth)


def test_npz_round_trip(folder, tmp_path, rng):
    rec = Recording(folder)
    counts = raw_stack(folder)
    colour = rng.integers(0, 256, size=(*counts.shape, 3), dtype=np.uint8)
    stamps = np.arange(4) / 30.0
    write_npz(tmp_path / "stack.npz", counts, rec.camera, rec.ground_truth, colour, stamps)
    with open_source(tmp_path / "stack.npz") as source:
        assert isinstance(source, NpzSource) and source.kind == "npz"
        assert source.camera == rec.camera and source.length == 4
        np.testing.assert_array_equal(source.ground_truth, rec.ground_truth)
        frames = list(source)
    for f in frames:  # bit for bit the folder's metric depth
        np.testing.assert_array_equal(f.depth, rec.depth(f.index))
        np.testing.assert_array_equal(f.colour, colour[f.index])
        assert f.timestamp_s == stamps[f.index]


def test_npz_float_metres_with_intrinsics_keys(tmp_path):
    depth = np.full((2, 6, 8), 0.5)
    depth[0, 0, 0] = np.nan  # no measurement
    np.savez(tmp_path / "m.npz", depth=depth, fx=10.0, fy=11.0, cx=3.5, cy=2.5)
    source = NpzSource(tmp_path / "m.npz")
    assert source.camera == CameraIntrinsics(8, 6, 10.0, 11.0, 3.5, 2.5, 0.001) and source.ground_truth is None
    frames = list(source)
    assert frames[0].depth[0, 0] == 0.0 and np.all(frames[1].depth == 0.5)


def test_npz_bad_frames_are_skipped_with_their_index(tmp_path):
    depth = np.full((3, 6, 8), 0.5)
    depth[1, 2, 2] = np.inf
    depth[2, 0, 0] = -0.1
    np.savez(tmp_path / "m.npz", depth=depth, fx=10.0, fy=10.0, cx=3.5, cy=2.5)
    frames = list(NpzSource(tmp_path / "m.npz"))
    assert [f.ok for f in frames] == [True, False, False]
    assert str(frames[1].depth) == f"{tmp_path / 'm.npz'} frame 1: depth contains infinite values"
    assert "frame 2: depth contains negative values" in str(frames[2].depth)


INTRINSICS = {"fx": 10.0, "fy": 10.0, "cx": 3.5, "cy": 2.5, "depth_unit_m": 0.001}


def stack(**changes):
    """The arrays of a good 2-frame 8x6 stack with ``changes`` (a key set to None is left out)."""
    arrays = {"depth": np.zeros((2, 6, 8), np.uint16), **INTRINSICS, **changes}
    return {k: v for k, v in arrays.items() if v is not None}


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        ({"fx": 1.0}, "no 'depth' array (keys: fx)"),
        (stack(depth=np.zeros((6, 8), np.uint16)), "'depth' must have shape (n, H, W)"),
        (stack(depth=np.zeros((0, 6, 8), np.uint16)), "with n >= 1"),
        (stack(depth=np.zeros((2, 6, 8), bool)), "integer counts or float metres, got bool"),
        (stack(depth=np.full((2, 6, 8), 70000, np.int32)), "counts must lie in 0..65535"),
        (stack(fy=None, cx=None, cy=None, depth_unit_m=None), "no 'intrinsics' and no fy, cx, cy, depth_unit_m"),
        (stack(fx=-1.0), "fx = -1.0 px is implausible"),
        (stack(fx=np.ones(2)), "'fx' must be a number"),
        (stack(width=9), "depth images are 8x6, the intrinsics say 9x6"),
        (stack(intrinsics="{"), "cannot read 'intrinsics' as JSON"),
        (stack(intrinsics=json.dumps({"fx": 1})), "intrinsics lack width"),
        (stack(ground_truth=np.zeros((3, 26))), "3 ground-truth rows for 2 frames"),
        (stack(ground_truth=np.zeros((2, 20))), "shape (n, 26)"),
        (stack(ground_truth=np.full((2, 26), np.nan)), "ground truth row 0, tx: nan is not a finite number"),
        (stack(color=np.zeros((2, 6, 8), np.uint8)), "'color' must be uint8 of shape"),
        (stack(timestamps_s=np.zeros(3)), "'timestamps_s' must have shape (2,)"),
    ],
)
def test_bad_npz_files_name_the_file_and_the_problem(tmp_path, arrays, message):
    path = tmp_path / "bad.npz"
    np.savez(path, **arrays)
    with pytest.raises(ValueError) as info:
        open_source(path)
    assert str(info.value).startswith(str(path)) and message in str(info.value)


@pytest.mark.parametrize("data", [b"", b"not a zip at all", b"PK\x03\x04 truncated"])
def test_npz_that_is_not_an_npz(tmp_path, data):
    path = tmp_path / "junk.npz"
    path.write_bytes(data)
    with pytest.raises(ValueError, match=r"junk\.npz: cannot read \.npz"):
        open_source(path)


def test_npz_with_pickled_objects_is_refused(tmp_path):
    path = tmp_path / "obj.npz"
    np.savez(path, depth=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ValueError, match=r"obj\.npz: cannot read \.npz"):
        open_source(path)


def test_open_source_errors(tmp_path, folder):
    with pytest.raises(ValueError, match="missing: no such file or folder"):
        open_source(tmp_path / "missing")
    (tmp_path / "x.mp4").write_bytes(b"")
    with pytest.raises(ValueError, match=r"x\.mp4: not a recording folder, \.npz depth stack"):
        open_source(tmp_path / "x.mp4")
    with pytest.raises(ValueError, match="ground truth must have shape"):
        open_source(folder, ground_truth=np.zeros((4, 3)))
    with pytest.raises(ValueError, match="3 ground-truth rows for 4 frames"):
        open_source(folder, ground_truth=np.zeros((3, 26)))


def test_ground_truth_csv_replaces_the_folders_own(folder, tmp_path):
    from handik.io.pose_csv import write_pose_csv

    other = np.tile(np.linspace(0, 1, 26), (4, 1))
    write_pose_csv(tmp_path / "gt.csv", other)
    np.testing.assert_array_equal(open_source(folder, ground_truth=tmp_path / "gt.csv").ground_truth, other)


def test_realsense_without_pyrealsense2_is_one_clear_error(monkeypatch, tmp_path):
    from handik.extras import install_command
    from handik.sensor.realsense import RealSenseUnavailable

    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # makes `import pyrealsense2` fail
    (tmp_path / "r.db3").write_bytes(b"")
    for spec in ("realsense://", tmp_path / "r.db3"):
        with pytest.raises(RealSenseUnavailable) as info:
            open_source(spec)
        message = str(info.value)
        assert install_command("realsense") in message and "libusb-1.0-0" in message and "\n" not in message
        assert isinstance(info.value, ValueError)  # so the CLI reports it in one line


@pytest.mark.parametrize(
    ("url", "message"),
    [("realsense://?colour=1", "unknown option 'colour'"), ("realsense://123?width=wide", "width must be an integer")],
)
def test_realsense_url_errors(url, message):
    from handik.sensor.realsense import RealSenseCamera

    with pytest.raises(ValueError, match=message):
        RealSenseCamera.from_url(url)


def test_importing_handik_does_not_import_pyrealsense2():
    code = (
        "import sys, handik, handik.sensor.sources, handik.sensor.realsense, handik.run.track, "
        "handik.cli.track, handik.cli.main; assert 'pyrealsense2' not in sys.modules, 'imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
