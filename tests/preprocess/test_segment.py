import numpy as np
import pytest

from handik.hand.kinematics import capsules
from handik.preprocess.morphology import NUMBA, SCIPY
from handik.preprocess.segment import (
    SegmentConfig,
    _touching,
    estimate_normals,
    estimate_normals_reference,
    segment_hand,
    skin_mask,
)
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.recording import Recording
from handik.synthetic.render import SensorNoise, render_capsules, render_hand


@pytest.fixture
def camera():
    return CameraIntrinsics.default()


def hand_in_front_of_a_body(model, camera, rng):
    """A rendered hand at 0.45 m with a wall-like torso at 0.75 m behind it and an arm to it."""
    theta = model.zero_pose(0.45)
    hand = render_hand(model, theta, camera)
    starts, _, _ = capsules(model, theta)
    # a long forearm from the wrist, down in the image and back towards the body
    wrist = starts[model.segment_names.index("forearm")]
    arm = render_capsules(camera, np.array([wrist]), np.array([wrist + [0.0, 0.22, 0.1]]), np.array([0.025]))
    depth = np.full((camera.height, camera.width), 0.75)
    for layer in (arm.depth_m, hand.depth_m):
        depth = np.where((layer > 0) & (layer < depth), layer, depth)
    return SensorNoise().apply(hand._replace(depth_m=depth), camera, rng), theta, hand


def test_keeps_the_hand_and_drops_body_and_forearm(model, camera):
    rng = np.random.default_rng(0)
    depth, _, hand = hand_in_front_of_a_body(model, camera, rng)
    result = segment_hand(depth, camera, SegmentConfig(n_points=400))
    assert result.found
    assert len(result.points) == 400
    assert result.forearm_pixels > 0
    # nothing of the body, and most of the rendered hand (palm, fingers) is kept
    assert np.all(depth[result.mask] < 0.6)
    on_hand = (depth > 0) & (hand.depth_m > 0) & (hand.segment != model.segment_names.index("forearm"))
    assert (result.mask & on_hand).sum() > 0.85 * on_hand.sum()
    span = np.max(np.linalg.norm(result.points[:, None] - result.points[None], axis=-1))
    assert span < 0.25
    # normals face the camera
    facing = np.einsum("ki,ki->k", result.normals, result.points) < 0
    assert facing[np.linalg.norm(result.normals, axis=1) > 0].all()


def test_subsampling_is_seeded_and_uniform(model, camera):
    depth, _, _ = hand_in_front_of_a_body(model, camera, np.random.default_rng(1))
    a = segment_hand(depth, camera, SegmentConfig(n_points=300, seed=5))
    b = segment_hand(depth, camera, SegmentConfig(n_points=300, seed=5))
    np.testing.assert_array_equal(a.points, b.points)
    c = segment_hand(depth, camera, SegmentConfig(n_points=10**6))
    assert len(c.points) == c.mask.sum()


@pytest.mark.parametrize(
    ("scene", "reason"),
    [("nothing", "empty"), ("far", "too far"), ("speck", "too small")],
)
def test_no_hand_reasons(camera, scene, reason):
    depth = np.zeros((camera.height, camera.width))
    if scene == "far":
        depth[100:140, 100:140] = 1.3
    if scene == "speck":
        depth[100:103, 100:103] = 0.5
    result = segment_hand(depth, camera)
    assert (result.found, result.reason) == (False, reason)
    assert len(result.points) == 0


def test_skin_mask_literal_colours():
    rgb = np.array([[[224, 172, 105], [40, 90, 200], [255, 255, 255], [198, 134, 66]]], dtype=np.uint8)
    np.testing.assert_array_equal(skin_mask(rgb)[0], [True, False, False, True])


def test_skin_mask_is_used_with_colour(model, camera):
    depth, _, _ = hand_in_front_of_a_body(model, camera, np.random.default_rng(2))
    rgb = np.zeros((camera.height, camera.width, 3), dtype=np.uint8)
    assert segment_hand(depth, camera, colour=rgb).reason == "too small"
    rgb[:] = (224, 172, 105)
    assert segment_hand(depth, camera, colour=rgb).found


def test_normals_of_a_plane(camera):
    depth = np.full((camera.height, camera.width), 0.5)
    rows, cols = np.array([100, 120]), np.array([100, 200])
    np.testing.assert_allclose(estimate_normals(depth, camera, rows, cols), [[0, 0, -1], [0, 0, -1]], atol=1e-12)


def test_compiled_normals_equal_the_numpy_specification(model, camera):
    """On a noisy hand before a body (depth jumps, dropouts), every pixel of the image and of a
    crop at an origin, the border's pixels too: the compiled normals equal the NumPy ones."""
    depth, _, _ = hand_in_front_of_a_body(model, camera, np.random.default_rng(4))
    depth[::7, ::5] = 0.0  # (dropouts: normals beside them are zero)
    for crop, origin in ((np.s_[:, :], (0, 0)), (np.s_[40:200, 60:300], (40, 60))):
        d = depth[crop]
        r, c = np.nonzero(d >= 0)
        fast = estimate_normals(d, camera, r, c, origin=origin)
        np.testing.assert_allclose(fast, estimate_normals_reference(d, camera, r, c, origin=origin), rtol=0, atol=1e-12)
        assert 0.01 < np.mean(np.any(fast != 0, axis=1)) < 0.99  # (both kinds of pixel are there)


