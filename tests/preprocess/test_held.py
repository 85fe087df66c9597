"""An object held in the hand, found by the shape of its surface (depth alone) and left out."""

from dataclasses import replace

import numpy as np
import pytest

from handik.evaluate.segmentation import score
from handik.geometry.capsules import signed_distances
from handik.geometry.rotations import rotvec_to_matrix
from handik.hand.model import HandModel
from handik.preprocess.held import HeldConfig, Primitive, fit_held, seen_through
from handik.preprocess.segment import SegmentConfig, segment_hand
from handik.synthetic.scenes import (
    OTHER,
    arm,
    camera,
    held_cylinder,
    held_sphere,
    holding,
    penetration,
    render_scene,
    scene,
    shifted,
)


@pytest.fixture(scope="module")
def hand_model():
    return HandModel.default()


def _render(hand_model, name, i, hold, seed=0):
    """Frame ``i`` of scene ``name``'s motion and camera, the arm and the object ``hold(theta)``
    held (:func:`holding`: the hand closed on it, not through it) instead of its own."""
    sc = scene(name, hand_model)
    motion, objects = holding(hand_model, sc.theta, hold)
    theta = motion[i]
    rng = np.random.default_rng(seed)
    return sc, render_scene(sc.camera, hand_model, theta, arm(theta, 0.4).plus(objects(i, theta)), rng, None,
                            sc.specks, sc.flying)  # fmt: skip


# a 4.5 cm cylinder before the palm, seen from the front (the hand closed on it): its surface
# is fitted with a 7 cm radius, and the grip around that is refused (held-cylinder-4.5cm of
# benchmarks/segmentation.py --held-out: 82 %)
_WRONG_RADIUS = pytest.mark.xfail(strict=True, reason="the cylinder is fitted with a radius 1.5 times its own")


# held-out variants: objects of other sizes than the scenes' (a 3.5 cm cylinder, a 4 cm ball),
# in frames of the grasp motions, other noise seeds
@pytest.mark.parametrize(
    ("name", "i", "hold"),
    [
        ("scene-cylinder", 20, lambda t: held_cylinder(t, 0.03, 0.16)),  # palm to the camera
        pytest.param("scene-cylinder", 60, lambda t: held_cylinder(t, 0.045, 0.12), marks=_WRONG_RADIUS),
        ("grasp-cylinder", 52, lambda t: held_cylinder(t, 0.03, 0.14)),
        ("grasp-sphere", 30, lambda t: held_sphere(t, 0.05)),
        ("grasp-sphere", 130, lambda t: held_sphere(t, 0.033)),
    ],
)
def test_a_held_object_is_left_out_and_the_hand_kept(hand_model, name, i, hold):
    """The object touches the hand (one depth-continuous piece with it, and the larger part of
    the mask without the held-object test); with it the object is out of the mask, and what
    is kept is the hand: not the forearm (the cut where the hand grips the object), not a
    fragment (the wrist behind an object that hides the palm is taken in)."""
    sc, frame = _render(hand_model, name, i, hold, seed=3)
    config = SegmentConfig(n_points=256, held=HeldConfig())
    old = score(segment_hand(frame.depth_m, sc.camera, replace(config, held=None)), frame, sc.camera)
    assert old.other_share > 0.25, old  # (the object in the mask)
    s = score(segment_hand(frame.depth_m, sc.camera, config), frame, sc.camera)
    assert s.outcome == "hand", s
    assert s.other_share < 0.05, s


@pytest.mark.parametrize(("name", "i"), [("scene-arm-bottom", 204), ("scene-curled", 100), ("scene-table", 40),
                                         ("grasp-sphere", 80)])  # fmt: skip
