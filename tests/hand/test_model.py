import json

import numpy as np
import pytest

from handik.hand.kinematics import capsules, forward_kinematics
from handik.hand.layout import JOINT_NAMES, PARAM_NAMES
from handik.hand.model import MIRROR, HandModel


def test_default_model_structure(model):
    assert model.joint_names == JOINT_NAMES
    assert model.handedness == "right"
    assert model.n_segments == 21
    assert "forearm" in model.segment_names
    # every digit has three capsules on its three joints, the palm five on the wrist
    for finger in ("thumb", "index", "middle", "ring", "pinky"):
        assert sum(name.startswith(finger + "_") for name in model.segment_names) == 3
    assert sum(model.segment_joints == 0) == 6
    assert np.all(np.isinf(model.lower[:6])) and np.all(np.isinf(model.upper[:6]))
    assert np.all(model.lower[6:] < 0) and np.all(model.upper[6:] > 0)  # the flat hand is inside
    assert np.all(model.upper[6:] <= np.deg2rad(110))


def test_default_sizes_are_those_of_an_adult_hand(model):
    frames = forward_kinematics(model, np.zeros(26))
    _, ends, radii = capsules(model, np.zeros(26))
    tip = ends[model.segment_names.index("middle_dp")] + [radii[model.segment_names.index("middle_dp")], 0, 0]
    # wrist to middle fingertip is the hand length of Buchholz et al. (0.185 m here), within 1 cm
    assert tip[0] == pytest.approx(0.185, abs=0.01)
    # palm breadth across the knuckles: ANSUR II hand breadth is about 0.08 m
    knuckles = frames[[4, 7, 10, 13], :3, 3]
    breadth = knuckles[0, 1] - knuckles[3, 1] + radii[0] + radii[3]
    assert 0.075 < breadth < 0.09


def test_literal_index_knuckle_and_tip(model):
    frames = forward_kinematics(model, np.zeros(26))
    np.testing.assert_allclose(frames[4, :3, 3], [0.080, 0.024, 0.000], atol=1e-15)
    # the index fingertip lies along the 4 degree fan: knuckle + (P + M + D lengths) * direction
    length = 0.185 * (0.265 + 0.143 + 0.097)
    _, ends, radii = capsules(model, np.zeros(26))
    tip = ends[model.segment_names.index("index_dp")] + radii[model.segment_names.index("index_dp")] * np.array(
        [np.cos(np.deg2rad(4)), np.sin(np.deg2rad(4)), 0.0]
    )
    np.testing.assert_allclose(
        tip, [0.080 + length * np.cos(np.deg2rad(4)), 0.024 + length * np.sin(np.deg2rad(4)), 0], atol=1e-12
    )


def test_flexion_moves_fingertips_towards_the_palm(model):
    theta = np.zeros(26)
    flat = capsules(model, theta)[1]
    theta[PARAM_NAMES.index("index_pip_flex")] = 0.5
    theta[PARAM_NAMES.index("thumb_ip_flex")] = 0.5
    bent = capsules(model, theta)[1]
    index_dp = model.segment_names.index("index_dp")
    thumb_dp = model.segment_names.index("thumb_dp")
    assert bent[index_dp, 2] < flat[index_dp, 2] - 0.005  # palm faces -z in the hand frame
    assert bent[thumb_dp, 2] < flat[thumb_dp, 2]
    assert bent[thumb_dp, 1] < flat[thumb_dp, 1]  # the thumb sweeps across the palm


def test_positive_abduction_turns_towards_the_thumb(model):
    theta = np.zeros(26)
    theta[PARAM_NAMES.index("pinky_mcp_abd")] = 0.2
    tip = model.segment_names.index("pinky_dp")
    assert capsules(model, theta)[1][tip, 1] > capsules(model, np.zeros(26))[1][tip, 1]


def test_json_round_trip_is_exact(model, tmp_path):
    path = tmp_path / "hand.json"
    model.with_scale(1.07).mirrored().save_json(path)
    loaded = HandModel.load_json(path)
    original = model.with_scale(1.07).mirrored()
    assert loaded.handedness == "left" and loaded.scale == 1.07
    for name in ("offsets", "rest_rotations", "dof_axes", "segment_starts", "segment_ends", "segment_radii", "lower"):
        np.testing.assert_allclose(getattr(loaded, name), getattr(original, name), atol=1e-15, err_msg=name)
    assert loaded.segment_names == original.segment_names
    theta = np.random.default_rng(0).uniform(-0.3, 0.3, 26)
    np.testing.assert_allclose(forward_kinematics(loaded, theta), forward_kinematics(original, theta), atol=1e-14)


def test_json_errors_name_the_file_and_problem(model, tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match=r"bad\.json: cannot read hand model JSON"):
        HandModel.load_json(bad)
    data = model.to_dict()
    data["joints"] = data["joints"][:-1]
    bad.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"bad\.json: joints must be"):
        HandModel.load_json(bad)
    data = model.to_dict()
    data["segments"][0]["radius"] = -1.0
    bad.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="palm_index has radius -1 m; radii must be positive"):
        HandModel.load_json(bad)
    data = model.to_dict()
    data["limits_rad"]["index_pip"] = [0, 1]
    bad.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="unknown parameter 'index_pip'"):
        HandModel.load_json(bad)
    data = model.to_dict()
    del data["segments"]
    bad.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="malformed hand model"):
        HandModel.load_json(bad)


def test_left_hand_is_the_mirror_of_the_right(model, rng):
    left = HandModel.default("left")
    assert left.handedness == "left"
    theta = np.zeros(26)
    theta[6:] = rng.uniform(model.lower[6:], model.upper[6:])
    right_frames = forward_kinematics(model, theta)
    left_frames = forward_kinematics(left, theta)
    # with the hand frame at the camera origin, every joint is mirrored across x-z
    np.testing.assert_allclose(left_frames[:, :3, 3], right_frames[:, :3, 3] @ MIRROR, atol=1e-14)
    np.testing.assert_allclose(left_frames[:, :3, :3], MIRROR @ right_frames[:, :3, :3] @ MIRROR, atol=1e-14)
    assert np.allclose(np.linalg.det(left_frames[:, :3, :3]), 1.0)
    assert left.mirrored().handedness == "right"
    np.testing.assert_allclose(left.mirrored().dof_axes, model.dof_axes, atol=0)


def test_scale_multiplies_every_length(model, rng):
    theta = np.zeros(26)
    theta[6:] = rng.uniform(model.lower[6:], model.upper[6:])
    big = model.with_scale(1.15)
    s0, e0, r0 = capsules(model, theta)
    s1, e1, r1 = capsules(big, theta)
    np.testing.assert_allclose(s1, 1.15 * s0, atol=1e-15)
    np.testing.assert_allclose(e1, 1.15 * e0, atol=1e-15)
    np.testing.assert_allclose(r1, 1.15 * r0, atol=1e-15)
    with pytest.raises(ValueError, match=r"scale must be a number from 0\.5 to 2"):
        model.with_scale(0.0)
    with pytest.raises(ValueError, match="handedness must be"):
        HandModel.default("both")


def test_model_is_read_only(model):
    with pytest.raises(ValueError):
        model.offsets[0, 0] = 1.0


def test_zero_pose_faces_the_camera(model):
    theta = model.zero_pose(0.4)
    frames = forward_kinematics(model, theta)
    assert frames[0, 2, 3] == pytest.approx(0.4)
    assert frames[9, 1, 3] < frames[0, 1, 3] - 0.1  # middle fingertip joint above the wrist (image up)
    assert frames[0, 2, 2] == pytest.approx(1.0)  # back of the hand away from the camera
