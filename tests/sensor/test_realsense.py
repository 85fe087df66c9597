"""The RealSense path without hardware: frames written through librealsense's software device and
recorder, played back through the RealSense source.

Skipped, with the reason, where pyrealsense2 or the system libusb it loads is missing.
"""

import shutil
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from handik.sensor.realsense import RealSenseUnavailable, import_pyrealsense2

try:
    import_pyrealsense2()
except RealSenseUnavailable as exc:
    pytest.skip(str(exc), allow_module_level=True)

from handik.run.track import track_source
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.realsense import RealSenseCamera, RealSensePlayback, recorder_suffix
from handik.sensor.realsense_writer import write_realsense_recording
from handik.sensor.recording import Recording
from handik.sensor.rosbag import count_depth_frames
from handik.sensor.sources import open_source
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.synthetic.synth import synthesize
from handik.tracker import TrackerConfig

DATA = Path(__file__).parent / "data"
FRAMES = 6


@pytest.fixture(scope="module")
def recorded(tmp_path_factory, model):
    """A synthetic recording folder (320x240, sensor noise, ground truth) and the same depth
    counts written through the software device's recorder."""
    root = tmp_path_factory.mktemp("realsense")
    synthesize(scenario("fast", model).theta[:FRAMES], root / "rec", CameraIntrinsics.default(), model, SensorNoise())
    rec = Recording(root / "rec")
    counts = np.stack([rec.raw(i) for i in range(len(rec))])
    bag = write_realsense_recording(root / f"rec{recorder_suffix()}", counts, rec.camera, fps=30)
    return rec, counts, bag


def test_playback_gives_the_recorded_frames_bit_for_bit(recorded):
    rec, _, bag = recorded
    with open_source(bag) as source:
        assert isinstance(source, RealSensePlayback) and source.kind == "realsense-playback" and not source.is_live
        # intrinsics and depth unit come back from the file's float32 fields exactly as written
        assert source.camera == rec.camera and source.camera.depth_unit_m == 0.000125
        assert source.length == FRAMES and source.ground_truth is None
        frames = list(source)
    assert [f.index for f in frames] == list(range(FRAMES)) and all(f.ok for f in frames)
    for f in frames:
        np.testing.assert_array_equal(f.depth, rec.depth(f.index))  # identical float64 metres
        assert f.timestamp_s == pytest.approx(f.index / 30.0, abs=1e-6) and f.colour is None


@pytest.mark.parametrize("method", ["full", "adaptive"])
def test_playback_tracks_like_the_folder(recorded, tmp_path, method):
    """The same frames through the RealSense input and from the folder give the same per-frame
    estimates and errors."""
    rec, _, bag = recorded
    options = dict(config=TrackerConfig(method=method, n_points=64, reinitialise=False))
    folder_run = track_source(rec.path, tmp_path / "folder.csv", **options)
    bag_run = track_source(bag, tmp_path / "bag.csv", ground_truth=rec.ground_truth, **options)
    theta_folder = np.array([r.theta for r in folder_run.results])
    theta_bag = np.array([r.theta for r in bag_run.results])
    assert theta_bag.shape == (FRAMES, 26)
    difference = float(np.max(np.abs(theta_bag - theta_folder)))
    print(f"{method}: largest |theta_bag - theta_folder| = {difference:.3g}")
    assert difference <= 1e-9
    assert [r.status for r in bag_run.results] == [r.status for r in folder_run.results]
    a, b = folder_run.summary(), bag_run.summary()
    assert b["source"] == "realsense-playback" and b["frames"] == FRAMES
    for key in ("joint_error_deg", "constraint_error_mm", "joint_position_error_mm"):
        assert b[key] == pytest.approx(a[key], rel=1e-9, abs=1e-12), key
    assert (tmp_path / "bag.csv").read_text().splitlines()[1:] == (tmp_path / "folder.csv").read_text().splitlines()[1:]


def test_every_frame_reaches_a_slow_consumer_without_an_index(recorded, monkeypatch):
    """Non-real-time playback waits for the consumer; the end is found from the playback's
    status when the file's frame count is unknown."""
    rec, _, bag = recorded
    monkeypatch.setattr(sys.modules["handik.sensor.realsense"], "count_depth_frames", lambda *a: None)
    source = RealSensePlayback(bag)
    assert source.length is None
    indices = []
    for frame in source:
        time.sleep(0.03)  # slower than the file's frames arrive
        np.testing.assert_array_equal(frame.depth, rec.depth(frame.index))
        indices.append(frame.index)
    assert indices == list(range(FRAMES))


