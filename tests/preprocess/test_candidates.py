"""Choosing the hand among the objects of real-like scenes (single frames of the named scenes)."""

from dataclasses import replace

import numpy as np
import pytest

from handik.evaluate.segmentation import score
from handik.hand.model import HandModel
from handik.preprocess.candidates import NO_FREE_END, _explained_by_primitive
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


def test_a_held_ball_is_left_out_by_depth_and_by_colour(hand_model):
    """grasp-sphere frame 30 (the ball in the grip, palm to the camera): without the held-object
    test the ball is in the mask and most of it (an object in the hand is one piece with it);
    with it (``SegmentConfig.held``, the default) the ball is found as a sphere and left out, and the hand is kept.
    The crease test (experimental, off) splits the ball off too, but what is left is then
    mostly forearm (the ball hides the palm); with a colour image the skin test alone leaves
    the ball out, and the hand is what is kept."""
    sc, frame = _frame(hand_model, "grasp-sphere", 30)
    old_config = SegmentConfig(n_points=256, held=None)
    old = score(segment_hand(frame.depth_m, sc.camera, old_config), frame, sc.camera)
    assert old.outcome == "other object"
    s = score(segment_hand(frame.depth_m, sc.camera, SegmentConfig(n_points=256)), frame, sc.camera)
    assert s.outcome == "hand", s
    assert s.other_share < 0.05, s
    s = score(segment_hand(frame.depth_m, sc.camera, replace(old_config, crease_m=0.002)), frame, sc.camera)
    assert s.other_share < 0.05, s
    s = score(segment_hand(frame.depth_m, sc.camera, old_config, frame.colour()), frame, sc.camera)
    assert s.outcome == "hand", s
    assert s.other_share < 0.05


@pytest.mark.parametrize(("name", "i"), [("grasp-cylinder", 48), ("grasp-cylinder", 56), ("grasp-cylinder", 112)])
def test_a_held_cylinder_is_left_out_by_depth_alone(hand_model, name, i):
    """A cylinder in the grip touches the hand: one depth-continuous piece with it, and without
    the held-object test the larger part of the mask. With it (the default; and with the crease
    test, experimental, off), it is dropped and the hand kept."""
    sc, frame = _frame(hand_model, name, i)
    old_config = SegmentConfig(n_points=256, held=None)
    old = score(segment_hand(frame.depth_m, sc.camera, old_config), frame, sc.camera)
    assert old.outcome == "other object"
    # (the held-object test leaves up to 5-10 % of the mask on the object: its rim beside the
    # fingers, within the rims the pieces' erosion takes back)
    for config, other in (
        (SegmentConfig(n_points=256), 0.1),
        (replace(old_config, crease_m=0.002), 0.05),
    ):
        s = score(segment_hand(frame.depth_m, sc.camera, config), frame, sc.camera)
        assert s.outcome == "hand", s
        assert s.other_share < other, s


def _cylinder_points(radius, rng, length=0.12, arc_deg=140.0, noise=0.0003):
    """Points (n, 3) on the camera-facing arc of a cylinder along x at 40 cm."""
    a = np.deg2rad(rng.uniform(-arc_deg / 2, arc_deg / 2, 600))
    x = rng.uniform(-length / 2, length / 2, 600)
    return np.stack([x, radius * np.sin(a), 0.4 - radius * np.cos(a) + rng.normal(0, noise, 600)], axis=1)


def test_a_primitive_explains_a_ball_or_a_cylinder_not_a_finger_or_a_flat_hand():
    rng = np.random.default_rng(0)
    cfg = SegmentConfig()
    assert _explained_by_primitive(_cylinder_points(0.035, rng), cfg)
    # (the axis is taken from the points' main directions: a cylinder seen about as wide as it
    # is long is missed, a known limit; this one is longer)
    assert _explained_by_primitive(_cylinder_points(0.05, rng, length=0.2), cfg)
    a, b = rng.uniform(0, np.pi / 2.5, 600), rng.uniform(0, 2 * np.pi, 600)
    ball = np.stack([0.04 * np.sin(a) * np.cos(b), 0.04 * np.sin(a) * np.sin(b), 0.4 - 0.04 * np.cos(a)], axis=1)
    assert _explained_by_primitive(ball, cfg)
    assert not _explained_by_primitive(_cylinder_points(0.009, rng), cfg)  # a finger: too thin
    flat = np.stack([rng.uniform(-0.05, 0.05, 600), rng.uniform(-0.04, 0.04, 600), np.full(600, 0.4)], axis=1)
    assert not _explained_by_primitive(flat, cfg)  # a plane: no radius
    # fingers side by side (four cylinders of 8 mm radius): no one surface
    fingers = np.concatenate([_cylinder_points(0.008, rng)[:150] + [0, 0.017 * k, 0] for k in range(4)])
    assert not _explained_by_primitive(fingers, cfg)
