import itertools
from dataclasses import replace

import numpy as np
import pytest

from handik.evaluate.experiments import prepare_synthetic
from handik.evaluate.metrics import joint_angle_error_deg, keypoint_errors_mm
from handik.evaluate.recovery import frames_to_reacquire, leave_and_return, track_prepared
from handik.geometry.rotations import matrix_to_rotvec, rotvec_to_matrix
from handik.sensor.camera import CameraIntrinsics
from handik.solve.ik import IKConfig
from handik.solve.initialise import SearchConfig
from handik.synergy.pca import SynergyModel
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import scenario
from handik.synthetic.scenes import scene
from handik.tracker import BACKENDS, METHODS, Status, Tracker, TrackerConfig


@pytest.fixture(scope="module")
def sequence(model):
    """The first second of the single-finger scenario, rendered with sensor noise."""
    camera = CameraIntrinsics.default()
    truth = scenario("single-finger", model).theta[:30]
    rng = np.random.default_rng(0)
    depth = [SensorNoise().apply(render_hand(model, t, camera), camera, rng) for t in truth]
    return camera, truth, depth


@pytest.mark.parametrize("method", METHODS)
def test_every_method_tracks_a_slow_motion(model, sequence, method):
    camera, truth, depth = sequence
    tracker = Tracker(model, camera, config=TrackerConfig(method=method), initial_theta=truth[0])
    results = [tracker.process(d) for d in depth]
    assert all(r.status == "ok" for r in results)
    theta = np.array([r.theta for r in results])
    assert np.all(np.isfinite(theta))
    error = joint_angle_error_deg(theta, truth)
    # the start holds the flat hand: each method gets within 1.5 degrees of the best its
    # subspace can do (the projection of the truth onto it)
    best = joint_angle_error_deg(tracker.subspace().project(truth[:10]), truth[:10]) if method != "full" else 0.0
    assert error[:10].mean() < np.mean(best) + 1.5, (error[:10], best)
    assert np.mean([r.constraint_error_mm for r in results]) < 3.0
    assert set(results[-1].timings_ms) == {"segment", "track", "refine", "adapt", "monitor", "recover", "visibility"}
    assert all(r.check.passed for r in results)


def test_no_hand_keeps_the_last_estimate(model, sequence):
    camera, truth, depth = sequence
    tracker = Tracker(model, camera, config=TrackerConfig(method="full"), initial_theta=truth[0])
    first = tracker.process(depth[0])
    empty = tracker.process(np.zeros_like(depth[0]))
    assert (empty.status, empty.reason) == ("no-hand", "empty")
    np.testing.assert_array_equal(empty.theta, first.theta)


def test_adaptive_tracker_feeds_its_model(model, sequence):
    camera, truth, depth = sequence
    config = TrackerConfig(method="adaptive", buffer_size=5, adapt_before_full=True, s_min_rad=0.0)
    tracker = Tracker(model, camera, config=config, initial_theta=truth[0])
    results = [tracker.process(d) for d in depth[:12]]
    assert sum(r.adapted for r in results) == 12
    assert tracker.adaptive.n_active_ == 3
    space = tracker.subspace()
    assert space.dim == 6 + 3 + 3
    P = tracker.adaptive.anchor_.components_.T
    C = tracker.adaptive.components_.T
    np.testing.assert_allclose(P.T @ C, 0.0, atol=1e-10)


