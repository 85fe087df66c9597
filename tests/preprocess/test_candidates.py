"""Choosing the hand among the objects of real-like scenes (single frames of the named scenes)."""

import numpy as np
import pytest

from handik.evaluate.segmentation import score
from handik.hand.model import HandModel
from handik.preprocess.candidates import NO_FREE_END
from handik.preprocess.morphology import NUMBA, SCIPY
from handik.preprocess.segment import SegmentConfig, segment_hand
from handik.synthetic.render import render_hand
from handik.synthetic.scenes import HAND, render_scene, scene


@pytest.fixture(scope="module")
def hand_model():
    return HandModel.default()


def _frame(hand_model, name, i, seed=0):
    sc = scene(name, hand_model)
    theta = None if sc.theta is None else sc.theta[i]
    rng = np.random.default_rng(seed)
    return sc, render_scene(sc.camera, hand_model, theta, sc.objects(i, theta), rng, None, sc.specks, sc.flying)


@pytest.mark.parametrize(
    ("name", "i"),
    [
        ("scene-arm-bottom", 204),  # the arm nearer the camera than the hand (fingers pointing away)
        ("scene-arm-left", 60),
        ("scene-body", 40),  # the arm reaching back to the shoulder, the torso behind
        ("scene-specks", 30),  # specks and flying pixels nearer than the hand
        ("scene-partial", 90),  # fingers cut by the top border, the arm leaving through the bottom
        ("scene-table", 40),  # the thumb touching a table seen at a grazing angle
        ("scene-curled", 100),
        # a flat hand joined to the body by its arm (no plane through it is a table), and the
        # other arm's end on the border nearer the camera (no whole hand: chosen only alone)
        ("scene-other-arm", 51),
    ],
)
def test_the_hand_is_chosen_not_the_forearm_or_the_scene(hand_model, name, i):
    sc, frame = _frame(hand_model, name, i)
    result = segment_hand(frame.depth_m, sc.camera, SegmentConfig(n_points=256))
    s = score(result, frame, sc.camera)
    assert s.outcome == "hand", (s, result.reason)


@pytest.mark.parametrize(
    ("name", "i", "reason"),
    [
        ("no-hand-wall", 10, "too wide: a wall, a table or a body"),
        ("no-hand-ramp", 5, "too wide: a wall, a table or a body"),
        ("no-hand-torso", 0, NO_FREE_END),
        ("no-hand-empty", 0, "too small"),  # specks; the room is beyond the working volume
    ],
)
def test_walls_ramps_torsos_are_no_hand_with_a_reason(hand_model, name, i, reason):
    sc, frame = _frame(hand_model, name, i)
    result = segment_hand(frame.depth_m, sc.camera)
    assert (result.found, result.reason) == (False, reason)


def test_stray_pixels_near_the_camera_do_not_decide(model, hand_model):
    """Issue 15's first report: a few pixels at 20 cm set the old 'near' percentile and the band
    behind it cut the hand away. Here 40 pixels at 20 cm and a 3 x 3 fragment at 25 cm."""
    sc, frame = _frame(hand_model, "scene-body", 10)
    depth = frame.depth_m.copy()
    rng = np.random.default_rng(1)
    v, u = rng.integers(0, depth.shape[0], 40), rng.integers(0, depth.shape[1], 40)
    depth[v, u] = 0.2
    depth[10:13, 10:13] = 0.25
    frame.depth_m = depth
    result = segment_hand(depth, sc.camera)
    assert score(result, frame, sc.camera).outcome == "hand"


def test_a_fingertip_across_a_depth_gap_is_kept(model):
    """The index fingertip 5 cm nearer than the rest (a depth gap wider than the joining
    tolerance): a piece of its own, kept because it lies within reach of the palm."""
    from handik.sensor.camera import CameraIntrinsics

    camera = CameraIntrinsics.default()
    rendered = render_hand(model, model.zero_pose(0.45), camera)
    depth = rendered.depth_m.copy()
    tip = rendered.segment == model.segment_names.index("index_dp")
    depth[tip] -= 0.05
    plain = segment_hand(depth, camera, SegmentConfig(finger_reach_m=0.0))
    kept = segment_hand(depth, camera)
    assert plain.found and kept.found
    assert (plain.mask & tip).sum() < 0.2 * tip.sum()
    assert (kept.mask & tip).sum() > 0.8 * tip.sum()


@pytest.mark.parametrize(("name", "i"), [("scene-partial", 90), ("scene-table", 40), ("scene-arm-top", 150)])
def test_numba_and_scipy_choose_alike_in_scenes(hand_model, name, i):
    sc, frame = _frame(hand_model, name, i)
    a = segment_hand(frame.depth_m, sc.camera, morphology=NUMBA)
    b = segment_hand(frame.depth_m, sc.camera, morphology=SCIPY)
    assert a.reason == b.reason
    np.testing.assert_array_equal(a.mask, b.mask)
    np.testing.assert_array_equal(a.points, b.points)
    assert (frame.labels[a.mask] == HAND).mean() > 0.6


def test_a_held_ball_is_taken_for_the_hand_by_depth_and_left_out_by_colour(hand_model):
    """grasp-sphere frame 30 (the ball in the grip, palm to the camera): by depth alone the ball
    is in the mask and most of it (an object in the hand is one piece with it); with a colour
    image the skin test leaves it out and the hand is what is kept."""
    sc, frame = _frame(hand_model, "grasp-sphere", 30)
    config = SegmentConfig(n_points=256)
    assert score(segment_hand(frame.depth_m, sc.camera, config), frame, sc.camera).outcome == "other object"
    s = score(segment_hand(frame.depth_m, sc.camera, config, frame.colour()), frame, sc.camera)
    assert s.outcome == "hand", s
    assert s.other_share < 0.05
