"""``handik track`` on every kind of source: folders, .npz stacks, RealSense recordings, cameras."""

import json
import sys

import numpy as np
import pytest

from handik.cli.main import main
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.recording import Recording
from handik.sensor.sources import FolderSource, write_npz
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.synthetic.synth import synthesize
from handik.tracker import TrackerConfig

FRAMES = 5
TRACK = ["--method", "full", "--points", "64", "--no-reinitialise"]


@pytest.fixture(scope="module")
def folder(tmp_path_factory, model):
    out = tmp_path_factory.mktemp("track") / "rec"
    synthesize(scenario("fast", model).theta[:FRAMES], out, CameraIntrinsics.default(), model, SensorNoise(), seed=2)
    return out


@pytest.fixture(scope="module")
def folder_csv(folder, tmp_path_factory):
    out = tmp_path_factory.mktemp("folder-run") / "folder.csv"
    assert main(["track", str(folder), "--out", str(out), *TRACK]) == 0
    return out


def rows(path):
    return path.read_text().splitlines()[1:]


def test_npz_stack_tracks_like_the_folder(folder, folder_csv, tmp_path):
    rec = Recording(folder)
    write_npz(tmp_path / "s.npz", np.stack([rec.raw(i) for i in range(FRAMES)]), rec.camera, rec.ground_truth)
    out = tmp_path / "npz.csv"
    assert (
        main(["track", str(tmp_path / "s.npz"), "--out", str(out), "--summary", str(tmp_path / "s.json"), *TRACK]) == 0
    )
    assert rows(out) == rows(folder_csv)
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["source"] == "npz" and summary["frames"] == FRAMES and "joint_error_deg" in summary


def test_max_frames(folder, folder_csv, tmp_path):
    out = tmp_path / "r.csv"
    assert main(["track", str(folder), "--out", str(out), "--max-frames", "2", *TRACK]) == 0
    assert rows(out) == rows(folder_csv)[:2]


