"""The rerun viewer: a saved recording reads back with rerun's own reader with the expected entities."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handik.hand.keypoints import keypoints
from handik.hand.kinematics import capsules
from handik.io.viewer import RerunViewer, ViewerUnavailableError, _quaternions_z_to
from handik.sensor.camera import CameraIntrinsics

EXPECTED_ENTITIES = {
    "/world",
    "/world/camera",
    "/world/camera/depth",
    "/world/points",
    "/world/hand",
    "/world/hand/capsules",
    "/world/hand/keypoints",
    "/world/hand/skeleton",
    "/constraint_error_mm",
    "/status",
    *(f"/joint_angles_deg/{finger}" for finger in ("thumb", "index", "middle", "ring", "pinky")),
}


def _record(path, model, thetas, rng):
    camera = CameraIntrinsics.default(160, 120)
    depths = []
    with RerunViewer(save_path=path, model=model) as viewer:
        for i, theta in enumerate(thetas):
            depth = rng.uniform(0.3, 0.6, size=(camera.height, camera.width))
            depth[0, :4] = [0.0, np.nan, np.inf, 70.0]  # no measurement, in every spelling
            depths.append(depth)
            points = rng.normal(size=(64, 3)) * 0.02 + [0.0, 0.0, 0.5]
            ok = np.all(np.isfinite(theta))
            viewer.log_frame(i, depth, camera, points, model, theta, status="ok" if ok else "no-hand",
                             timestamp_s=i / 30, constraint_error_mm=1.5 if ok else float("nan"))  # fmt: skip
    return depths


def _entities_and_rows(path):
    """``{entity path: {column: [(frame, value), ...]}}`` of the temporal data, read by rerun."""
    import rerun as rr

    if not hasattr(rr, "chunk") or not hasattr(rr.chunk, "RrdReader"):  # before the chunk API
        recording = rr.dataframe.load_recording(str(path))
        return {c.entity_path: {} for c in recording.schema().component_columns()}
    out: dict[str, dict[str, list]] = {}
    for chunk in rr.chunk.RrdReader(path).stream():
        columns = out.setdefault(chunk.entity_path, {})
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        frames = batch.column("frame").to_pylist()
        for name in batch.schema.names:
            if ":" in name:
                columns.setdefault(name, []).extend(zip(frames, batch.column(name).to_pylist(), strict=True))
    return out


def test_a_saved_recording_reads_back_with_the_expected_entities(model, tmp_path, random_thetas, rng):
    pytest.importorskip("rerun", reason='rerun-sdk is optional: pip install ".[viewer]"')
    thetas = random_thetas(3)
    thetas[1] = np.nan  # a frame without a hand
    path = tmp_path / "run.rrd"
    depths = _record(path, model, thetas, rng)
    data = _entities_and_rows(path)
    assert EXPECTED_ENTITIES <= set(data), EXPECTED_ENTITIES - set(data)
    if not data["/world/points"]:
        return  # an old rerun whose reader gave the entities only
    angles = dict(data["/joint_angles_deg/thumb"]["Scalars:scalars"])
    assert sorted(angles) == [0, 2]  # a gap where there was no hand
    for i in (0, 2):
        np.testing.assert_allclose(angles[i], np.degrees(thetas[i, 6:10]), atol=1e-9)
        kp = dict(data["/world/hand/keypoints"]["Points3D:positions"])[i]
        np.testing.assert_allclose(kp, keypoints(model, thetas[i]), atol=1e-6)  # stored as float32
    assert [f for f, _ in data["/world/hand"]["Clear:is_recursive"]] == [1]
    buffers = dict(data["/world/camera/depth"]["DepthImage:buffer"])
    assert sorted(buffers) == [0, 1, 2]
    mm = np.asarray(buffers[2], dtype=np.uint8).view(np.uint16).reshape(depths[2].shape)  # little-endian
    np.testing.assert_array_equal(mm[0, :4], 0)
    np.testing.assert_allclose(mm[1:] / 1000.0, depths[2][1:], atol=0.0005 + 1e-12)
    assert [len(p) for _, p in data["/world/points"]["Points3D:positions"]] == [64, 64, 64]


def test_capsule_orientations_point_along_the_capsules(model, random_thetas):
    starts, ends, _ = capsules(model, random_thetas(1)[0])
    axes = np.vstack([ends - starts, [[0.0, 0.0, -0.02], [0.0, 0.0, 0.03], [0.0, 0.0, 0.0]]])
    q = _quaternions_z_to(axes)  # rerun's order: x, y, z, w
    z = Rotation.from_quat(q).apply([0.0, 0.0, 1.0])
    n = np.linalg.norm(axes, axis=1, keepdims=True)
    np.testing.assert_allclose(z[:-1], axes[:-1] / n[:-1], atol=1e-12)
    np.testing.assert_allclose(z[-1], [0.0, 0.0, 1.0])  # a zero-length capsule keeps the identity


def test_missing_rerun_names_the_extra(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "rerun", None)  # makes `import rerun` raise ImportError
    from handik.extras import install_command

    with pytest.raises(ViewerUnavailableError) as info:
        RerunViewer(save_path=tmp_path / "run.rrd")
    assert isinstance(info.value, ValueError)  # so the CLI reports it as one line
    message = str(info.value)
    assert message.startswith(f"the viewer needs the rerun SDK: {install_command('viewer')} (") and "\n" not in message


def test_a_viewer_needs_somewhere_to_send_to(tmp_path):
    with pytest.raises(ValueError, match="spawn=True or a save_path"):
        RerunViewer()
    pytest.importorskip("rerun", reason='rerun-sdk is optional: pip install ".[viewer]"')
    with pytest.raises(ValueError, match="no such folder to save the rerun recording in"):
        RerunViewer(save_path=tmp_path / "missing" / "run.rrd")


def test_spawning_without_a_display_says_so(monkeypatch):
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    with pytest.raises(ValueError, match="needs a display"):
        RerunViewer(spawn=True)