def test_real_frames_keep_the_hand_and_drop_the_body(shared_data):
    """Body and face are behind the hand: the kept points span less than 25 cm in every frame."""
    for name in ("sr305-open-hand", "sr305-spread-fingers"):
        rec = Recording(shared_data / "depth" / name)
        for i in range(len(rec)):
            depth = rec.depth(i)
            result = segment_hand(depth, rec.camera)
            assert result.found, (name, i, result.reason)
            P = result.points
            span = np.max(np.linalg.norm(P[:, None] - P[None], axis=-1))
            assert span < 0.25, (name, rec.depth_files[i].name, span)


def _same_segmentation(a, b):
    assert a.reason == b.reason
    np.testing.assert_array_equal(a.mask, b.mask)
    np.testing.assert_array_equal(a.pixels, b.pixels)
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.normals, b.normals)
    assert a.palm_centre_px == b.palm_centre_px and a.forearm_pixels == b.forearm_pixels


def test_numba_morphology_equals_scipy_on_rendered_frames(model, camera):
    """The numba kernels on the band's window give SciPy's result on the whole image pixel for
    pixel (a hand with a body and an arm behind it, and the benchmark's views)."""
    from handik.synthetic.scenarios import scenario

    rng = np.random.default_rng(2)
    frames = [hand_in_front_of_a_body(model, camera, rng)[0]]
    for pose in scenario("benchmark", model).theta[::150]:
        frames.append(SensorNoise().apply(render_hand(model, pose, camera), camera, rng))
    for depth in frames:
        for config in (SegmentConfig(n_points=300), SegmentConfig(n_points=100, remove_forearm=False)):
            fast = segment_hand(depth, camera, config)
            reference = segment_hand(depth, camera, config, morphology=SCIPY)
            _same_segmentation(fast, reference)


def test_numba_morphology_equals_scipy_on_real_frames(shared_data):
    for folder in sorted((shared_data / "depth").iterdir()):
        if not (folder / "intrinsics.json").exists():
            continue
        recording = Recording(folder)
        for i in range(0, len(recording), 3):
            depth, colour = recording.depth(i), recording.colour(i)
            fast = segment_hand(depth, recording.camera, SegmentConfig(), colour, morphology=NUMBA)
            reference = segment_hand(depth, recording.camera, SegmentConfig(), colour, morphology=SCIPY)
            _same_segmentation(fast, reference)


def test_normals_can_be_skipped(model, camera):
    depth = render_hand(model, model.zero_pose(0.45), camera).depth_m
    with_normals = segment_hand(depth, camera, SegmentConfig(n_points=200))
    without = segment_hand(depth, camera, SegmentConfig(n_points=200, normals=False))
    np.testing.assert_array_equal(with_normals.points, without.points)
    assert np.abs(with_normals.normals).sum() > 0 and not without.normals.any()


def test_a_mask_restricts_the_segmentation(model, camera, tmp_path):
    from PIL import Image

    from handik.sensor.recording import write_recording

    rng = np.random.default_rng(4)
    depth, _, hand = hand_in_front_of_a_body(model, camera, rng)
    plain = segment_hand(depth, camera, SegmentConfig(n_points=200))
    assert plain.found
    everything = np.ones(depth.shape, dtype=bool)
    _same_segmentation(segment_hand(depth, camera, SegmentConfig(n_points=200), mask=everything), plain)
    nothing_there = np.zeros(depth.shape, dtype=bool)
    nothing_there[:10, :10] = True
    assert segment_hand(depth, camera, SegmentConfig(n_points=200), mask=nothing_there).reason == "empty"
    only_hand = segment_hand(depth, camera, SegmentConfig(n_points=200), mask=hand.depth_m > 0)
    assert only_hand.found and not (only_hand.mask & ~(hand.depth_m > 0)).any()
    with pytest.raises(ValueError, match="mask has shape"):
        segment_hand(depth, camera, mask=np.ones((3, 3), dtype=bool))
    # a recording folder's mask/ is read as non-zero = hand, and checked
    files = write_recording(tmp_path / "rec", camera, [depth, depth])
    (tmp_path / "rec" / "mask").mkdir()
    Image.fromarray(((hand.depth_m > 0) * 255).astype(np.uint8)).save(tmp_path / "rec" / "mask" / files[0].name)
    Image.fromarray(np.zeros((5, 5), dtype=np.uint8)).save(tmp_path / "rec" / "mask" / files[1].name)
    recording = Recording(tmp_path / "rec")
    np.testing.assert_array_equal(recording.mask(0), hand.depth_m > 0)
    with pytest.raises(ValueError, match="mask is 5x5"):
        recording.mask(1)