def test_no_held_object_in_a_hand_alone_or_a_fist_seen_from_the_back(hand_model, name, i):
    """A forearm is a cylinder and the back of a fist nearly a sphere: neither is taken for a
    held object (the forearm goes on where the candidate was cut; the fist's back is ridged
    and its sphere reaches beyond it). grasp-sphere 80: the ball hidden behind the hand."""
    sc = scene(name, hand_model)
    theta = sc.theta[i]
    frame = render_scene(sc.camera, hand_model, theta, sc.objects(i, theta), np.random.default_rng(0), None,
                         sc.specks, sc.flying)  # fmt: skip
    with_held = segment_hand(frame.depth_m, sc.camera, SegmentConfig(n_points=256, held=HeldConfig()))
    without = segment_hand(frame.depth_m, sc.camera, SegmentConfig(n_points=256))
    assert score(with_held, frame, sc.camera).outcome == "hand"
    assert (with_held.mask & ~without.mask).sum() <= 0.02 * without.mask.sum()
    assert (without.mask & ~with_held.mask).sum() <= 0.05 * without.mask.sum()


def _handle_pixels(frame, cam, objects, radius):
    """(H, W) bool: the frame's pixels of other objects within 4 mm of the mug handle's
    capsules in ``objects`` (those of ``radius`` m: the scenes' other capsules are wider)."""
    k = np.isclose(objects.radii, radius)
    v, u = np.nonzero(frame.labels == OTHER)
    points = cam.backproject_pixels(u, v, frame.depth_m[v, u])
    out = np.zeros(frame.depth_m.shape, dtype=bool)
    out[v, u] = signed_distances(points, objects.starts[k], objects.ends[k], objects.radii[k]) < 0.004
    return out


@pytest.mark.parametrize(("name", "i"), [("grasp-mug", 0), ("grasp-mug", 42), ("grasp-mug", 60), ("grasp-mug", 136),
                                         ("grasp-mug", 156), ("scene-mug", 40), ("scene-mug", 120)])  # fmt: skip
def test_a_mug_handle_apart_from_the_hand_is_left_out(hand_model, name, i):
    """The scenes' mug handle lies within the grip's reach of the mug, apart from the hand in
    the image: in front of the mug with its surface all round it (grasp-mug 0, 156), or beside
    it with nothing between (grasp-mug 60, scene-mug 40 and 120, where the fingertip rule took
    it in). What is seen of a finger meets the hand, or the object that hides the rest of it,
    so the handle is left out (it was 254-707 of these frames' mask pixels) and the hand kept.
    In grasp-mug 42 and 136 it meets a finger lying on the mug in the image, 35-43 mm in front
    of it: a piece meets another only within ``HeldConfig.meet_m`` in depth too (474-519
    pixels of the handle were in the mask)."""
    sc = scene(name, hand_model)
    theta, objects = sc.theta[i], sc.objects(i, sc.theta[i])
    frame = render_scene(sc.camera, hand_model, theta, objects, np.random.default_rng(0), None, sc.specks, sc.flying)
    handle = _handle_pixels(frame, sc.camera, objects, 0.009)
    assert handle.sum() > 200
    s = segment_hand(frame.depth_m, sc.camera, SegmentConfig(n_points=256, held=HeldConfig()))
    assert s.held_object is not None
    assert (s.mask & handle).sum() == 0
    result = score(s, frame, sc.camera)
    assert result.outcome == "hand" and result.recall > 0.85, result


@pytest.mark.parametrize("i", [4, 12])
def test_a_mug_handle_towards_the_camera_is_left_out(hand_model, i):
    """A real mug's handle (attached by its struts) turned towards the camera, frames 4 and 12
    of the grasp turn of ``held-mug-handle``: a bar 3-5 cm in front of the mug, apart from the
    hand in the image but within ``meet_px`` of a finger lying on the mug. Pieces that meet in
    the image but lie more than ``HeldConfig.meet_m`` apart in depth are not one hand (1350
    and 1355 of the handle's pixels were in the mask)."""
    from handik.synthetic.scenes import _grasp_turn

    theta, objects = holding(hand_model, _grasp_turn(hand_model, 18),
                             lambda t: held_cylinder(t, 0.04, 0.1, mug=True, attached=True))  # fmt: skip
    cam, t = camera("d405-640"), theta[i]
    held = objects(i, t)
    frame = render_scene(cam, hand_model, t, arm(t, 0.4).plus(held), np.random.default_rng(1))
    handle = _handle_pixels(frame, cam, held, 0.007)
    assert handle.sum() > 1000
    s = segment_hand(frame.depth_m, cam, SegmentConfig(n_points=256, held=HeldConfig()))
    assert s.held_object is not None
    assert (s.mask & handle).sum() <= 0.05 * handle.sum()
    result = score(s, frame, cam)
    assert result.outcome == "hand" and result.recall > 0.85, result