def test_bad_sources_are_one_line(tmp_path, capsys, monkeypatch):
    from handik.extras import install_command

    assert main(["track", str(tmp_path / "nothing"), "--out", str(tmp_path / "r.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"handik: error: {tmp_path / 'nothing'}: no such file or folder"
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # as if it were not installed
    from handik import outputs

    monkeypatch.setattr(outputs, "claim", NoClaim())  # refused before any output is created
    assert main(["track", "realsense://", "--out", str(tmp_path / "r.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("handik: error: RealSense input needs pyrealsense2") and "\n" not in err
    assert install_command("realsense") in err and "libusb-1.0-0" in err


class Interrupted(FolderSource):
    """A folder whose stream stops with ``error`` (Ctrl-C, an unplugged camera) after ``after`` frames."""

    def __init__(self, path, after: int, live: bool, error: BaseException) -> None:
        super().__init__(path)
        self.after, self.is_live, self.error = after, live, error
        if live:
            self.length = None

    def __iter__(self):
        for frame in super().__iter__():
            if frame.index == self.after:
                raise self.error
            yield frame


@pytest.mark.parametrize("live", [False, True])
def test_ctrl_c_ends_the_run_keeping_every_finished_frame(folder, folder_csv, tmp_path, capsys, monkeypatch, live):
    import handik.sensor.sources

    source = Interrupted(folder, 3, live, KeyboardInterrupt())
    monkeypatch.setattr(handik.sensor.sources, "open_source", lambda spec, gt=None: source)
    out, summary = tmp_path / "r.csv", tmp_path / "s.json"
    status = main(["track", str(folder), "--out", str(out), "--summary", str(summary), *TRACK])
    assert status == (0 if live else 130)  # Ctrl-C is how a camera run ends
    assert rows(out) == rows(folder_csv)[:3]
    data = json.loads(summary.read_text())
    assert data["interrupted"] is True and data["frames"] == 3
    captured = capsys.readouterr()
    assert "interrupted after 3 frames" in captured.err
    assert ("Ctrl-C stops" in captured.err) == live


def test_a_camera_that_stops_delivering_ends_the_run_with_an_error(folder, folder_csv, tmp_path, capsys, monkeypatch):
    import handik.sensor.sources

    source = Interrupted(folder, 2, True, OSError("realsense://: no frame within 5 s"))
    monkeypatch.setattr(handik.sensor.sources, "open_source", lambda spec, gt=None: source)
    # (the camera is a stand-in: pyrealsense2 and the system libusb are not needed for it)
    monkeypatch.setattr(handik.sensor.sources, "check_source", lambda spec: None)
    out, summary = tmp_path / "r.csv", tmp_path / "s.json"
    assert main(["track", "realsense://", "--out", str(out), "--summary", str(summary), *TRACK]) == 2
    assert rows(out) == rows(folder_csv)[:2]
    assert json.loads(summary.read_text())["source_error"] == "realsense://: no frame within 5 s"
    assert capsys.readouterr().err.endswith("handik: error: realsense://: no frame within 5 s\n")


def test_fps_line_rewrites_itself_on_stderr(capsys):
    from handik.cli.track import FpsLine

    line = FpsLine(every_s=0.0)
    line.update(3)
    line.update(4)
    line.finish()
    err = capsys.readouterr().err
    assert err.startswith("\rtracked 3 frames,") and "\rtracked 4 frames," in err and err.endswith(" fps \n")


def test_realsense_recording_tracks_like_the_folder(folder, folder_csv, tmp_path):
    from handik.sensor.realsense import RealSenseUnavailable, recorder_suffix
    from handik.sensor.realsense_writer import write_realsense_recording

    try:
        suffix = recorder_suffix()
    except RealSenseUnavailable as exc:
        pytest.skip(str(exc))
    rec = Recording(folder)
    bag = write_realsense_recording(tmp_path / f"r{suffix}", np.stack([rec.raw(i) for i in range(FRAMES)]), rec.camera)
    (tmp_path / "gt.csv").write_text((folder / "ground_truth.csv").read_text())
    out, summary = tmp_path / "bag.csv", tmp_path / "bag.json"
    assert main(["track", str(bag), "--out", str(out), "--ground-truth", str(tmp_path / "gt.csv"),
                 "--summary", str(summary), *TRACK]) == 0  # fmt: skip
    assert rows(out) == rows(folder_csv)
    data = json.loads(summary.read_text())
    assert data["source"] == "realsense-playback" and data["frames"] == FRAMES and "joint_error_deg" in data


def test_bvh_and_rerun_outputs_follow_the_tracked_frames(folder, folder_csv, tmp_path, model):
    """--bvh: the independent parser's joint rotations equal forward kinematics of the CSV's
    theta; --save-rrd: rerun's reader finds the entities, one row per frame."""
    from scipy.spatial.transform import Rotation

    from handik.hand.kinematics import forward_kinematics
    from handik.hand.layout import JOINT_NAMES, PARAM_NAMES
    from handik.io.bvh import JOINT_CHANNELS

    bvh = pytest.importorskip("bvh")
    rr = pytest.importorskip("rerun")
    out, motion, recording = tmp_path / "r.csv", tmp_path / "r.bvh", tmp_path / "r.rrd"
    assert main(["track", str(folder), "--out", str(out), *TRACK, "--bvh", str(motion), "--fps", "25",
                 "--save-rrd", str(recording)]) == 0  # fmt: skip
    assert rows(out) == rows(folder_csv)
    header = out.read_text().splitlines()[0].split(",")
    theta = np.array([[float(v) for v in row.split(",")[1:27]] for row in rows(out)])
    assert header[1:27] == list(PARAM_NAMES)
    parsed = bvh.Bvh(motion.read_text())
    assert parsed.nframes == FRAMES and parsed.frame_time == pytest.approx(1 / 25)
    for i, pose in enumerate(theta):
        frames = forward_kinematics(model, pose)
        for j, name in enumerate(JOINT_NAMES[1:], start=1):
            local = np.linalg.inv(frames[model.parents[j]]) @ frames[j]
            zxy = parsed.frame_joint_channels(i, name, list(JOINT_CHANNELS))
            got = Rotation.from_euler("ZXY", zxy, degrees=True).as_matrix()
            np.testing.assert_allclose(got, local[:3, :3], atol=1e-6)
    if hasattr(rr, "chunk") and hasattr(rr.chunk, "RrdReader"):
        entities = {chunk.entity_path for chunk in rr.chunk.RrdReader(recording).stream()}
        for entity in ("/world/camera/depth", "/world/points", "/world/hand/capsules", "/world/hand/keypoints"):
            assert entity in entities, sorted(entities)
        assert any(e.startswith("/joint_angles_deg") for e in entities)


def test_hand_size_options(folder, folder_csv, tmp_path, model):
    """--hand-model / --hand-scale set the hand; --calibrate fits its scale (a default-size
    hand here, so about 1) and reports it in the summary."""
    model.save_json(tmp_path / "hand.json")
    out = tmp_path / "r.csv"
    assert main(["track", str(folder), "--out", str(out), *TRACK, "--hand-model", str(tmp_path / "hand.json")]) == 0
    # the JSON round trip of the model is exact to rounding, so the estimates agree to rounding
    theta = np.array([[float(v) for v in row.split(",")[1:27]] for row in rows(out)])
    expected = np.array([[float(v) for v in row.split(",")[1:27]] for row in rows(folder_csv)])
    np.testing.assert_allclose(theta, expected, atol=1e-6)
    summary = tmp_path / "s.json"
    assert main(["track", str(folder), "--out", str(out), *TRACK, "--calibrate", "3", "--summary", str(summary)]) == 0
    info = json.loads(summary.read_text())
    assert info["calibrated_scale"] == pytest.approx(1.0, abs=0.02) and info["hand_scale"] == info["calibrated_scale"]
    args = ["track", str(folder), "--out", str(out), *TRACK, "--hand-scale", "1.2", "--summary", str(summary)]
    assert main(args) == 0
    assert json.loads(summary.read_text())["hand_scale"] == pytest.approx(1.2)
    assert main(["track", str(folder), "--out", str(out), "--hand-scale", "-1"]) == 2


def test_outputs_follow_the_tracked_hand_size(folder, tmp_path, model):
    """With --hand-scale the keypoints and the BVH skeleton are those of the scaled hand."""
    from handik.hand.keypoints import keypoints

    bvh = pytest.importorskip("bvh")
    out, kp, motion = tmp_path / "r.csv", tmp_path / "kp.csv", tmp_path / "r.bvh"
    assert main(["track", str(folder), "--out", str(out), *TRACK, "--hand-scale", "1.2", "--keypoints", str(kp),
                 "--bvh", str(motion)]) == 0  # fmt: skip
    big = model.with_scale(1.2)
    theta = np.array([[float(v) for v in row.split(",")[1:27]] for row in rows(out)])
    points = np.array([[float(v) for v in row.split(",")[2:65]] for row in rows(kp)])
    np.testing.assert_allclose(points[0].reshape(21, 3), keypoints(big, theta[0]), atol=1e-6)
    parsed = bvh.Bvh(motion.read_text())
    offsets = np.array([parsed.joint_offset(n) for n in parsed.get_joints_names()[1:]]) / 100.0
    np.testing.assert_allclose(offsets, big.arrays.offsets[1:], atol=1e-8)


def test_a_sink_that_fails_to_close_does_not_leak_the_others(folder, tmp_path):
    from handik.run.track import track_source

    closed = []

    class Sink:
        def __init__(self, name, fail):
            self.name, self.fail = name, fail

        def write(self, frame, result, keypoints):
            pass

        def close(self):
            closed.append(self.name)
            if self.fail:
                raise OSError(f"{self.name}: disk full")

    with pytest.raises(OSError, match="first: disk full"):
        config = TrackerConfig(method="full", n_points=64)
        track_source(folder, tmp_path / "r.csv", config, sinks=[Sink("first", True), Sink("second", False)])
    assert closed == ["first", "second"]


def test_bvh_waits_for_the_calibrated_size(folder, tmp_path, model):
    bvh = pytest.importorskip("bvh")
    out, motion, summary = tmp_path / "r.csv", tmp_path / "r.bvh", tmp_path / "s.json"
    assert main(["track", str(folder), "--out", str(out), *TRACK, "--calibrate", "3", "--bvh", str(motion),
                 "--summary", str(summary)]) == 0  # fmt: skip
    scale = json.loads(summary.read_text())["calibrated_scale"]
    parsed = bvh.Bvh(motion.read_text())
    assert parsed.nframes == FRAMES
    offsets = np.array([parsed.joint_offset(n) for n in parsed.get_joints_names()[1:]]) / 100.0
    np.testing.assert_allclose(offsets, model.with_scale(scale).arrays.offsets[1:], atol=1e-8)


def test_frames_without_a_hand_are_empty_rows_and_the_bvh_holds_the_pose(folder, tmp_path):
    """A frame without a hand: empty theta and keypoint cells (status no-hand), nulls over UDP;
    the BVH, which needs a pose per frame, repeats the last one."""
    import socket

    bvh = pytest.importorskip("bvh")
    rec = Recording(folder)
    depth = np.stack([rec.raw(i) for i in range(FRAMES)])
    depth[2] = 0
    write_npz(tmp_path / "s.npz", depth, rec.camera, rec.ground_truth)
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(5.0)
    out, kp, motion = tmp_path / "r.csv", tmp_path / "k.csv", tmp_path / "r.bvh"
    assert main(["track", str(tmp_path / "s.npz"), "--out", str(out), *TRACK, "--keypoints", str(kp), "--bvh",
                 str(motion), "--stream", f"udp://127.0.0.1:{listener.getsockname()[1]}"]) == 0  # fmt: skip
    messages = [json.loads(listener.recv(65536)) for _ in range(FRAMES)]
    listener.close()
    cells = [row.split(",") for row in rows(out)]
    assert [c[27] for c in cells] == ["ok", "ok", "no-hand", "reinitialised", "ok"]
    assert cells[2][1:27] == [""] * 26 and all(v != "" for c in cells[:2] + cells[3:] for v in c[1:27])
    keypoint_cells = [row.split(",") for row in rows(kp)]
    assert keypoint_cells[2][1] == "no-hand" and keypoint_cells[2][2:] == [""] * (63 + 1 + 42)  # (hand, flags)
    assert cells[2][29:] == [""] * (1 + 1 + 18)  # (error, hand, the part columns)
    assert messages[2]["status"] == "no-hand" and messages[2]["theta"] == [None] * 26
    assert messages[2]["hand"] == "" and messages[2]["parts"] is None and messages[2]["keypoints_visible"] is None
    assert all(p == [None] * 3 for p in messages[2]["keypoints"])
    assert all(v is not None for v in messages[1]["theta"])
    parsed = bvh.Bvh(motion.read_text())
    assert parsed.nframes == FRAMES and parsed.frames[2] == parsed.frames[1]


def test_working_width_segments_on_every_other_pixel(folder, tmp_path):
    """--working-width 160 on a 320x240 recording segments it at 160x120: every frame still
    tracked."""
    out = tmp_path / "r.csv"
    assert main(["track", str(folder), "--out", str(out), *TRACK, "--working-width", "160"]) == 0
    statuses = [row.split(",")[27] for row in rows(out)]
    assert len(statuses) == FRAMES and set(statuses) <= {"ok", "reinitialised"}, statuses


def test_finger_search_reaches_the_tracker_of_track_and_batch(folder, tmp_path, monkeypatch):
    """--finger-search N is TrackerConfig.search_finger_rounds for handik track (the run
    tracks) and for every recording of handik batch track; 0 by default."""
    from handik.batch.track import TrackSettings
    from handik.run import track as run_track

    seen = []
    original = run_track.tracker_config
    monkeypatch.setattr(run_track, "tracker_config", lambda *a, **k: seen.append(original(*a, **k)) or seen[-1])
    out = tmp_path / "r.csv"
    assert main(["track", str(folder), "--out", str(out), *TRACK, "--finger-search", "2", "--max-frames", "3"]) == 0
    assert seen[-1].search_finger_rounds == 2 and len(rows(out)) == 3
    assert TrackSettings(finger_search=2).config().search_finger_rounds == 2
    assert TrackSettings().config().search_finger_rounds == 0 == original().search_finger_rounds


def test_no_held_switches_the_held_object_test_off_for_track_and_batch(folder, tmp_path, monkeypatch):
    """--no-held: the segmentation looks for no object held in the hand (SegmentConfig.held
    None), for handik track and every recording of handik batch track; on by default."""
    from handik.batch.track import TrackSettings
    from handik.preprocess.held import HeldConfig
    from handik.run import track as run_track

    seen = []
    original = run_track.tracker_config
    monkeypatch.setattr(run_track, "tracker_config", lambda *a, **k: seen.append(original(*a, **k)) or seen[-1])
    out = tmp_path / "r.csv"
    assert main(["track", str(folder), "--out", str(out), *TRACK, "--no-held", "--max-frames", "3"]) == 0
    assert seen[-1].segment.held is None and len(rows(out)) == 3
    assert TrackSettings(held=False).config().segment.held is None
    assert TrackSettings().config().segment.held == HeldConfig() == original().segment.held


def test_a_synergy_model_built_elsewhere_is_used_by_track(folder, folder_csv, tmp_path, capsys):
    """``--synergy-model``: the PCA method tracks in the subspace of the model given. A model whose
    mean posture is the flat hand and whose 6 directions are the default's last (least varying)
    ones tracks differently from the default; a file that is no synergy model is one error line."""
    from handik.synergy.pca import SynergyModel

    default = SynergyModel.default()
    odd = SynergyModel(np.zeros(20), default.components_[::-1], default.explained_variance_[::-1],
                       default.total_variance_)  # fmt: skip
    odd.save(tmp_path / "odd.npz")
    runs = {}
    for name, extra in (("default", []), ("odd", ["--synergy-model", str(tmp_path / "odd.npz")])):
        out = tmp_path / f"{name}.csv"
        assert main(["track", str(folder), "--out", str(out), "--method", "pca", "--points", "64", *extra]) == 0
        runs[name] = rows(out)
    assert runs["default"] != runs["odd"]
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    bad = ["--synergy-model", str(tmp_path / "bad.npz")]
    assert main(["track", str(folder), "--out", str(tmp_path / "b.csv"), *bad]) == 2
    assert "bad.npz" in capsys.readouterr().err


def test_hand_model_writes_the_default_hand_to_track_with(folder, tmp_path):
    from handik.hand.model import HandModel

    assert main(["hand-model", "--out", str(tmp_path / "left.json"), "--left", "--scale", "0.9"]) == 0
    left = HandModel.load_json(tmp_path / "left.json")
    assert (left.handedness, left.scale) == ("left", 0.9)
    np.testing.assert_allclose(left.offsets, HandModel.default("left").offsets)
    assert main(["hand-model", "--out", str(tmp_path / "right.json")]) == 0
    out = tmp_path / "r.csv"
    assert main(["track", str(folder), "--out", str(out), *TRACK, "--hand-model", str(tmp_path / "right.json")]) == 0
    assert len(rows(out)) == FRAMES


def test_overlay_pictures_one_png_per_frame(folder, tmp_path):
    """``--overlay DIR``: a PNG per frame, the size of the depth image, with the fitted hand's
    outline drawn in green and the points in yellow; never inside the recording."""
    from PIL import Image

    from handik.run.overlays import OUTLINE, POINTS

    out = tmp_path / "overlays"
    assert main(["track", str(folder), "--out", str(tmp_path / "o.csv"), *TRACK, "--overlay", str(out)]) == 0
    pictures = sorted(out.iterdir())
    assert [p.name for p in pictures] == [f"{i:06d}.png" for i in range(FRAMES)]
    image = np.asarray(Image.open(pictures[0]))
    assert image.shape == (240, 320, 3)
    for colour in (OUTLINE, POINTS):
        assert np.all(image == colour, axis=-1).sum() > 20, colour
    assert main(["track", str(folder), "--out", str(tmp_path / "p.csv"), *TRACK, "--overlay", str(folder / "x")]) == 2


def gif_frames(path) -> np.ndarray:
    """Every frame of a GIF as RGB, (n, H, W, 3)."""
    from PIL import Image, ImageSequence

    return np.array([np.asarray(f.convert("RGB"), dtype=int) for f in ImageSequence.Iterator(Image.open(path))])


def test_video_gif_holds_the_overlay_pictures(folder, tmp_path):
    """``--video FILE.gif``: one GIF frame per tracked frame, the size of the depth image, each the
    ``--overlay`` picture of that frame (the drawing colours exact, the grey depth within one level
    of 255); without ``--overlay`` the same video."""
    from PIL import Image

    both, alone, pictures = tmp_path / "both.gif", tmp_path / "alone.gif", tmp_path / "overlays"
    args = ["track", str(folder), *TRACK]
    assert main([*args, "--out", str(tmp_path / "a.csv"), "--overlay", str(pictures), "--video", str(both)]) == 0
    assert main([*args, "--out", str(tmp_path / "b.csv"), "--video", str(alone)]) == 0
    gif = Image.open(both)
    assert gif.n_frames == FRAMES and gif.size == (320, 240) and gif.info["loop"] == 0
    frames = gif_frames(both)
    for i, frame in enumerate(frames):
        png = np.asarray(Image.open(pictures / f"{i:06d}.png"), dtype=int)
        assert np.abs(frame - png).max() <= 1, i
    np.testing.assert_array_equal(gif_frames(alone), frames)


class NoClaim:
    """Fails the test if an output is claimed (created): ``monkeypatch.setattr(outputs, "claim", NoClaim())``."""

    def __call__(self, *args, **kwargs):
        raise AssertionError("an output was claimed (created) before the command refused")


def test_video_mp4_without_the_extra_is_refused_before_any_output(folder, tmp_path, capsys, monkeypatch):
    """``--video x.mp4`` without imageio-ffmpeg: one line naming the ``video`` extra's install
    command (and that a GIF needs none), exit status 2, and no output created, not even for a
    moment (the claim that creates them is never reached)."""
    from handik import outputs
    from handik.extras import install_command

    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # as if it were not installed
    monkeypatch.setattr(outputs, "claim", NoClaim())
    out, video = tmp_path / "r.csv", tmp_path / "v.mp4"
    assert main(["track", str(folder), "--out", str(out), *TRACK, "--bvh", str(tmp_path / "m.bvh"),
                 "--video", str(video)]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert err.startswith("handik: error: --video v.mp4 needs imageio-ffmpeg: ") and "\n" not in err
    assert install_command("video") in err and ".gif" in err
    assert list(tmp_path.iterdir()) == []


def test_video_of_another_kind_is_refused(folder, tmp_path, capsys, monkeypatch):
    from handik import outputs

    monkeypatch.setattr(outputs, "claim", NoClaim())
    for name in ("v.avi", "v"):
        assert main(["track", str(folder), "--out", str(tmp_path / "r.csv"), "--video", str(tmp_path / name)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"handik: error: {tmp_path / name} (--video): a video is a .gif or an .mp4 file")
    assert list(tmp_path.iterdir()) == []


def test_viewer_without_rerun_is_refused_before_any_output(folder, tmp_path, capsys, monkeypatch):
    """--save-rrd without the viewer extra: refused before the BVH (or anything) is created (it
    once left a BVH with ``Frames: 0``)."""
    from handik import outputs
    from handik.extras import install_command

    monkeypatch.setitem(sys.modules, "rerun", None)
    monkeypatch.setattr(outputs, "claim", NoClaim())
    assert main(["track", str(folder), "--out", str(tmp_path / "r.csv"), "--bvh", str(tmp_path / "m.bvh"),
                 "--save-rrd", str(tmp_path / "r.rrd")]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert err.startswith("handik: error: the viewer needs the rerun SDK: ") and install_command("viewer") in err
    assert list(tmp_path.iterdir()) == []


def test_video_mp4(folder, tmp_path):
    """``--video FILE.mp4`` (the video extra): H.264 at the source's frame rate, one video frame per
    tracked frame, the 320x240 pictures scaled up twice (so that one-pixel lines keep their
    colour), the hand's outline still green."""
    ffmpeg = pytest.importorskip("imageio_ffmpeg", reason='the video extra is optional: pip install ".[video]"')
    from handik.run.overlays import OUTLINE

    video = tmp_path / "v.mp4"
    assert main(["track", str(folder), "--out", str(tmp_path / "r.csv"), *TRACK, "--video", str(video)]) == 0
    reader = ffmpeg.read_frames(str(video))
    meta = next(reader)
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(480, 640, 3) for f in reader]
    assert meta["size"] == (640, 480) and meta["fps"] == 30 and len(frames) == FRAMES
    green = np.all(np.abs(frames[0].astype(int) - OUTLINE) < 40, axis=-1)
    assert green.sum() > 80


def test_track_with_a_model_built_by_postures_build(folder, tmp_path):
    """``handik postures build`` on a small posture table, then ``handik track --synergy-model``
    that file: the PCA method's postures lie in the built model's 3-space (its mean plus its
    directions, to rounding), and not in the default model's."""
    from handik.io.pose_csv import read_theta_csv, write_pose_csv
    from handik.synergy.corpus import default_postures
    from handik.synergy.pca import SynergyModel

    table = default_postures(seed=7)[:300] * np.linspace(0.2, 1.0, 20)  # 300 postures, not the default's
    write_pose_csv(tmp_path / "postures.csv", np.hstack([np.zeros((300, 6)), table]))
    built = tmp_path / "m.npz"
    assert main(["postures", "build", str(tmp_path / "postures.csv"), "--components", "3", "--out", str(built)]) == 0
    runs = {}
    for name, extra in (("built", ["--synergy-model", str(built)]), ("default", [])):
        out = tmp_path / f"{name}.csv"
        assert main(["track", str(folder), "--out", str(out), "--method", "pca", "--components", "3",
                     "--points", "64", "--no-monitor", *extra]) == 0  # fmt: skip
        runs[name] = read_theta_csv(out)[1][:, 6:]
        assert runs[name].shape == (FRAMES, 20) and np.all(np.isfinite(runs[name]))

    def off_the_space(model, postures):
        centred = postures - model.mean_
        basis = model.components_[:3]
        return np.abs(centred - centred @ basis.T @ basis).max()

    model, default = SynergyModel.load(built), SynergyModel.default()
    assert off_the_space(model, runs["built"]) < 1e-6
    assert off_the_space(model, runs["default"]) > 1e-2 and off_the_space(default, runs["default"]) < 1e-6


def test_a_first_run_compiles_before_tracking_and_fps_is_warm(folder, tmp_path, capsys, monkeypatch):
    """Where the kernels need compiling, track says so and compiles them before the progress bar
    (out of its ETA and the fps); the fps printed and in the summary is over the frames after the
    first, with the frame count; the first frame's time is in the summary."""
    import handik.run.warmup as warmup

    monkeypatch.setattr(warmup, "kernels_need_compiling", lambda: True)
    monkeypatch.setattr(warmup, "warm_up", lambda *a, **k: 12.0)
    out, summary = tmp_path / "r.csv", tmp_path / "s.json"
    assert main(["track", str(folder), "--out", str(out), "--summary", str(summary), *TRACK]) == 0
    printed = capsys.readouterr()
    assert printed.err.startswith("compiling kernels, first run only") and "compiled the kernels in 12 s" in printed.err
    assert printed.out.startswith("tracking\n")  # the bar (its label alone where stdout is no terminal) after it
    info = json.loads(summary.read_text())
    assert f"tracked {FRAMES} frames of a right hand, {info['fps_warm']:.0f} fps warm (" in printed.out
    assert info["first_frame_ms"] > 0 and info["fps_warm"] > 0


def test_warm_fps_leaves_the_first_frame_out(folder, model):
    from handik.run.track import TrackingRun
    from handik.sensor.sources import open_source
    from handik.tracker import FrameResult, Status

    def result(ms):
        return FrameResult(np.zeros(26), Status.OK, timings_ms={"segment": ms / 2, "track": ms / 2})

    run = TrackingRun(open_source(folder), model, TrackerConfig(), [result(500.0)] + [result(5.0)] * 9)
    assert run.first_frame_ms == 500.0
    assert run.fps_warm == pytest.approx(200.0)
    run.tracking_seconds = 0.545
    summary = run.summary()
    assert summary["fps"] == pytest.approx(10 / 0.545) and summary["fps_warm"] == pytest.approx(200.0)
    assert np.isnan(TrackingRun(open_source(folder), model, TrackerConfig(), [result(5.0)]).fps_warm)


def test_the_frame_column_names_the_source_frame(folder, folder_csv, tmp_path):
    """A folder whose PNGs are 0, 20, 40, ... (as the shared SR305 folders): every output's
    ``frame`` is the file's number (the CSV, the keypoint CSV, the UDP messages, the overlay
    names, a skipped frame's report), the tracking the same as with 0..N; an unreadable frame
    keeps its number."""
    import shutil
    import socket

    renamed = tmp_path / "renamed"
    renamed.mkdir()
    for name in ("intrinsics.json", "ground_truth.csv"):
        shutil.copy(folder / name, renamed / name)
    for i in range(FRAMES):
        shutil.copy(folder / f"{i:06d}.png", renamed / f"{20 * i}.png")
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(5.0)
    out, kp, pictures = tmp_path / "r.csv", tmp_path / "k.csv", tmp_path / "overlays"
    assert main(["track", str(renamed), "--out", str(out), *TRACK, "--keypoints", str(kp), "--overlay", str(pictures),
                 "--stream", f"udp://127.0.0.1:{listener.getsockname()[1]}"]) == 0  # fmt: skip
    messages = [json.loads(listener.recv(65536)) for _ in range(FRAMES)]
    listener.close()
    numbers = [20 * i for i in range(FRAMES)]
    assert [int(row.split(",")[0]) for row in rows(out)] == numbers
    assert [row.split(",", 1)[1] for row in rows(out)] == [row.split(",", 1)[1] for row in rows(folder_csv)]
    assert [int(row.split(",")[0]) for row in rows(kp)] == numbers
    assert [m["frame"] for m in messages] == numbers
    assert sorted(p.name for p in pictures.iterdir()) == sorted(f"{n:06d}.png" for n in numbers)
    (renamed / "40.png").write_bytes(b"\x89PNG\r\n\x1a\n broken")
    summary = tmp_path / "s.json"
    assert main(["track", str(renamed), "--out", str(out), *TRACK, "--summary", str(summary)]) == 0
    assert [int(row.split(",")[0]) for row in rows(out)] == numbers
    assert [row.split(",")[27] for row in rows(out)][2] == "skipped"
    assert json.loads(summary.read_text())["skipped"][0]["frame"] == 40


@pytest.fixture(scope="module")
def left_folder(tmp_path_factory, model):
    """A left hand rendered by ``handik synth --left`` (8 frames of the single-finger scenario)."""
    from handik.io.pose_csv import write_pose_csv

    base = tmp_path_factory.mktemp("left")
    write_pose_csv(base / "poses.csv", scenario("single-finger", model).theta[:8])
    assert main(["synth", str(base / "poses.csv"), "--left", "--out", str(base / "rec"), "--seed", "1"]) == 0
    return base / "rec"


def test_hand_right_on_a_left_hand_is_never_ok_and_auto_tracks_it_left(left_folder, tmp_path, capsys):
    """A left hand (synth --left) tracked with --hand right: no frame ok, the summary and a note
    say that a left hand fits better; --hand auto (the default) tracks every frame as a left
    hand, most of them ok, the hand column and the summary say so; --hand auto needs the
    monitor."""
    import csv

    from handik.io.pose_csv import read_pose_csv

    out, summary = tmp_path / "right.csv", tmp_path / "right.json"
    assert main(["track", str(left_folder), "--out", str(out), "--summary", str(summary), "--hand", "right"]) == 0
    records = list(csv.DictReader(out.open()))
    assert [r["hand"] for r in records] == ["right"] * 8 and "ok" not in {r["status"] for r in records}
    info = json.loads(summary.read_text())
    assert info["hand"] == "right" and info["other_hand_fits_better"] == "left"
    assert "note: a left hand fits better than the right hand tracked" in capsys.readouterr().err
    out, summary = tmp_path / "auto.csv", tmp_path / "auto.json"
    assert main(["track", str(left_folder), "--out", str(out), "--summary", str(summary), "--hand", "auto"]) == 0
    records = list(csv.DictReader(out.open()))
    assert [r["hand"] for r in records] == ["left"] * 8
    assert sum(r["status"] == "ok" for r in records) >= 5, [r["status"] for r in records]
    info = json.loads(summary.read_text())
    assert info["hand"] == "left" and info["frames_by_hand"] == {"left": 8} and "other_hand_fits_better" not in info
    assert info["joint_error_deg"] < 10  # (against the left hand's own ground truth)
    assert "frames of a left hand" in capsys.readouterr().out
    np.testing.assert_array_equal(read_pose_csv(out).frames, np.arange(8))  # the readers take the new CSV
    assert main(["track", str(left_folder), "--out", str(tmp_path / "default.csv")]) == 0  # auto by default
    assert rows(tmp_path / "default.csv") == rows(out)
    assert main(["track", str(left_folder), "--out", str(tmp_path / "x.csv"), "--hand", "auto", "--no-monitor"]) == 2
    assert "--hand auto picks the hand by the fit monitor" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()


def test_every_output_says_what_each_part_of_the_hand_explains(folder, tmp_path):
    """The part columns of the CSV (shares 0-1 adding up to at most 1, visible 0-1, trusted 0/1),
    the keypoint CSV's visible/trusted flags (a trusted keypoint is visible) and the UDP
    message's ``parts``, frame for frame the same."""
    import csv
    import socket

    from handik.hand.layout import KEYPOINT_NAMES, PARTS
    from handik.io.results import FRAME_COLUMNS, KEYPOINT_COLUMNS

    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(5.0)
    out, kp = tmp_path / "r.csv", tmp_path / "k.csv"
    assert main(["track", str(folder), "--out", str(out), *TRACK, "--keypoints", str(kp),
                 "--stream", f"udp://127.0.0.1:{listener.getsockname()[1]}"]) == 0  # fmt: skip
    messages = [json.loads(listener.recv(65536)) for _ in range(FRAMES)]
    listener.close()
    assert out.read_text().splitlines()[0] == ",".join(FRAME_COLUMNS)
    assert kp.read_text().splitlines()[0] == ",".join(KEYPOINT_COLUMNS)
    for row, message in zip(csv.DictReader(out.open()), messages, strict=True):
        shares = np.array([float(row[f"{p}_points"]) for p in PARTS])
        visible = np.array([float(row[f"{p}_visible"]) for p in PARTS])
        assert np.all((shares >= 0) & (shares <= 1)) and shares.sum() <= 1.0 + 1e-9
        assert np.all((visible >= 0) & (visible <= 1)) and {row[f"{p}_trusted"] for p in PARTS} <= {"0", "1"}
        assert row["status"] != "ok" or visible.min() > 0.5  # the fast scenario's first frames: an open hand
        assert message["hand"] == row["hand"] == "right"
        for p in PARTS:
            assert f"{message['parts'][p]['points']:.3f}" == row[f"{p}_points"]  # (the CSV: 3 decimals)
            assert message["parts"][p]["trusted"] == (row[f"{p}_trusted"] == "1")
    for row, message in zip(csv.DictReader(kp.open()), messages, strict=True):
        visible = [row[f"{n}_visible"] == "1" for n in KEYPOINT_NAMES]
        trusted = [row[f"{n}_trusted"] == "1" for n in KEYPOINT_NAMES]
        assert all(v or not t for v, t in zip(visible, trusted, strict=True))
        assert message["keypoints_visible"] == visible and message["keypoints_trusted"] == trusted


def test_threads_give_the_same_rows_and_auto_uses_two_cores_where_there_are(folder, tmp_path, monkeypatch):
    """--threads 2 segments the next frame beside the tracking: the same CSV as one thread; auto
    (the default) takes 2 where the process has two cores and the source is live or has 60 frames
    or more, else 1 (the summary says which)."""
    import handik.tracker.pipeline as pipeline

    outputs = {}
    for threads in ("1", "2"):
        out, summary = tmp_path / f"t{threads}.csv", tmp_path / f"t{threads}.json"
        assert main(["track", str(folder), "--out", str(out), "--summary", str(summary), "--threads", threads,
                     *TRACK]) == 0  # fmt: skip
        outputs[threads] = rows(out)
        assert json.loads(summary.read_text())["threads"] == int(threads)
    assert outputs["1"] == outputs["2"]
    for cores, expected in ((1, 1), (2, 2), (8, 2)):
        monkeypatch.setattr(pipeline, "available_cores", lambda cores=cores: cores)
        assert pipeline.auto_threads() == pipeline.auto_threads(60) == expected
        assert pipeline.auto_threads(59) == 1
    summary = tmp_path / "auto.json"  # (the folder has 5 frames: one core)
    assert main(["track", str(folder), "--out", str(tmp_path / "auto.csv"), "--summary", str(summary), *TRACK]) == 0
    assert json.loads(summary.read_text())["threads"] == 1
