import numpy as np
import pytest

from handik.evaluate.experiments import prepare_synthetic
from handik.evaluate.metrics import keypoint_errors_mm
from handik.evaluate.recovery import leave_and_return
from handik.geometry.rotations import angle_between, rotvec_to_matrix
from handik.preprocess.segment import SegmentConfig, segment_hand
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.recording import Recording
from handik.solve.initialise import (
    AXES_ONLY,
    FINGER_VARIANT_DIGITS,
    SearchConfig,
    finger_variants,
    initialise,
    pose_candidates,
    view_normals,
)
from handik.synergy.pca import SynergyModel
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import scenario
from handik.tracker import Tracker, TrackerConfig


def test_candidates_cover_both_ambiguities(model):
    rng = np.random.default_rng(0)
    points = rng.normal(size=(300, 3)) * [0.06, 0.02, 0.005] + [0.0, 0.0, 0.5]
    candidates = pose_candidates(points, model, np.zeros(20))
    assert len(candidates) == 4
    R = rotvec_to_matrix(np.array([c[3:6] for c in candidates]))
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    distal = R[:, :, 0]
    dorsal = R[:, :, 2]
    assert {round(d[0]) for d in distal} == {-1, 1}  # fingers along +x and -x
    assert {round(d[2]) for d in dorsal} == {-1, 1}  # palm towards and away from the camera


def test_tracker_starts_by_itself(model):
    """Without a given pose the first frame is fitted from scratch (status "initialised")."""
    camera = CameraIntrinsics.default()
    truth = model.zero_pose(0.45)
    truth[6:] = SynergyModel.default().mean_
    depth = SensorNoise().apply(render_hand(model, truth, camera), camera, np.random.default_rng(1))
    tracker = Tracker(model, camera, config=TrackerConfig(method="full"))
    first = tracker.process(depth)
    assert first.status == "initialised" and np.all(np.isfinite(first.theta))
    assert first.constraint_error_mm < 5.0
    assert tracker.process(depth).status == "ok"


@pytest.mark.slow
def test_real_frames_fit_from_scratch(model, shared_data):
    """Each real RealSense frame on its own: the fit starts automatically, and what it finds is
    a fit the tracker itself would not call lost (its mean point distance and unexplained
    share below ``TrackerConfig``'s lost thresholds).

    Regression record, not a promise: the search gave 2.1-3.3 mm on these 19 frames when it
    was written (the four principal-axis frames alone: 2.5-3.3 mm); a worst frame more than
    25 % above that fails, so a change that makes the search worse is seen.
    """
    config = TrackerConfig(method="full")
    tracker = Tracker(model, CameraIntrinsics.default(), config=config)
    distances, unexplained = [], []
    for name in ("sr305-open-hand", "sr305-spread-fingers"):
        rec = Recording(shared_data / "depth" / name)
        for i in range(len(rec)):
            seg = segment_hand(rec.depth(i), rec.camera, SegmentConfig(n_points=512))
            fit = initialise(tracker.initialiser, seg.points, SynergyModel.default().mean_).fit
            distances.append(fit.mean_distance_m)
            far = np.abs(tracker.solver.distances(fit.theta, seg.points)) > config.unexplained_distance_m
            unexplained.append(far.mean())
    print("mean point-to-surface distance per frame (mm):", np.round(np.array(distances) * 1e3, 2))
    assert max(distances) < config.lost_distance_m
    assert max(unexplained) < config.lost_unexplained_fraction
    recorded_worst_mm = 3.3
    assert max(distances) * 1e3 <= 1.25 * recorded_worst_mm


def _pose_errors(theta, truth):
    """Wrist distance (mm) and orientation difference (degrees) between two thetas (26,)."""
    angle = np.degrees(angle_between(theta[3:6], truth[3:6]))
    return np.linalg.norm(theta[:3] - truth[:3]) * 1e3, angle


def test_search_finds_the_pose_where_the_principal_axes_alone_do_not(model):
    """Synthetic frames of the single-finger scenario (128 points, mean posture): the four
    principal-axis frames with plain closest points end 4 mm / 167 degrees off (upside down)
    and 36 mm / 23 degrees off (the model in front of the palm's points, explained by its
    back); the search finds the poses to 3.3 mm / 0.6 degrees and 0.6 mm / 0.9 degrees. (Not
    everywhere: with the pointing finger segmented, frames 30 and 130 end 30 mm off, see
    docs/recovery.md.)"""
    camera = CameraIntrinsics.default()
    truth = scenario("single-finger", model).theta[[10, 110]]
    frames = prepare_synthetic(truth, model, camera, n_points=128)
    tracker = Tracker(model, camera, config=TrackerConfig(method="full"))
    plain = Tracker(model, camera, config=TrackerConfig(method="full", search=AXES_ONLY)).initialiser
    mean = SynergyModel.default().mean_
    for points, true_theta in zip(frames.points, truth, strict=True):
        first = initialise(plain, points, mean, search=AXES_ONLY)
        assert len(first.candidates) == 4
        position_mm, angle_deg = _pose_errors(first.fit.theta, true_theta)
        assert position_mm > 30.0 or angle_deg > 150.0, (position_mm, angle_deg)
        found = initialise(tracker.initialiser, points, mean, search=SearchConfig(), screen=tracker.screener)
        assert len(found.candidates) == SearchConfig().keep
        position_mm, angle_deg = _pose_errors(found.fit.theta, true_theta)
        assert position_mm < 4.0 and angle_deg < 1.0, (position_mm, angle_deg)
        assert found.fit.mean_distance_m < first.fit.mean_distance_m
        assert found.fit.mean_distance_m == min(found.distances_m)