@pytest.mark.xfail(strict=True, reason="a handle attached to the mug meets it level, as a finger lying on it does")
def test_a_mug_handle_attached_to_the_mug_is_left_out(hand_model):
    """A real mug's handle (``held_cylinder(..., attached=True)``: a loop on the mug's side,
    its struts in the wall), frame 40 of the grasp turn of benchmarks/segmentation.py's
    ``held-mug-handle``: beside the mug and apart from the hand in the image, but it meets the
    mug level with its surface where it is attached, as a finger lying on the mug or curling
    behind its rim does; 1407 of its 1720 pixels stay in the mask. (How far a piece reaches out
    from the object does not tell them apart either: fingers beyond a mug reach 24-36 mm off
    it, a tenth of their pixels, the handle 27-32 mm; docs/recovery.md.)"""
    from handik.synthetic.scenes import _grasp_turn

    theta, objects = holding(hand_model, _grasp_turn(hand_model, 18),
                             lambda t: held_cylinder(t, 0.04, 0.1, mug=True, attached=True))  # fmt: skip
    cam, t = camera("d405-640"), theta[40]
    held = objects(40, t)
    frame = render_scene(cam, hand_model, t, arm(t, 0.4).plus(held), np.random.default_rng(1))
    handle = _handle_pixels(frame, cam, held, 0.007)  # (its three capsules)
    assert handle.sum() > 1000
    s = segment_hand(frame.depth_m, cam, SegmentConfig(n_points=256, held=HeldConfig()))
    assert s.held_object is not None
    assert (s.mask & handle).sum() <= 0.05 * handle.sum()


def test_fingertips_beyond_a_held_cylinder_and_behind_it_stay(hand_model):
    """scene-cylinder 132: three fingertips seen beyond the cylinder, 6 cm behind it and apart
    from the hand in the image (the cylinder hides their fingers), 5-6 pixels from its pixels
    (the far sides of the depth jumps and the eroded rims between): they stay in the hand."""
    sc = scene("scene-cylinder", hand_model)
    theta = sc.theta[132]
    frame = render_scene(sc.camera, hand_model, theta, sc.objects(132, theta), np.random.default_rng(0), None,
                         sc.specks, sc.flying)  # fmt: skip
    s = segment_hand(frame.depth_m, sc.camera, SegmentConfig(n_points=256, held=HeldConfig()))
    assert s.held_object is not None
    result = score(s, frame, sc.camera)
    assert result.outcome == "hand" and result.recall > 0.9, result


def _depth_of(primitive: Primitive, cam) -> np.ndarray:
    """A depth image (H, W) m of the primitive alone (0 where its core is not seen)."""
    rays = cam.rays().reshape(-1, 3)
    from handik.preprocess.held import _front_depth

    z = _front_depth(primitive, rays, primitive.radius * 0.999)
    return np.where(np.isfinite(z), z, 0.0).reshape(cam.height, cam.width)


