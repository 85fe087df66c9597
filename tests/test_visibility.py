"""Per part of the hand and per keypoint: what the camera saw of a fit, and whether it is trusted."""

import numpy as np
import pytest

from handik.geometry.rotations import matrix_to_rotvec
from handik.hand.layout import KEYPOINT_NAMES, PARTS
from handik.preprocess.segment import SegmentConfig, segment_hand
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import POSTURES, _view_rotation
from handik.tracker import Tracker, TrackerConfig
from handik.tracker.monitor import FitMonitor
from handik.tracker.visibility import KEYPOINT_PARTS, segment_parts, visibility

CAMERA = CameraIntrinsics.default()


def _pose(model, posture: str, view: str) -> np.ndarray:
    theta = model.zero_pose(0.45)
    theta[3:6] = matrix_to_rotvec(_view_rotation(model, view))
    theta[6:] = POSTURES[posture]
    return theta


def _seen(model, theta, fitted=None):
    """The visibility of ``fitted`` (default: the true ``theta``) in a noisy frame of ``theta``."""
    depth = SensorNoise().apply(render_hand(model, theta, CAMERA), CAMERA, np.random.default_rng(0))
    seg = segment_hand(depth, CAMERA, SegmentConfig())
    monitor = FitMonitor(CAMERA)
    fit = theta if fitted is None else fitted
    return visibility(monitor, model, fit, depth, seg.mask, seg.points, 0.015), monitor


def _part(name: str) -> int:
    return PARTS.index(name)


def test_a_fist_seen_from_the_pinky_side_hides_the_index(model):
    """A fist, the pinky side to the camera: the index finger, behind the others, is not visible
    and not trusted, nor are its keypoints; the pinky and the palm are seen and trusted."""
    seen, _ = _seen(model, _pose(model, "fist", "ulnar"))
    index, pinky, palm = _part("index"), _part("pinky"), _part("palm")
    assert seen.visible[index] < 0.05 and seen.points[index] < 0.01 and not seen.trusted[index]
    assert np.isnan(seen.confirmed[index])  # nothing of it seen: nothing to confirm
    assert seen.visible[pinky] > 0.7 and seen.points[pinky] > 0.05 and seen.trusted[pinky]
    assert seen.visible[palm] > 0.7 and seen.trusted[palm]
    kp = dict(zip(KEYPOINT_NAMES, seen.keypoints_visible, strict=True))
    assert not any(kp[f"index_{j}"] for j in ("mcp", "pip", "dip", "tip")) and kp["pinky_tip"] and kp["wrist"]
    assert not any(seen.keypoints_trusted[KEYPOINT_PARTS == index])


def test_every_part_of_the_open_hand_is_seen_and_shares_add_up_to_at_most_one(model):
    seen, _ = _seen(model, _pose(model, "flat", "front"))
    assert np.all(seen.visible > 0.75) and np.all(seen.trusted) and np.all(seen.keypoints_visible)
    assert np.all(seen.confirmed > 0.9) and np.all(seen.points > 0.04)
    for shares in (seen.points, seen.visible):
        assert np.all((shares >= 0) & (shares <= 1))
    assert seen.points.sum() <= 1.0
    assert np.array_equal(seen.keypoints_trusted, seen.keypoints_visible & seen.trusted[KEYPOINT_PARTS])


def test_a_fit_in_front_of_the_hand_is_not_trusted(model):
    """The true posture 4 cm towards the camera: every part is still visible in the fit, but the
    camera saw the hand's surface behind it (the monitor's free space), so none is trusted and
    the points are mostly left unexplained."""
    theta = _pose(model, "flat", "front")
    wrong = theta.copy()
    wrong[2] -= 0.04
    seen, _ = _seen(model, theta, wrong)
    assert np.all(seen.visible > 0.75) and not np.any(seen.trusted) and not np.any(seen.keypoints_trusted)
    assert np.all(seen.confirmed < 0.5) and seen.points.sum() < 0.2


def test_the_render_is_the_monitors(model):
    """Visibility renders into the monitor's grid as the monitor does: the same depth and nearest
    capsule per cell; the forearm stub is in no part."""
    theta = _pose(model, "point", "radial")
    _, monitor = _seen(model, theta)
    depth, segment = monitor._depth.copy(), monitor._segment.copy()
    np.testing.assert_array_equal(monitor.render(model, theta), depth)
    np.testing.assert_array_equal(monitor._segment, segment)
    parts = segment_parts(model.segment_names, tuple(int(j) for j in model.segment_joints), model.joint_names)
    assert [model.segment_names[s] for s in np.flatnonzero(parts < 0)] == ["forearm"]
    assert {PARTS[p] for p, name in zip(parts, model.segment_names, strict=True) if name.startswith("thumb")} == {
        "thumb"
    }


@pytest.mark.parametrize("hand, view", [("right", "ulnar"), ("left", "radial")])
def test_the_tracker_gives_every_fitted_frame_its_visibility(model, hand, view):
    """(The views are a right hand's: the same turn shows a left hand's other side.)"""
    from handik.hand.model import HandModel

    posed = HandModel.default(hand)
    theta = _pose(posed, "fist", view)  # the pinky side to the camera
    depth = SensorNoise().apply(render_hand(posed, theta, CAMERA), CAMERA, np.random.default_rng(0))
    tracker = Tracker(posed, CAMERA, config=TrackerConfig(), initial_theta=theta)
    result = next(tracker.track([depth, np.zeros_like(depth)]))
    assert result.visibility is not None and "visibility" in result.timings_ms
    assert result.visibility.visible[_part("index")] < 0.05 and result.visibility.trusted[_part("pinky")]
    off = Tracker(posed, CAMERA, config=TrackerConfig(visibility=False), initial_theta=theta)
    results = list(off.track([depth, np.zeros_like(depth)]))
    assert results[0].visibility is None and results[1].visibility is None
    assert next(tracker.track([np.zeros_like(depth)])).visibility is None  # no hand: none