def test_closing_a_playback_midway_returns(recorded):
    _, _, bag = recorded
    source = open_source(bag)
    for frame in source:
        if frame.index == 1:
            break
    t0 = time.perf_counter()
    source.close()
    source.close()
    assert time.perf_counter() - t0 < 5.0
    with pytest.raises(ValueError, match="can be read once"):
        next(iter(source))


def test_ros1_bag_from_an_older_librealsense_plays_back():
    """``realsense-ros1.bag`` was recorded by librealsense 2.57 (see make_ros1_bag.py)."""
    sys.path.insert(0, str(DATA))
    try:
        from make_ros1_bag import CAMERA, FRAMES, counts
    finally:
        sys.path.remove(str(DATA))
    path = DATA / "realsense-ros1.bag"
    assert path.read_bytes()[:13] == b"#ROSBAG V2.0\n"
    assert count_depth_frames(path) == FRAMES
    with open_source(path) as source:
        assert source.camera == CAMERA and source.length == FRAMES
        frames = list(source)
    assert len(frames) == FRAMES
    for f in frames:
        np.testing.assert_array_equal(f.depth, CAMERA.to_metres(counts(f.index)))


def test_the_recorder_writes_the_documented_format(recorded):
    _, _, bag = recorded
    header = bag.read_bytes()[:16]
    if recorder_suffix() == ".db3":
        assert header == b"SQLite format 3\x00"
    else:
        assert header.startswith(b"#ROSBAG V2.0\n")


def test_live_camera_path_through_a_real_time_playback(recorded, tmp_path):
    """The pipeline a camera streams through, fed from a recording made in real time at 30 fps
    (one second, so a slow first frame still leaves frames to come)."""
    rec, counts, _ = recorded
    looped = np.concatenate([counts] * 5)
    paced = write_realsense_recording(tmp_path / f"paced{recorder_suffix()}", looped, rec.camera, real_time=True)
    camera = RealSenseCamera(playback_file=paced)
    assert camera.is_live and camera.length is None and camera.camera == rec.camera
    frames = []

    class Keep:  # a sink that keeps the frames it sees
        def write(self, frame, result, keypoints):
            frames.append(frame)

        def close(self):
            pass

    config = TrackerConfig(method="full", n_points=64)
    run = track_source(camera, tmp_path / "live.csv", config, max_frames=3, sinks=[Keep()])
    camera.close()
    assert len(run.results) == 3 and run.summary()["source"] == "realsense-camera"
    assert len((tmp_path / "live.csv").read_text().splitlines()) == 4
    for frame in frames:  # frames may be dropped in real time; the timestamp says which one came
        recorded_index = round(frame.timestamp_s * 30)
        np.testing.assert_array_equal(frame.depth, rec.depth(recorded_index % FRAMES))


def test_realsense_errors(tmp_path, recorded):
    rec, counts, _ = recorded
    junk = tmp_path / "junk.db3"
    junk.write_bytes(b"\x00" * 100)
    with pytest.raises(ValueError, match=r"junk\.db3: cannot open RealSense recording"):
        open_source(junk)
    other = ".bag" if recorder_suffix() == ".db3" else ".db3"
    with pytest.raises(ValueError, match=f"records \\{recorder_suffix()} files"):
        write_realsense_recording(tmp_path / f"x{other}", counts, rec.camera)
    with pytest.raises(ValueError, match="must be uint16"):
        write_realsense_recording(tmp_path / f"x{recorder_suffix()}", counts.astype(np.int32), rec.camera)
    with pytest.raises(ValueError, match="the intrinsics say"):
        write_realsense_recording(tmp_path / f"x{recorder_suffix()}", counts[:, :10], rec.camera)


def test_a_ros2_bag_folder_opens_its_db3(recorded, tmp_path):
    _, _, bag = recorded
    if bag.suffix != ".db3":
        pytest.skip("this librealsense writes ROS 1 bags")
    folder = tmp_path / "bag"
    folder.mkdir()
    shutil.copy(bag, folder / "rec_0.db3")
    (folder / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    with open_source(folder) as source:
        assert isinstance(source, RealSensePlayback) and source.length == FRAMES