def test_the_solid_with_flat_ends_is_measured_exactly():
    """:meth:`Primitive.flat_distance`: a cylinder cut square at its ends (radius 3 cm, 10 cm
    long along z), literal distances inside (to the nearest face), beyond an end on the axis
    (the rounded solid would hold it) and beyond the rim (to the edge); a sphere as
    :meth:`Primitive.distance`."""
    z = np.array([0.0, 0.0, 1.0])
    cyl = Primitive("cylinder", np.array([0.0, 0.0, 0.05]), 0.03, z, np.zeros(3), np.array([0.0, 0.0, 0.1]))
    points = np.array([[0, 0, 0.05], [0.01, 0, 0.05], [0, 0, 0.005], [0, 0.05, 0.05], [0, 0, 0.12], [0.04, 0, 0.11],
                       [0, 0.03, 0.1]])  # fmt: skip
    np.testing.assert_allclose(cyl.flat_distance(points), [-0.03, -0.02, -0.005, 0.02, 0.02, np.sqrt(2e-4), 0.0],
                               atol=1e-12)  # fmt: skip
    assert cyl.distance(points[4:5])[0] < 0  # (inside the rounded end)
    ball = Primitive("sphere", np.array([0.0, 0.0, 0.5]), 0.04)
    q = np.array([[0.0, 0.0, 0.5], [0.1, 0.0, 0.5]])
    np.testing.assert_allclose(ball.flat_distance(q), [-0.04, 0.06])
    np.testing.assert_allclose(ball.flat_distance(q), ball.distance(q))


def test_the_capsule_the_hand_is_kept_out_of_lies_within_the_flat_ends():
    """:meth:`Primitive.capsule`: a 10 cm cylinder of radius 3 cm has its axis shortened 3 cm
    at each end; one 2 cm long of radius 4 cm is a ball at its middle; a sphere is itself."""
    z = np.array([0.0, 0.0, 1.0])
    long = Primitive("cylinder", np.array([0.0, 0.0, 0.05]), 0.03, z, np.zeros(3), np.array([0.0, 0.0, 0.1]))
    start, end, radius = long.capsule()
    np.testing.assert_allclose([start, end], [[0, 0, 0.03], [0, 0, 0.07]], atol=1e-12)
    assert radius == 0.03
    short = Primitive("cylinder", np.array([0.0, 0.0, 0.01]), 0.04, z, np.zeros(3), np.array([0.0, 0.0, 0.02]))
    start, end, radius = short.capsule()
    np.testing.assert_allclose([start, end], [[0, 0, 0.01], [0, 0, 0.01]], atol=1e-12)
    ball = Primitive("sphere", np.array([0.0, 0.0, 0.5]), 0.04)
    start, end, radius = ball.capsule()
    np.testing.assert_array_equal([start, end], [[0, 0, 0.5], [0, 0, 0.5]])
    assert radius == 0.04


def test_a_sphere_and_a_cylinder_are_fitted_with_their_radius():
    cam = camera("sr305-320")
    cfg = HeldConfig()
    rng = np.random.default_rng(1)
    ball = Primitive("sphere", np.array([0.0, 0.0, 0.45]), 0.045)
    axis = np.array([1.0, 0.2, 0.1]) / np.linalg.norm([1.0, 0.2, 0.1])
    centre = np.array([0.02, -0.01, 0.5])
    can = Primitive("cylinder", centre, 0.035, axis, centre - 0.06 * axis, centre + 0.06 * axis)
    for truth in (ball, can):
        depth = _depth_of(truth, cam)
        depth = np.where(depth > 0, depth + rng.normal(0, 0.0004, depth.shape), 0.0)
        mask = depth > 0
        found = fit_held(mask, depth, (0, 0), cam, cfg, depth)
        assert found, truth.kind
        assert found[0].kind == truth.kind
        assert found[0].radius == pytest.approx(truth.radius, abs=0.003)
        assert np.linalg.norm(found[0].centre - truth.centre) < 0.01
        if truth.kind == "cylinder":
            assert abs(found[0].axis @ axis) > 0.99


def test_no_primitive_in_a_plane_or_a_finger():
    cam = camera("sr305-320")
    cfg = HeldConfig()
    v, u = np.mgrid[0 : cam.height, 0 : cam.width]
    # a tilted plane patch (a palm, a wall: a large sphere explains it, its normals hardly turn)
    plane = 0.45 + 0.2 * (u - cam.cx) / cam.fx
    mask = (np.abs(u - cam.cx) < 40) & (np.abs(v - cam.cy) < 40)
    assert fit_held(mask, np.where(mask, plane, 0.0), (0, 0), cam, cfg, np.where(mask, plane, 0.0)) == []
    # a finger: a cylinder thinner than min_radius_m
    finger = Primitive("cylinder", np.array([0.0, 0.0, 0.4]), 0.009, np.array([1.0, 0, 0]),
                       np.array([-0.04, 0, 0.4]), np.array([0.04, 0, 0.4]))  # fmt: skip
    depth = _depth_of(finger, cam)
    assert all(p.radius >= cfg.min_radius_m for p in fit_held(depth > 0, depth, (0, 0), cam, cfg, depth))


