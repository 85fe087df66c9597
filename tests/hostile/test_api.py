"""Hostile calls of the library (issue 17): clear TypeErrors and ValueErrors at the boundary."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from handik import CameraIntrinsics, HandModel, Tracker, TrackerConfig, segment_hand

CAMERA = CameraIntrinsics(80, 60, 60.0, 60.0, 39.5, 29.5, 0.001)
DEPTH = np.where(np.arange(80)[None, :] % 7 < 4, 0.5, 0.0) * np.ones((60, 1))


@pytest.fixture(scope="module")
def tracker():
    return Tracker(HandModel.default(), CAMERA, config=TrackerConfig(method="full", n_points=64, monitor=None))


@pytest.mark.parametrize(
    ("args", "error", "message"),
    [
        ((np.ones((60, 80), bool),), TypeError, "depth_m must hold real numbers (metres), got bool"),  # was 1 m depth
        ((np.ones((60, 80), complex),), TypeError, "got complex128"),  # was the real part, silently
        ((None,), TypeError, "got object"),
        ((np.array([["a"] * 80] * 60),), TypeError, "got <U1"),
        ((np.zeros((60, 81)),), ValueError, "depth image has shape (60, 81), the intrinsics say (60, 80)"),
        ((DEPTH, np.random.default_rng(0).random((60, 80, 3))), TypeError, "colour must be an RGB image of uint8"),
        ((DEPTH, np.zeros((60, 80), np.uint8)), ValueError, "colour image has shape (60, 80), expected (60, 80, 3)"),
    ],
    ids=["bool", "complex", "none", "text", "shape", "float-rgb", "grey"],
)
def test_process_refuses_what_is_no_depth_image(tracker, args, error, message):
    with pytest.raises(error) as info:
        tracker.process(*args)
    assert message in str(info.value)


@pytest.mark.parametrize(
    ("points", "message"),
    [
        (np.full((50, 2), 0.5), "points must have shape (k, 3), got (50, 2)"),
        (np.zeros((0, 3)), "points: 0 points, at least 1 needed"),
        (np.full((50, 3), np.nan), "point 0 is [nan, nan, nan]; points must be finite"),  # was LinAlgError
        (np.full((50, 3), 1e300), "point 0 is [1e+300, 1e+300, 1e+300]"),  # was "ok" with an infinite error
        (np.vstack([np.full((49, 3), 0.5), [[0.5, np.inf, 0.5]]]), "point 49 is [0.5, inf, 0.5]"),
    ],
    ids=["k2", "empty", "nan", "huge", "one-inf"],
)
def test_track_points_refuses_bad_points(tracker, points, message):
    with pytest.raises(ValueError) as info:
        tracker.track_points(points)
    assert message in str(info.value)
    assert tracker.theta is None  # nothing was tracked


def test_track_points_refuses_complex_points_and_bad_normals(tracker):
    with pytest.raises(TypeError, match="points must hold real numbers"):
        tracker.track_points(np.full((20, 3), 0.5 + 1j))
    with pytest.raises(ValueError, match=r"normals must have shape \(20, 3\)"):
        tracker.track_points(np.full((20, 3), 0.5), np.zeros((19, 3)))


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"model": None}, TypeError, "model must be a HandModel, got NoneType"),
        ({"camera": None}, TypeError, "camera must be a CameraIntrinsics, got NoneType"),
        ({"camera": {"width": 80}}, TypeError, "camera must be a CameraIntrinsics, got dict"),
        ({"config": "full"}, TypeError, "config must be a TrackerConfig or None, got str"),
        ({"synergy": "default"}, TypeError, "synergy must be a SynergyModel or None"),
        ({"initial_theta": np.zeros(20)}, ValueError, "initial_theta must have shape (26,)"),
        ({"initial_theta": np.full(26, 1e300)}, ValueError, "initial_theta: tx 1e+300 is more than 100 m"),
    ],
    ids=["no-model", "no-camera", "dict-camera", "config", "synergy", "theta-shape", "theta-huge"],
)
def test_tracker_construction_refused(kwargs, error, message):
    arguments = {"model": HandModel.default(), "camera": CAMERA, **kwargs}
    with pytest.raises(error) as info:
        Tracker(**arguments)
    assert message in str(info.value)


def test_segment_hand_refuses_a_float_mask_and_no_camera():
    with pytest.raises(TypeError, match="mask must hold bool"):
        segment_hand(DEPTH, CAMERA, mask=np.ones((60, 80)))
    with pytest.raises(TypeError, match="camera must be a CameraIntrinsics"):
        segment_hand(DEPTH, None)


@settings(max_examples=40, deadline=None)
@given(hnp.arrays(hnp.scalar_dtypes(), st.sampled_from([(60, 80), (60, 80, 1), (80, 60), (3,)])))
def test_process_on_any_array(tracker, array):
    """Any dtype and shape: a result with a finite estimate (or none), or TypeError/ValueError."""
    try:
        result = tracker.process(array)
    except (TypeError, ValueError):
        return
    assert array.dtype.kind in "uif" and array.shape == (60, 80)
    assert result.status in ("no-hand", "initialised", "ok", "lost", "reinitialised")
    if result.has_hand:
        assert np.all(np.isfinite(result.theta))
