"""BVH output: read back by an independent parser (the ``bvh`` package from PyPI), with the
Euler channels recomposed by scipy, it reproduces the tracked joint rotations and positions."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handik.geometry.rotations import matrix_to_rotvec
from handik.hand.keypoints import keypoints
from handik.hand.kinematics import forward_kinematics
from handik.hand.layout import JOINT_NAMES
from handik.hand.model import HandModel
from handik.io.bvh import JOINT_CHANNELS, ROOT_CHANNELS, YUP_FROM_CAMERA, BVHWriter, euler_zxy_deg
from handik.synergy.bvh import read_bvh

bvh = pytest.importorskip("bvh", reason="the independent BVH parser (pip install bvh) is in the test extra")

TIPS = {"thumb_ip": 4, "index_dip": 8, "middle_dip": 12, "ring_dip": 16, "pinky_dip": 20}  # keypoint index


def _parse(path):
    return bvh.Bvh(path.read_text())


def _local_rotations(parsed, frame: int) -> np.ndarray:
    """(16, 3, 3) rotations from the parsed Euler channels: BVH's Z-X-Y is scipy's intrinsic 'ZXY'."""
    out = np.empty((len(JOINT_NAMES), 3, 3))
    for j, name in enumerate(JOINT_NAMES):
        zxy = parsed.frame_joint_channels(frame, name, list(JOINT_CHANNELS))
        out[j] = Rotation.from_euler("ZXY", zxy, degrees=True).as_matrix()
    return out


def _bvh_forward(parsed, frame: int, cm_per_m: float = 100.0):
    """Joint and fingertip positions (m) by composing the parsed offsets and rotations."""
    local = _local_rotations(parsed, frame)
    names = parsed.get_joints_names()
    G, p = {}, {}
    for j, name in enumerate(names):
        parent = parsed.joint_parent(name)
        offset = np.array(parsed.joint_offset(name)) / cm_per_m
        if parent is None:
            p[name] = np.array(parsed.frame_joint_channels(frame, name, list(ROOT_CHANNELS[:3]))) / cm_per_m
            G[name] = local[j]
        else:
            p[name] = p[parent.name] + G[parent.name] @ offset
            G[name] = G[parent.name] @ local[j]
    tips = {}
    for joint_name in TIPS:
        (end_site,) = [c for c in parsed.get_joint(joint_name).children if c.value[:2] == ["End", "Site"]]
        tips[joint_name] = p[joint_name] + G[joint_name] @ (np.array(end_site["OFFSET"], dtype=float) / cm_per_m)
    return np.array([p[n] for n in JOINT_NAMES]), tips


def _gimbal_locked_theta(model: HandModel) -> np.ndarray:
    """A pose whose root rotation has Xrotation = 90 degrees exactly."""
    theta = model.zero_pose()
    theta[3:6] = matrix_to_rotvec(Rotation.from_euler("ZXY", [30.0, 90.0, 20.0], degrees=True).as_matrix())
    theta[6:] = np.radians(np.linspace(-10.0, 60.0, 20))
    return theta


@pytest.mark.parametrize("handedness", ["right", "left"])
def test_bvh_reproduces_the_tracked_joint_rotations(tmp_path, random_thetas, handedness):
    model = HandModel.default(handedness, scale=1.07)
    thetas = np.vstack([random_thetas(4), _gimbal_locked_theta(model)])
    path = tmp_path / "motion.bvh"
    with BVHWriter(path, model, frame_time_s=1 / 30) as writer:
        for theta in thetas:
            writer.write(theta)
    parsed = _parse(path)
    assert parsed.get_joints_names() == list(JOINT_NAMES)
    assert parsed.nframes == len(thetas) == len(parsed.frames)
    assert parsed.frame_time == pytest.approx(1 / 30, rel=1e-8)
    assert parsed.joint_channels("wrist") == list(ROOT_CHANNELS)
    offsets = np.array([parsed.joint_offset(n) for n in JOINT_NAMES[1:]])
    np.testing.assert_allclose(offsets / 100.0, model.arrays.offsets[1:], atol=1e-8)  # centimetres

    frames = forward_kinematics(model, thetas)
    R = frames[..., :3, :3]
    expected_local = np.swapaxes(R[:, model.parents[1:]], -1, -2) @ R[:, 1:]  # parent_from_joint
    worst = 0.0
    for i, theta in enumerate(thetas):
        local = _local_rotations(parsed, i)
        worst = max(worst, np.abs(local[0] - R[i, 0]).max(), np.abs(local[1:] - expected_local[i]).max())
        root = np.array(parsed.frame_joint_channels(i, "wrist", list(ROOT_CHANNELS[:3])))
        np.testing.assert_allclose(root / 100.0, theta[0:3], atol=1e-8)
        positions, tips = _bvh_forward(parsed, i)
        np.testing.assert_allclose(positions, frames[i, :, :3, 3], atol=1e-7)
        kp = keypoints(model, theta)
        for joint_name, k in TIPS.items():
            np.testing.assert_allclose(tips[joint_name], kp[k], atol=1e-7)
    assert worst < 1e-6, worst


def test_bvh_posture_round_trips_through_our_bvh_importer(model, tmp_path, random_thetas):
    """With the flat hand as frame 0, handik's own BVH importer recovers the 20 posture angles."""
    thetas = np.vstack([model.zero_pose(), random_thetas(3)])
    with BVHWriter(tmp_path / "m.bvh", model, frame_time_s=0.04) as writer:
        for theta in thetas:
            writer.write(theta)
    postures = read_bvh(tmp_path / "m.bvh", rest_frame=0)
    np.testing.assert_allclose(postures.postures, thetas[:, 6:], atol=1e-6)