def test_a_solid_hides_what_lies_behind_it():
    """seen_through: 0 for the sphere the image shows; where its middle shows the scene behind
    (a sphere larger than the surface it was fitted to), most of it."""
    cam = camera("sr305-320")
    cfg = HeldConfig()
    ball = Primitive("sphere", np.array([0.0, 0.0, 0.45]), 0.04)
    depth = _depth_of(ball, cam)
    assert seen_through(ball, depth, cam, cfg) == 0.0
    wall = np.where(depth > 0, depth, 0.9)  # (a wall behind it: still hidden where the ball is)
    assert seen_through(ball, wall, cam, cfg) == 0.0
    larger = Primitive("sphere", np.array([0.0, 0.0, 0.47]), 0.06)
    assert seen_through(larger, depth, cam, cfg) > 0.4


@pytest.mark.parametrize(
    ("name", "frame"),
    [
        ("sr305-open-hand", "90.png"),
        ("sr305-spread-fingers", "80.png"),
        ("sr305-spread-fingers", "200.png"),
        ("sr305-spread-fingers", "220.png"),
        ("sr305-spread-fingers", "100.png"),
    ],
)
def test_no_held_object_on_the_real_bare_hand(shared_data, name, frame):
    """Real SR305 frames of a bare hand where a cylinder fitted to the hand passes the surface
    gates (90.png: 4.6 cm across the palm, 4000 of 10800 pixels left out before the limb and
    hand tests): the palm with the fingers above it and the thumb and wrist beside is no
    object. 100.png: a 3 cm cylinder along the forearm, with the body beside its far end (a
    piece mostly beyond the grip's reach: no wrist behind an object), is the forearm."""
    from handik.sensor.recording import Recording

    rec = Recording(shared_data / "depth" / name)
    i = [f.name for f in rec.depth_files].index(frame)
    depth = rec.depth(i)
    a = segment_hand(depth, rec.camera, SegmentConfig(held=HeldConfig()))
    b = segment_hand(depth, rec.camera, SegmentConfig(held=None))
    assert a.held_pixels == 0
    assert (a.mask & b.mask).sum() >= 0.95 * b.mask.sum()


def _fat(model: HandModel, factor: float) -> HandModel:
    return replace(model, segment_radii=model.segment_radii * factor)


# bare hands thicker than the model, with a rounded palm (a capsule along its middle), forearms
# ending in mid-air: before the limb and hand tests a cylinder along the forearm into the palm
# was taken for a held object (cup-front: the palm cut, the fingers left in pieces; fists: only
# the fingers kept)
@pytest.mark.parametrize(
    ("cam_name", "factor", "which", "i", "arm_m", "pad_m"),
    [
        ("d405-640", 1.2, "front-grasp", 0, 0.12, 0.02),
        ("sr305-640", 1.4, "occlusion", 96, 0.08, 0.024),
        ("d405-640", 1.2, "front-grasp", 56, 0.12, 0.02),
    ],
)  # fmt: skip
def test_a_bare_fat_hand_is_not_cut(hand_model, cam_name, factor, which, i, arm_m, pad_m):
    from handik.hand.kinematics import capsules
    from handik.synthetic.scenarios import scenario
    from handik.synthetic.scenes import HAND, _grasp_motion, capsule_objects

    if which == "occlusion":
        theta = scenario("occlusion", hand_model, 25).theta[i]
    else:
        theta = _grasp_motion(hand_model, which.split("-")[0], 22)[i]
    fat = _fat(hand_model, factor)
    s, e, _ = capsules(fat, theta)
    k = fat.segment_names.index("palm_middle")
    objects = arm(theta, arm_m).plus(capsule_objects((s[k], e[k], pad_m), label=HAND))
    cam = camera(cam_name)
    frame = render_scene(cam, fat, theta, objects, np.random.default_rng(7))
    a = segment_hand(frame.depth_m, cam, SegmentConfig(held=HeldConfig()))
    b = segment_hand(frame.depth_m, cam, SegmentConfig())
    assert b.found
    assert (a.mask & b.mask).sum() >= 0.95 * b.mask.sum()
    assert (a.mask & ~b.mask).sum() <= 0.05 * b.mask.sum()


