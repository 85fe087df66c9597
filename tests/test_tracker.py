from dataclasses import replace

import numpy as np
import pytest

from handik.evaluate.metrics import joint_angle_error_deg
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.render import SensorNoise, render_hand
from handik.sensor.scenarios import scenario
from handik.tracker import METHODS, Tracker, TrackerConfig, default_synergy, track_frames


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
    assert set(results[-1].timings_ms) == {"segment", "track", "refine", "adapt"}


def test_no_hand_keeps_the_last_estimate(model, sequence):
    camera, truth, depth = sequence
    tracker = Tracker(model, camera, config=TrackerConfig(method="full"), initial_theta=truth[0])
    first = tracker.process(depth[0])
    empty = tracker.process(np.zeros_like(depth[0]))
    assert (empty.status, empty.reason) == ("no-hand", "empty")
    np.testing.assert_array_equal(empty.theta, first.theta)


def test_adaptive_tracker_feeds_its_model(model, sequence):
    camera, truth, depth = sequence
    config = TrackerConfig(method="adaptive", buffer_size=5, adapt_before_full=True, s_min=0.0)
    tracker = Tracker(model, camera, config=config, initial_theta=truth[0])
    results = [tracker.process(d) for d in depth[:12]]
    assert sum(r.adapted for r in results) == 12
    assert tracker.adaptive.n_active_ == 3
    space = tracker.subspace()
    assert space.dim == 6 + 3 + 3
    P = tracker.adaptive.anchor_
    C = tracker.adaptive.correctives_
    np.testing.assert_allclose(P.T @ C, 0.0, atol=1e-10)


def test_default_synergy_and_config_checks(model):
    synergy = default_synergy()
    assert synergy.basis.shape == (20, 20)
    with pytest.raises(ValueError, match="method must be one of"):
        TrackerConfig(method="magic")
    with pytest.raises(ValueError, match=r"n_correctives must be in 1\.\.17"):
        TrackerConfig(method="adaptive", n_correctives=18)


def test_hand_leaving_the_view_and_coming_back(model, sequence):
    """No-hand frames keep the estimate; the return is fitted again (re-initialised when the fit
    looks lost). Accuracy after the return is not asserted yet: see the issue-7 notes."""
    camera, truth, depth = sequence
    frames = list(depth[:10]) + [np.zeros_like(depth[0])] * 5 + list(depth[10:20])
    for reinitialise in (False, True):
        config = TrackerConfig(method="full", reinitialise=reinitialise, lost_distance_m=0.0)
        tracker = Tracker(model, camera, config=config, initial_theta=truth[0])
        statuses = [tracker.process(d).status for d in frames]
        assert statuses[10:15] == ["no-hand"] * 5
        assert all(s in ("ok", "reinitialised", "lost") for s in statuses[15:])
        if reinitialise:  # lost_distance_m = 0 declares every fit lost, so each one is refitted
            assert set(statuses[15:]) <= {"reinitialised", "lost"}


@pytest.mark.parametrize("method", METHODS)
def test_fast_and_reference_paths_track_alike(model, sequence, method):
    """The whole pipeline (segmentation, IK, refinement, adaptation) on both paths: the same
    theta to 1e-9 over ten frames."""
    camera, truth, depth = sequence
    config = TrackerConfig(method=method, n_points=128, n_correctives=3, buffer_size=4)
    runs = {}
    for path in ("fast", "reference"):
        tracker = Tracker(model, camera, config=replace(config, path=path), initial_theta=truth[0])
        runs[path] = np.array([tracker.process(d).theta for d in depth[:10]])
    np.testing.assert_allclose(runs["fast"], runs["reference"], rtol=0, atol=1e-9)


def test_two_threads_give_the_same_results_as_one(model, sequence):
    camera, truth, depth = sequence
    out = {}
    for threads in (1, 2):
        tracker = Tracker(model, camera, config=TrackerConfig(n_points=128), initial_theta=truth[0])
        out[threads] = [r.theta for r in track_frames(tracker, depth[:8], threads=threads)]
    np.testing.assert_array_equal(np.array(out[1]), np.array(out[2]))
    with pytest.raises(ValueError, match="threads must be 1 or 2"):
        list(track_frames(tracker, depth[:1], threads=3))