def test_frames_without_a_hand_repeat_the_last_pose(model, tmp_path, random_thetas):
    theta = random_thetas(1)[0]
    no_hand = np.full(26, np.nan)
    path = tmp_path / "m.bvh"
    with BVHWriter(path, model, frame_time_s=1 / 30) as writer:
        for t in (no_hand, theta, no_hand, theta):
            writer.write(t)
    rows = [np.array(r, dtype=float) for r in _parse(path).frames]
    with BVHWriter(tmp_path / "rest.bvh", model, frame_time_s=1 / 30) as writer:
        writer.write(model.zero_pose())
        writer.write(theta)
    rest_row, theta_row = (np.array(r, dtype=float) for r in _parse(tmp_path / "rest.bvh").frames)
    np.testing.assert_array_equal(rows[0], rest_row)  # before any hand: the zero pose
    for row in rows[1:]:
        np.testing.assert_array_equal(row, theta_row)


def test_a_killed_run_leaves_a_valid_file_of_every_finished_frame(model, tmp_path, random_thetas):
    path = tmp_path / "m.bvh"
    writer = BVHWriter(path, model, frame_time_s=1 / 30)
    try:
        assert _parse(path).nframes == 0
        for n, theta in enumerate(random_thetas(3), start=1):
            writer.write(theta)
            parsed = _parse(path)  # read while the writer still holds the file open
            assert parsed.nframes == n == len(parsed.frames)
        read_bvh(path)  # handik's strict reader accepts it too (frame count matches the rows)
    finally:
        writer.close()


def test_units_and_y_up(model, tmp_path, random_thetas):
    theta = random_thetas(1)[0]
    with BVHWriter(tmp_path / "m.bvh", model, frame_time_s=0.5, length_unit="m", y_up=True) as writer:
        writer.write(theta)
    parsed = _parse(tmp_path / "m.bvh")
    np.testing.assert_allclose(parsed.joint_offset("index_mcp"), model.arrays.offsets[4], atol=1e-6)
    root = np.array(parsed.frame_joint_channels(0, "wrist", list(ROOT_CHANNELS[:3])))
    np.testing.assert_allclose(root, YUP_FROM_CAMERA @ theta[0:3], atol=1e-6)
    camera_from_hand = forward_kinematics(model, theta)[0, :3, :3]
    np.testing.assert_allclose(_local_rotations(parsed, 0)[0], YUP_FROM_CAMERA @ camera_from_hand, atol=1e-6)
    positions, _ = _bvh_forward(parsed, 0, cm_per_m=1.0)
    np.testing.assert_allclose(positions, forward_kinematics(model, theta)[:, :3, 3] @ YUP_FROM_CAMERA, atol=1e-6)


def test_euler_decomposition_recomposes_every_rotation_including_gimbal_lock(rng):
    n = 200
    near_lock = np.concatenate([90.0 - 10.0 ** rng.uniform(-12, 0, n), -90.0 + 10.0 ** rng.uniform(-12, 0, n)])
    zxy = np.vstack([
        rng.uniform([-180, -90, -180], [180, 90, 180], size=(n, 3)),
        np.column_stack([rng.uniform(-180, 180, 2 * n), near_lock, rng.uniform(-180, 180, 2 * n)]),
        [[30.0, 90.0, 20.0], [-50.0, -90.0, 70.0], [0.0, 0.0, 0.0], [180.0, 0.0, 180.0]],
    ])  # fmt: skip
    R = Rotation.from_euler("ZXY", zxy, degrees=True).as_matrix()
    back = Rotation.from_euler("ZXY", euler_zxy_deg(R), degrees=True).as_matrix()
    assert np.abs(back - R).max() < 1e-12


def test_bad_arguments_are_named(model, tmp_path):
    with pytest.raises(ValueError, match="frame time"):
        BVHWriter(tmp_path / "m.bvh", model, frame_time_s=0.0)
    with pytest.raises(ValueError, match="length unit"):
        BVHWriter(tmp_path / "m.bvh", model, frame_time_s=0.1, length_unit="inch")
    with BVHWriter(tmp_path / "m.bvh", model, frame_time_s=0.1) as writer, pytest.raises(ValueError, match="shape"):
        writer.write(np.zeros(20))