def test_default_synergy_and_config_checks(model):
    synergy = SynergyModel.default()
    assert synergy.components_.shape == (20, 20) and synergy is SynergyModel.default()  # computed once
    with pytest.raises(ValueError, match="method must be one of"):
        TrackerConfig(method="magic")
    with pytest.raises(ValueError, match=r"n_correctives must be in 1\.\.17"):
        TrackerConfig(method="adaptive", n_correctives=18)
    with pytest.raises(ValueError, match="subspace_damping must be a non-negative number"):
        TrackerConfig(subspace_damping=-1e-4)
    with pytest.raises(ValueError, match="damping must be a non-negative number, got nan"):
        TrackerConfig(damping=float("nan"))
    # the damping reaches the solvers: the subspace's in a subspace fit, the full space's in
    # the refinement and in a full-DoF fit; the search keeps the solver's own
    config = TrackerConfig(method="adaptive", damping=2e-5, subspace_damping=4e-4)
    assert (config.ik_config().damping, config.refine_config().damping) == (4e-4, 2e-5)
    assert replace(config, method="full").ik_config().damping == 2e-5
    # adaptive-soft (the default) fits in the full space, with its prior's weight
    soft = replace(config, method="adaptive-soft", soft_prior_weight=5e-5)
    assert (soft.ik_config().damping, soft.ik_config().prior_weight) == (2e-5, 5e-5)
    assert TrackerConfig().method == "adaptive-soft" and config.ik_config().prior_weight == 0.0
    assert config.initialise_config().damping == IKConfig.damping == 1e-9
    for method, tracking in (("adaptive", 4e-4), ("full", 2e-5)):
        tracker = Tracker(model, CameraIntrinsics.default(), config=replace(config, method=method))
        assert (tracker.solver.config.damping, tracker.refiner.config.damping) == (tracking, 2e-5)
        assert tracker.initialiser.config.damping == tracker.screener.config.damping == 1e-9
        tracker.set_model(model.with_scale(1.1))  # (the calibration's switch keeps them)
        assert (tracker.solver.config.damping, tracker.refiner.config.damping) == (tracking, 2e-5)


@pytest.mark.slow
def test_hand_leaving_the_view_and_coming_back(model, sequence):
    """No-hand frames keep the estimate; the first frame back is fitted by the search (status
    "reinitialised"), later ones are tracked; with re-initialisation of lost frames on and every
    fit declared lost (lost_distance_m = 0) each frame back is refitted (the data-distance test
    of fits without the monitor)."""
    camera, truth, depth = sequence
    frames = list(depth[:10]) + [np.zeros_like(depth[0])] * 5 + list(depth[10:20])
    for reinitialise in (False, True):
        config = TrackerConfig(method="full", reinitialise=reinitialise, lost_distance_m=0.0, monitor=None)
        tracker = Tracker(model, camera, config=config, initial_theta=truth[0])
        results = [tracker.process(d) for d in frames]
        statuses = [r.status for r in results]
        assert statuses[10:15] == ["no-hand"] * 5
        assert statuses[15] == "reinitialised" and results[15].reason == "back after 5 frames without a hand"
        if reinitialise:
            assert set(statuses[16:]) <= {"reinitialised", "lost"}
            assert all(r.reason.startswith("mean point distance") for r in results[16:])
        else:
            assert statuses[:10] == ["ok"] * 10 and set(statuses[16:]) == {"ok"}
    tracker = Tracker(model, camera, config=TrackerConfig(method="full", reacquire=False), initial_theta=truth[0])
    assert [tracker.process(d).status for d in frames][15] == "ok"


@pytest.fixture(scope="module")
def leaves_and_returns(model):
    """40 frames of the single-finger scenario, 30 frames out of view, then 20 frames back 6 cm
    away and turned by 33 degrees (128 points)."""
    camera = CameraIntrinsics.default()
    truth, visible = leave_and_return(scenario("single-finger", model).theta[:90], leave=40, gap=30)
    return camera, truth, visible, prepare_synthetic(truth, model, camera, n_points=128)


def _errors(model, results, truth):
    theta = np.array([r.theta for r in results])
    return joint_angle_error_deg(theta, truth), keypoint_errors_mm(model, theta, truth).mean(axis=-1)