def test_a_forearm_ending_in_mid_air_is_no_ball(hand_model):
    """test_segment's hand in front of a body: the forearm's round end, in front of the body,
    was taken for a ball (the forearm cut then skipped); the hand is not at it (the arm is)."""
    from handik.hand.kinematics import capsules
    from handik.sensor.camera import CameraIntrinsics
    from handik.synthetic.render import SensorNoise, render_capsules, render_hand

    cam = CameraIntrinsics.default()
    theta = hand_model.zero_pose(0.45)
    hand = render_hand(hand_model, theta, cam)
    wrist = capsules(hand_model, theta)[0][hand_model.segment_names.index("forearm")]
    limb = render_capsules(cam, np.array([wrist]), np.array([wrist + [0.0, 0.22, 0.1]]), np.array([0.025]))
    depth = np.full((cam.height, cam.width), 0.75)
    for layer in (limb.depth_m, hand.depth_m):
        depth = np.where((layer > 0) & (layer < depth), layer, depth)
    depth = SensorNoise().apply(hand._replace(depth_m=depth), cam, np.random.default_rng(0))
    a = segment_hand(depth, cam, SegmentConfig(n_points=400, held=HeldConfig()))
    b = segment_hand(depth, cam, SegmentConfig(n_points=400))
    assert a.forearm_pixels > 0
    np.testing.assert_array_equal(a.mask, b.mask)


def test_not_looking_for_a_held_object_is_segmenting_without_the_test():
    """``look_for_held=False`` (the tracker's gate) segments as a configuration without
    ``held``; looking finds the cylinder of the scene, and says how many pixels it left out."""
    model = HandModel.default()
    sc = scene("scene-cylinder", model)
    frame = next(iter(sc.render(model, seed=0)))
    config = SegmentConfig(n_points=256)
    looked = segment_hand(frame.depth_m, sc.camera, config)
    skipped = segment_hand(frame.depth_m, sc.camera, config, look_for_held=False)
    without = segment_hand(frame.depth_m, sc.camera, replace(config, held=None))
    assert looked.held_pixels > 100 and skipped.held_pixels == 0
    assert np.array_equal(skipped.mask, without.mask) and np.array_equal(skipped.points, without.points)
    assert not np.array_equal(looked.mask, without.mask)


@pytest.mark.xfail(strict=True, reason="an object in front of a hand that does not hold it is taken for the hand")
def test_an_object_in_front_of_an_open_hand_is_not_the_hand(hand_model):
    """A cylinder 3 cm further out than a grip would hold it (27 mm clear of the hand, open in
    scene-cylinder's frame 4): the nearest candidate is the object, the hand's pieces behind
    and around it are apart; the mask should still be the hand's, not the object's."""
    sc = scene("scene-cylinder", hand_model)
    theta = sc.theta[4]
    away = -rotvec_to_matrix(theta[3:6])[:, 2] * 0.03  # (along the palm's normal)
    objects = arm(theta, 0.4).plus(shifted(held_cylinder(theta), away))
    assert penetration(hand_model, theta, objects) < -0.02
    frame = render_scene(sc.camera, hand_model, theta, objects, np.random.default_rng(0), None, 0, 0.0)
    s = score(segment_hand(frame.depth_m, sc.camera, SegmentConfig(n_points=256)), frame, sc.camera)
    assert s.outcome == "hand" and s.other_share < 0.05, s