def test_a_wide_image_segmented_at_the_working_width_finds_the_same_hand(model):
    """640x480 segmented on every 2nd pixel (working_width 320): the hand found, the mask in
    full-image pixels close to the full-resolution one, and every target point a measured pixel
    of the full image (its pixel's back-projection)."""
    from handik.bench.track import benchmark_frames

    camera = CameraIntrinsics.default(640, 480)
    _, frames = benchmark_frames(camera, 3, model)
    for depth in frames:
        full = segment_hand(depth, camera, SegmentConfig(n_points=256))
        small = segment_hand(depth, camera, SegmentConfig(n_points=256, working_width=320))
        assert full.found and small.found and small.mask.shape == depth.shape
        iou = (full.mask & small.mask).sum() / (full.mask | small.mask).sum()
        assert iou > 0.9, iou
        v, u = small.pixels[:, 0], small.pixels[:, 1]
        assert np.all(small.mask[v, u]) and np.all(v % 2 == 0) and np.all(u % 2 == 0)
        np.testing.assert_allclose(small.points, camera.backproject_pixels(u, v, depth[v, u]), atol=1e-12)
        assert small.depth_m is not None and small.depth_m.shape == depth.shape


def test_a_palm_seen_edge_on_is_not_cut_off_as_the_forearm(model, camera):
    """Benchmark frame 518, rendered without noise: the palm edge on, nearer the camera than the
    model's forearm stub, which is wider in the image. The widest place is the stub; the hand,
    the larger piece and the nearer, is kept (it was cut off as the forearm: 0 % of it kept)."""
    from handik.synthetic.scenarios import scenario

    theta = scenario("benchmark", model).theta[518]
    frame = render_hand(model, theta, camera)
    hand = (frame.segment >= 0) & (frame.segment != model.segment_names.index("forearm"))
    result = segment_hand(frame.depth_m, camera, SegmentConfig(n_points=256))
    assert (result.mask & hand).sum() > 0.9 * hand.sum()
    assert result.forearm_pixels > 0


@pytest.mark.parametrize("frame", [496, 504, 514])
def test_where_the_hand_was_decides_which_end_is_the_palm(model, camera, frame):
    """Benchmark frames whose palm, seen edge on, is narrower than the model's forearm stub and
    at its depth (the nearer-piece rule cannot tell): alone, the stub is taken for the palm and
    the hand cut off (at most 5 % of it kept); given where the palm and wrist were two frames
    before (the tracker's hint), the palm is found there and the hand kept."""
    from handik.hand.keypoints import hand_hint
    from handik.synthetic.scenarios import scenario

    poses = scenario("benchmark", model).theta
    rendered = render_hand(model, poses[frame], camera)
    depth = SensorNoise().apply(rendered, camera, np.random.default_rng(0))
    hand = (rendered.segment >= 0) & (rendered.segment != model.segment_names.index("forearm")) & (depth > 0)
    config = SegmentConfig(n_points=256)
    alone = segment_hand(depth, camera, config).mask
    hinted = segment_hand(depth, camera, config, hand_hint_m=hand_hint(model, poses[frame - 2])).mask
    assert (alone & hand).sum() <= 0.05 * hand.sum()
    assert (hinted & hand).sum() >= 0.85 * hand.sum()
    assert (hinted & ~hand).sum() <= 0.1 * hand.sum()  # (the stub cut: a little forearm is kept on purpose)
    # a hint the frame does not reach, or switched off, changes nothing
    far = hand_hint(model, poses[frame - 2]) + [0.5, 0.0, 0.0]
    assert np.array_equal(segment_hand(depth, camera, config, hand_hint_m=far).mask, alone)
    off = SegmentConfig(n_points=256, palm_hint_radius_m=0.0)
    assert np.array_equal(segment_hand(depth, camera, off, hand_hint_m=hand_hint(model, poses[frame - 2])).mask, alone)


@pytest.mark.parametrize("seed", range(3))
def test_touching_equals_its_numpy_specification(seed):
    """:func:`_touching` (a compiled kernel) against its definition by shifted images: the
    pixels of a mask with a pixel of the other mask within ``radius`` in both directions whose
    depth is within ``within_m``; random masks and depths, the image border included."""
    rng = np.random.default_rng(seed)
    mask, other = rng.random((40, 50)) < 0.3, rng.random((40, 50)) < 0.1
    depth = rng.uniform(0.3, 0.5, (40, 50))
    radius, within = 3, 0.04
    expected = np.zeros_like(mask)
    H, W = mask.shape
    for dv in range(-radius, radius + 1):
        for du in range(-radius, radius + 1):
            a = np.s_[max(dv, 0) : H + min(dv, 0), max(du, 0) : W + min(du, 0)]
            b = np.s_[max(-dv, 0) : H + min(-dv, 0), max(-du, 0) : W + min(-du, 0)]
            expected[a] |= mask[a] & other[b] & (np.abs(depth[a] - depth[b]) < within)
    assert expected.any() and not expected.all()
    np.testing.assert_array_equal(_touching(mask, other, depth, radius, within), expected)