@pytest.mark.parametrize("method", ["adaptive", "full"])
def test_hand_is_reacquired_after_leaving_the_view(model, leaves_and_returns, method):
    """The hand leaves the view for 30 frames and comes back elsewhere. The tracker reports
    no-hand, then re-acquires: back at "normal accuracy" (the error on the same frames of a run
    that saw the motion without the gap, within max(1 deg, 10%) in joint angles and max(2 mm,
    10%) in joint positions from then on) within 5 frames, the definition of re-acquired in
    ``docs/recovery.md``. Without re-acquisition (tracking on from where the hand left, and
    without the fit monitor, which would find the hand again) neither gets back."""
    camera, truth, visible, frames = leaves_and_returns
    config = TrackerConfig(method=method, n_points=128)
    runs = {}
    for label, cfg, seen in (
        ("no gap", config, None),
        ("on", config, visible),
        ("off", replace(config, reacquire=False, monitor=None), visible),
    ):
        runs[label] = track_prepared(Tracker(model, camera, config=cfg, initial_theta=truth[0]), frames, seen)
    statuses = [r.status for r in runs["on"]]
    assert statuses[40:71] == ["no-hand"] * 30 + ["reinitialised"]
    assert all(s.trusted for s in statuses[:40] + statuses[71:])  # (the monitor may refit a frame)
    angle, position = _errors(model, runs["on"], truth)
    ref_angle, ref_position = _errors(model, runs["no gap"], truth)
    off_angle, off_position = _errors(model, runs["off"], truth)
    frames_angle = frames_to_reacquire(angle, ref_angle, 70, tolerance=1.0)
    frames_position = frames_to_reacquire(position, ref_position, 70, tolerance=2.0)
    assert frames_position <= 5, (position[70:], ref_position[70:])
    assert frames_to_reacquire(off_position, ref_position, 70, tolerance=2.0) is None
    assert off_position[70:].mean() > 30.0
    assert frames_angle <= 5, (angle[70:], ref_angle[70:])
    assert angle[70:].mean() < 0.5 * off_angle[70:].mean(), (angle[70:], off_angle[70:])