def test_search_grid_and_settings(model):
    rng = np.random.default_rng(0)
    points = rng.normal(size=(300, 3)) * [0.06, 0.02, 0.005] + [0.0, 0.0, 0.5]
    search = SearchConfig()
    grid = pose_candidates(points, model, np.zeros(20), search.shifts_m, search.rolls_deg, search.pitches_deg)
    assert len(grid) == 4 * 3 * 3 * 3
    R = rotvec_to_matrix(np.array([c[3:6] for c in grid]))
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    # a shift moves the wrist along the fingers' direction: the centroid sits 6 cm minus the shift distal of it
    centre = points.mean(axis=0)
    for theta, R_i in zip(grid, R, strict=True):
        distal = (centre - theta[:3]) @ R_i[:, 0]
        assert min(abs(distal - (0.06 - s)) for s in search.shifts_m) < 1e-12
    np.testing.assert_allclose(
        view_normals(np.array([[0.0, 0.0, 2.0], [3.0, 4.0, 0.0]])), [[0, 0, -1], [-0.6, -0.8, 0]]
    )
    with pytest.raises(ValueError, match="keep and screen_rounds must be at least 1"):
        SearchConfig(keep=0)
    with pytest.raises(ValueError, match="at least one value each"):
        SearchConfig(rolls_deg=())
    with pytest.raises(ValueError, match="screen_points must be 0"):
        SearchConfig(screen_points=-1)
    assert (
        search.screen_config().min_normal_cos == search.view_cos == TrackerConfig().initialise_config().min_normal_cos
    )


def test_finger_variants_swap_neighbours_and_straighten_digits():
    theta = np.arange(26, dtype=np.float64)
    variants = finger_variants(theta)
    assert len(variants) == 11
    index, middle = slice(10, 14), slice(14, 18)
    np.testing.assert_array_equal(variants[0][index], theta[middle])  # index and middle swapped
    np.testing.assert_array_equal(variants[0][middle], theta[index])
    np.testing.assert_array_equal(variants[3][10], theta[10])  # flexions alone: abduction kept
    np.testing.assert_array_equal(variants[3][11:14], theta[15:18])
    np.testing.assert_array_equal(variants[6][6:10], [theta[6], 0.0, 0.0, 0.0])  # the thumb straightened
    for v in variants:
        np.testing.assert_array_equal(v[:6], theta[:6])  # the pose as it was


def test_finger_variant_digits_name_the_digits_each_variant_changes():
    """FINGER_VARIANT_DIGITS (the tracker's guard moves only digits the camera sees): each
    variant changes the angles of its listed digits and of no other."""
    theta = np.arange(26, dtype=np.float64) + 1.0  # (every angle distinct and non-zero)
    variants = finger_variants(theta)
    assert len(FINGER_VARIANT_DIGITS) == len(variants)
    for variant, digits in zip(variants, FINGER_VARIANT_DIGITS, strict=True):
        digit = [slice(6 + 4 * d, 10 + 4 * d) for d in range(5)]
        changed = {d for d in range(5) if not np.array_equal(variant[digit[d]], theta[digit[d]])}
        assert changed == set(digits), (changed, digits)


def test_finger_search_finds_the_bent_finger(model):
    """The first frame back of docs/recovery.md's single-finger case (the hand left after 100
    frames, back 6 cm away and turned): the ring finger bent, the hand seen from where the
    search from the database's mean and the flat hand ends with the bend on the pinky and the
    hand turned (30 mm mean keypoint error when this was written); the finger-by-finger
    search of the fit it keeps finds the posture."""
    camera = CameraIntrinsics.default()
    truth, _ = leave_and_return(scenario("single-finger", model).theta[:170], leave=100, gap=30)
    seg = prepare_synthetic(truth[130:131], model, camera, n_points=256).segmentations[0]
    tracker = Tracker(model, camera, config=TrackerConfig(method="full"))
    score = lambda theta: tracker.monitor.check(model, theta, seg.depth_m, seg.mask).score  # noqa: E731
    postures = np.array([SynergyModel.default().mean_, np.zeros(20)])
    errors = {}
    for rounds in (0, 3):
        search = SearchConfig(finger_rounds=rounds)
        fit = initialise(tracker.initialiser, seg.points, postures, search=search, screen=tracker.screener, score=score)
        errors[rounds] = keypoint_errors_mm(model, fit.fit.theta, truth[130]).mean()
    assert errors[0] > 20.0, errors  # (the case the search is for)
    assert errors[3] < 5.0, errors
    # the tracker's guard (only digits the camera sees may move): told that no digit is seen,
    # the search keeps the fit; told that every one is, it finds the posture as without it
    for seen, within in ((lambda theta, digits: False, False), (lambda theta, digits: True, True)):
        search = SearchConfig(finger_rounds=3)
        fit = initialise(tracker.initialiser, seg.points, postures, search=search, screen=tracker.screener,
                         score=score, seen=seen)  # fmt: skip
        error = keypoint_errors_mm(model, fit.fit.theta, truth[130]).mean()
        assert (error < 5.0) == within, (error, within)
    with pytest.raises(ValueError, match="finger_rounds"):
        SearchConfig(finger_rounds=-1)