def test_reacquisition_searches_the_posture_finger_by_finger(model, leaves_and_returns, monkeypatch):
    """The search on the first frame back, and on a doubted frame among the ``settle_frames``
    after it, searches the posture finger by finger (``reacquire_finger_rounds``); with
    ``search_finger_rounds`` 0 no other search does (tracking without a gap searches as
    before), with it every other search of a fit the monitor failed does (not the first
    frame's, not one of a fit it passed), only digits the camera sees moving (the ``seen`` guard
    given)."""
    import handik.tracker.pipeline as pipeline

    camera, truth, visible, frames = leaves_and_returns
    calls = []
    original_initialise, original_track = pipeline.initialise, Tracker.track_segmentation

    original_search, failed = Tracker._search, [False]

    def searched(self, *args, **kwargs):
        failed[0] = kwargs.get("failed", False)
        return original_search(self, *args, **kwargs)

    def recorded(*args, **kwargs):
        calls.append((frame[0], args[6].finger_rounds, args[9] is not None, failed[0]))
        return original_initialise(*args, **kwargs)

    def counted(self, seg, *args):
        frame[0] += 1
        return original_track(self, seg, *args)

    monkeypatch.setattr(pipeline, "initialise", recorded)
    monkeypatch.setattr(Tracker, "_search", searched)
    monkeypatch.setattr(Tracker, "track_segmentation", counted)
    for settle, rounds in ((5, 3), (2, 0)):
        frame, calls[:] = [-1], []
        config = TrackerConfig(method="full", n_points=128, settle_frames=settle, reacquire_finger_rounds=rounds,
                               hand_evidence_frames=0, search_finger_rounds=0)  # fmt: skip
        results = track_prepared(Tracker(model, camera, config=config, initial_theta=truth[0]), frames, visible)
        assert results[70].status == "reinitialised" and any(c[:3] == (70, rounds, False) for c in calls)
        for i, used, guarded, _ in calls:
            assert used == (rounds if 70 <= i <= 70 + settle else 0) and not guarded, (i, used, calls)
    frame, calls[:] = [-1], []
    track_prepared(Tracker(model, camera, config=replace(config, reacquire_finger_rounds=3), initial_theta=truth[0]),
                   frames)  # fmt: skip
    assert all(used == 0 for _, used, _, _ in calls), calls
    frame, calls[:] = [-1], []
    tracker = Tracker(model, camera, config=replace(config, search_finger_rounds=2), initial_theta=truth[0])
    track_prepared(tracker, frames)
    for _, used, guarded, was_failed in calls:  # (these searches: fits the monitor passed close to its threshold)
        assert (used, guarded) == ((2, True) if was_failed else (0, False)), calls
    # a tracked fit the monitor fails (the hand 4 cm off): its search searches finger by finger
    seg = frames.segmentations[-1]
    wrong = tracker.theta.copy()
    wrong[0] += 0.04
    view = (seg.depth_m, seg.mask)
    check = tracker.monitor.check(model, wrong, *view)
    assert not check.passed
    calls[:] = []
    tracker._search_instead(pipeline._Hypothesis(wrong, None, 0.0, 0.0, 0, check, 0.0), seg.points, None, view)
    assert [c[1:] for c in calls] == [(2, True, True)], calls
    for bad in ({"search_finger_rounds": -1}, {"finger_seen_share": 1.5}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            TrackerConfig(**bad)
    with pytest.raises(ValueError, match="settle_frames"):
        TrackerConfig(settle_frames=-1)


def test_lost_and_reacquired_frames_do_not_teach_the_adaptive_model(model, leaves_and_returns):
    """Without the monitor only tracked frames teach (a re-acquired fit may be wrong); with it,
    tracked frames and re-acquired ones it passed, never a suspect one."""
    camera, truth, visible, frames = leaves_and_returns
    config = TrackerConfig(method="adaptive", n_points=128, buffer_size=5, adapt_before_full=True, s_min_rad=0.0)
    tracker = Tracker(model, camera, config=replace(config, monitor=None), initial_theta=truth[0])
    anchor = tracker.adaptive.anchor_.components_.copy()
    results = track_prepared(tracker, frames, visible)
    assert tracker.adaptive.n_samples_seen_ == sum(r.status == Status.OK for r in results) == 59
    assert not results[70].adapted and results[71].adapted
    np.testing.assert_array_equal(tracker.adaptive.anchor_.components_, anchor)
    tracker = Tracker(model, camera, config=config, initial_theta=truth[0])
    results = track_prepared(tracker, frames, visible)
    teaching = [r.status in (Status.OK, Status.REINITIALISED) and r.check.passed for r in results if r.has_hand]
    assert tracker.adaptive.n_samples_seen_ == sum(teaching) >= 55
    assert all(not r.adapted for r in results if r.status in (Status.SUSPECT, Status.NO_HAND))


def test_implausible_jumps_count_as_lost(model, sequence):
    """A fit whose wrist moves more than max_jump_m (or turns more than max_jump_deg) since the
    previous frame is refitted by the search, like one with a large point distance."""
    camera, truth, depth = sequence
    start = truth[0].copy()
    start[0] += 0.03  # the previous estimate 3 cm off: the fit moves 3 cm in one frame
    for max_jump_m, refitted in ((0.1, False), (0.01, True)):
        config = TrackerConfig(method="full", reinitialise=True, max_jump_m=max_jump_m, monitor=None)
        result = Tracker(model, camera, config=config, initial_theta=start).process(depth[0])
        if refitted:  # reinitialised if the search explains the points better, else lost
            assert result.status in ("reinitialised", "lost") and result.reason.startswith("the wrist jumped")
        else:
            assert (result.status, result.reason) == ("ok", "")
    turned = truth[0].copy()
    turned[3:6] = matrix_to_rotvec(rotvec_to_matrix([0.0, 0.0, np.deg2rad(20.0)]) @ rotvec_to_matrix(truth[0, 3:6]))
    config = TrackerConfig(method="full", reinitialise=True, max_jump_deg=10.0, monitor=None)
    result = Tracker(model, camera, config=config, initial_theta=turned).process(depth[0])
    assert result.status in ("reinitialised", "lost") and result.reason.startswith("the hand turned"), result.reason


@pytest.mark.parametrize("method", METHODS)
def test_fast_and_reference_backends_track_alike(model, sequence, method):
    """The whole pipeline (segmentation, IK, refinement, adaptation) on both backends: the same
    theta to 1e-9 over ten frames."""
    camera, truth, depth = sequence
    config = TrackerConfig(method=method, n_points=128, n_correctives=3, buffer_size=4)
    runs = {}
    for name, backend in BACKENDS.items():
        tracker = Tracker(model, camera, config=config, initial_theta=truth[0], backend=backend)
        runs[name] = np.array([r.theta for r in tracker.track(depth[:10])])
    np.testing.assert_allclose(runs["fast"], runs["reference"], rtol=0, atol=1e-9)


def test_fast_and_reference_backends_start_alike(model, sequence):
    """A first frame fitted from scratch (the search, matching with the view rule's normals) on
    both backends: the same theta to 1e-8 (four starts, the principal-axis frames, to keep the
    reference backend quick). The same inputs (points and normals equal); the compiled and the
    NumPy arithmetic round differently, and the search's iterations amplify it: 2.1e-9 on an
    AMD EPYC, under 1e-9 on the Intel Xeon this was first written on."""
    camera, _, depth = sequence
    config = TrackerConfig(method="full", n_points=128, search=SearchConfig(shifts_m=(0.0,), rolls_deg=(0.0,),
                                                                            pitches_deg=(0.0,), keep=4))  # fmt: skip
    fits = {name: Tracker(model, camera, config=config, backend=b).process(depth[0]) for name, b in BACKENDS.items()}
    assert fits["fast"].status == fits["reference"].status == Status.INITIALISED
    np.testing.assert_allclose(fits["fast"].theta, fits["reference"].theta, rtol=0, atol=1e-8)
    with pytest.raises(ValueError, match=r"backend must be handik\.tracker\.FAST or REFERENCE"):
        Tracker(model, camera, backend="fast")


def test_two_threads_give_the_same_results_as_one(model, sequence):
    camera, truth, depth = sequence
    out = {}
    for threads in (1, 2):
        tracker = Tracker(model, camera, config=TrackerConfig(n_points=128), initial_theta=truth[0])
        out[threads] = [r.theta for r in tracker.track(depth[:8], threads=threads)]
    np.testing.assert_array_equal(np.array(out[1]), np.array(out[2]))
    with pytest.raises(ValueError, match="threads must be 1 or 2"):
        list(tracker.track(depth[:1], threads=3))


@pytest.mark.parametrize("threads", [1, 2])
def test_each_frame_is_segmented_with_where_the_hand_was_two_frames_before(model, sequence, monkeypatch, threads):
    """The segmentation of frame i gets the palm centre and wrist of frame i - 2's fit where it
    was ok (none for the first two frames, none after a frame without a hand), with one thread
    or two alike."""
    import handik.tracker.pipeline as pipeline
    from handik.hand.keypoints import hand_hint

    camera, truth, depth = sequence
    hints, looks = [], []
    segment = pipeline.segment_hand

    def recording(*args):
        hints.append(args[6])
        looks.append(args[7])
        return segment(*args)

    submit = pipeline.SegmentWorker.submit

    def submitting(worker, depth_m, colour=None, mask=None, hand_hint_m=None, look_for_held=True):
        hints.append(hand_hint_m)  # (the worker process segments: its hint is recorded as sent)
        looks.append(look_for_held)
        return submit(worker, depth_m, colour, mask, hand_hint_m, look_for_held)

    if threads == 1:
        monkeypatch.setattr(pipeline, "segment_hand", recording)
    else:
        monkeypatch.setattr(pipeline.SegmentWorker, "submit", submitting)
    frames = depth[:5] + [np.zeros_like(depth[0])] + depth[5:8]
    tracker = Tracker(model, camera, config=TrackerConfig(n_points=128), initial_theta=truth[0])
    results = list(tracker.track(frames, threads=threads))
    assert [r.status for r in results[1:5]] == [Status.OK] * 4 and results[5].status == Status.NO_HAND
    assert hints[0] is None and hints[1] is None and hints[7] is None  # (frame 5 had no hand)
    for i in (2, 3, 4, 5, 6):
        np.testing.assert_array_equal(hints[i], hand_hint(model, results[i - 2].theta))
    # a held object is looked for where no fit two frames before explained a bare hand: the
    # first two frames, and the one after the frame without a hand
    assert all(r.check.passed for r in results[:5] + results[6:]) and results[0].check is not None
    assert looks == [True, True, False, False, False, False, False, True, False]


def test_a_held_object_is_looked_for_in_every_frame_while_one_is_held(model, monkeypatch):
    """Where the segmentation of a frame found an object in the hand, the frame two after it
    is searched for one too, however well the hand was fitted."""
    import handik.tracker.pipeline as pipeline

    sc = scene("scene-cylinder", model)
    frames = [frame.depth_m for frame in itertools.islice(sc.render(model, seed=0), 6)]
    looks, held = [], []
    segment = pipeline.segment_hand

    def recording(*args):
        looks.append(args[7])
        held.append(segment(*args))
        return held[-1]

    monkeypatch.setattr(pipeline, "segment_hand", recording)
    list(Tracker(model, sc.camera, config=TrackerConfig(n_points=128)).track(frames))
    assert all(s.held_pixels > 0 for s in held)
    assert looks == [True] * 6


@pytest.mark.parametrize("memory", [0, 3])
def test_a_held_object_is_looked_for_a_while_after_the_last_frame_it_was_found(model, monkeypatch, memory):
    """Where the test last found an object in frame j, frames up to j + 2 +
    ``held_memory_frames`` are searched for one, however well the hand was fitted (a held
    object missed in one frame is still held); after that, only where the fit two frames
    before failed. Here it is found in frames 0 and 1 only (the count of its pixels is
    cleared in the frames after)."""
    import handik.tracker.pipeline as pipeline

    sc = scene("scene-cylinder", model)
    frames = [frame.depth_m for frame in itertools.islice(sc.render(model, seed=0), 10)]
    looks = []
    segment = pipeline.segment_hand

    def recording(*args):
        looks.append(args[7])
        out = segment(*args)
        if len(looks) > 2:
            out.held_pixels = 0
        return out

    monkeypatch.setattr(pipeline, "segment_hand", recording)
    tracker = Tracker(model, sc.camera, config=TrackerConfig(n_points=128, held_memory_frames=memory))
    results = list(tracker.track(frames))
    looked_for = 4 + memory  # (frames 0 and 1: no fit before; 2, 3: after a frame with the object)
    assert looks[:looked_for] == [True] * looked_for
    assert looks[looked_for:] == [not r.check.passed for r in results[looked_for - 2 : -2]]
    assert not all(looks[looked_for:])  # (the test stops where the fits pass)


def test_the_held_object_memory_is_checked():
    with pytest.raises(ValueError, match="held_memory_frames"):
        TrackerConfig(held_memory_frames=-1)


@pytest.fixture(scope="module")
def two_hand_sizes(model):
    """40 frames of the thumb-touch scenario rendered with the default hand and one 15% larger
    (128 points)."""
    camera = CameraIntrinsics.default()
    truth = scenario("thumb-touch", model).theta[:40]
    return camera, truth, {s: prepare_synthetic(truth, model.with_scale(s), camera, n_points=128) for s in (1.0, 1.15)}


@pytest.mark.parametrize("method", ["full", "adaptive"])
def test_hand_scale_calibration(model, two_hand_sizes, method):
    """A hand 15% larger than the default, tracked with the default model and calibrated on the
    first 10 frames, and a default-size hand calibrated the same way: the scale within 0.005 of
    the truth and the joint-angle error of the frames after calibration within 10% of the
    default-size case tracked at its true size (what the calibration promises,
    ``docs/recovery.md``). Uncalibrated, full DoF tracks the large hand far worse."""
    camera, truth, frames = two_hand_sizes
    errors, trackers, results = {}, {}, {}
    for key, scale, calibrate in (
        ("default", 1.0, 0),
        ("default calib", 1.0, 10),
        ("large", 1.15, 0),
        ("large calib", 1.15, 10),
    ):
        config = TrackerConfig(method=method, n_points=128, calibrate_frames=calibrate)
        trackers[key] = tracker = Tracker(model, camera, config=config, initial_theta=truth[0])
        anchor = None if tracker.adaptive is None else tracker.adaptive.anchor_.components_.copy()
        results[key] = track_prepared(tracker, frames[scale])
        errors[key] = joint_angle_error_deg(np.array([r.theta for r in results[key]]), truth)[10:].mean()
        if anchor is not None:
            np.testing.assert_array_equal(tracker.adaptive.anchor_.components_, anchor)
    for key, scale in (("default calib", 1.0), ("large calib", 1.15)):
        tracker = trackers[key]
        assert abs(tracker.calibration.scale - scale) < 0.005, tracker.calibration.scale
        assert tracker.model.scale == tracker.solver.model.scale == tracker.calibration.scale
        assert results[key][9].reason == f"hand scale calibrated to {tracker.calibration.scale:.3f} on 10 frames"
        assert "calibrate" in results[key][9].timings_ms and {r.status for r in results[key]} == {"ok"}
    assert errors["large calib"] <= 1.1 * errors["default"], errors
    assert errors["default calib"] <= 1.1 * errors["default"], errors
    if method == "full":
        assert errors["large"] > 3.0 * errors["default"], errors


def test_hand_scale_option(model):
    camera = CameraIntrinsics.default()
    tracker = Tracker(model, camera, config=TrackerConfig(method="full", hand_scale=1.2))
    assert tracker.model.scale == tracker.solver.model.scale == tracker.initialiser.model.scale == 1.2
    assert model.scale == 1.0
    with pytest.raises(ValueError, match=r"hand_scale must be a number from 0\.5 to 2"):
        TrackerConfig(hand_scale=0.0)
    with pytest.raises(ValueError, match="calibrate_frames must be 0"):
        TrackerConfig(calibrate_frames=-1)


def test_calibration_goes_on_as_if_the_size_had_been_known(model, two_hand_sizes):
    """After calibrating, the tracker tracks the calibration frames again with the new model from
    where they started: from the last of them on, the same estimates as a tracker given that
    scale from the start."""
    camera, truth, frames = two_hand_sizes
    config = TrackerConfig(method="adaptive", n_points=128, calibrate_frames=10)
    calibrated = Tracker(model, camera, config=config, initial_theta=truth[0])
    first = np.array([r.theta for r in track_prepared(calibrated, frames[1.15])])
    config = replace(config, calibrate_frames=0, hand_scale=calibrated.calibration.scale)
    known = np.array(
        [r.theta for r in track_prepared(Tracker(model, camera, config=config, initial_theta=truth[0]), frames[1.15])]
    )
    np.testing.assert_array_equal(first[9:], known[9:])
    assert not np.array_equal(first[:9], known[:9])


def test_track_takes_frames_depth_images_and_segmentations(model, sequence):
    """The one per-frame loop: a source's Frames (an unreadable one is skipped and changes
    nothing), plain depth images and frames already segmented give the same results, each
    with its frame index and the points it fitted."""
    from handik.sensor.frames import Frame

    camera, truth, depth = sequence
    config = TrackerConfig(method="full", n_points=128)
    broken = Frame(3, ValueError("frame 3: not a PNG"))
    frames = [Frame(i, d) for i, d in enumerate(depth[:3])] + [broken] + [Frame(4, depth[3])]
    by_frame = list(Tracker(model, camera, config=config, initial_theta=truth[0]).track(frames))
    assert [r.frame for r in by_frame] == [0, 1, 2, 3, 4]
    assert [r.status for r in by_frame] == ["ok", "ok", "ok", "skipped", "ok"]
    assert by_frame[3].reason == "frame 3: not a PNG" and by_frame[3].points is None
    np.testing.assert_array_equal(by_frame[3].theta, by_frame[2].theta)
    tracker = Tracker(model, camera, config=config, initial_theta=truth[0])
    by_image = list(tracker.track(depth[:4]))
    segmented = [tracker.preprocess(d)[0] for d in depth[:4]]
    by_segmentation = list(Tracker(model, camera, config=config, initial_theta=truth[0]).track(segmented))
    expected = np.array([r.theta for r in by_frame if r.status == Status.OK])
    for results in (by_image, by_segmentation):
        np.testing.assert_array_equal(np.array([r.theta for r in results]), expected)
        assert [r.frame for r in results] == [0, 1, 2, 3]
    for result, segmentation in zip(by_image, segmented, strict=True):
        np.testing.assert_array_equal(result.points, segmentation.points)
        assert result.n_points == len(segmentation.points) == 128


def test_pipelined_track_stops_cleanly(model, sequence):
    """With two threads an error while segmenting a frame reaches the caller (the frames before
    it tracked), and closing the loop early leaves no worker process behind."""
    import multiprocessing

    camera, truth, depth = sequence
    tracker = Tracker(model, camera, config=TrackerConfig(n_points=128), initial_theta=truth[0])
    results = tracker.track(depth[:6], threads=2)
    next(results)
    results.close()
    assert not [p for p in multiprocessing.active_children() if p.name == "handik-segment"]
    tracked = []
    with pytest.raises(ValueError, match=r"depth image has shape \(5, 5\)"):
        for result in tracker.track([depth[0], depth[1], np.zeros((5, 5))], threads=2):
            tracked.append(result.status)
    assert len(tracked) == 2
    assert not [p for p in multiprocessing.active_children() if p.name == "handik-segment"]


def test_pipelined_track_keeps_the_frames_read_before_the_source_fails(model, sequence):
    """With two threads a source that raises (Ctrl-C, a camera gone) after 3 frames: those 3
    are tracked and handed out, then the error reaches the caller."""
    camera, truth, depth = sequence

    def source():
        yield from depth[:3]
        raise KeyboardInterrupt

    tracker = Tracker(model, camera, config=TrackerConfig(n_points=128), initial_theta=truth[0])
    tracked = []
    with pytest.raises(KeyboardInterrupt):
        for result in tracker.track(source(), threads=2):
            tracked.append(result.frame)
    assert tracked == [0, 1, 2]


def test_inconsistent_keypoints_literal_cases():
    """A keypoint is inconsistent where the camera measured nothing within 3 px of its
    projection, or only surfaces more than 20 mm behind it."""
    from handik.tracker.monitor import inconsistent_keypoints

    camera = CameraIntrinsics(64, 48, 50.0, 50.0, 32.0, 24.0, 0.001)
    depth = np.zeros((48, 64))
    depth[20:30, 28:38] = 0.5  # a patch at 50 cm around the image centre
    points = np.array([
        [0.0, 0.0, 0.49],  # in front of the patch: consistent
        [0.0, 0.0, 0.47],  # 30 mm in front of it: seen through
        [0.0, 0.0, 0.55],  # behind it: occluded, consistent
        [0.2, 0.0, 0.5],  # over nothing: inconsistent
        [5.0, 0.0, 0.5],  # outside the image: no evidence
    ])  # fmt: skip
    assert inconsistent_keypoints(points, depth, camera).tolist() == [False, True, False, True, False]
