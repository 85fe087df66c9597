"""Tracking the shared SR305 sequences as given (every 20th frame of a recording: fast motion),
judged by the real data alone: no ground truth exists for them."""

import numpy as np
import pytest

from handik.hand.keypoints import keypoints
from handik.sensor.recording import Recording
from handik.solve.initialise import initialise
from handik.synergy.pca import SynergyModel
from handik.tracker import Tracker, TrackerConfig
from handik.tracker.monitor import inconsistent_keypoints

# spread-fingers: 89 % of the keypoints consistent. Two causes
# (benchmarks/free_space_keypoints.py, docs/model_to_data.md): the default hand's thumb is
# longer than the user's (its tip lies over the palm, 31-57 mm in front of it, frames 2-6), and
# fingers curled towards the camera are fitted straight (their tips beyond the mask, frames 1,
# 4, 5, 7, 9).
_PROPORTIONS = pytest.mark.xfail(strict=True, reason="the default hand's thumb is longer than the user's")


# the hand calibrated on the sequence itself (handik calibrate: the scale with the model-to-data
# terms, then the 17 proportions, the points' distances by the Huber loss): open-hand 95.2 %
# (the default hand 96.4 %), spread-fingers 90.0 % (89.2 %). The scale is right (spread-fingers
# 1.000), but there the proportions' fit still lengthens the fingers to the 1.3 bound
# (docs/model_to_data.md).
_CALIBRATED = pytest.mark.xfail(strict=True, reason="the proportions' fit lengthens the fingers on real frames")


def _track_and_judge(model, rec, name):
    """Track ``rec`` with ``model`` (full DoF, the fit monitor on): each frame's data distance
    minus a from-scratch fit's (mm) and the share of keypoints consistent with free space."""
    tracker = Tracker(model, rec.camera, config=TrackerConfig(method="full"))
    inconsistent, gaps = [], []
    for result, frame in zip(tracker.track(rec.depth(i) for i in range(len(rec))), range(len(rec)), strict=True):
        assert result.has_hand, (frame, result.status, result.reason)
        scratch = initialise(tracker.initialiser, result.points, SynergyModel.default().mean_).fit
        gaps.append(result.constraint_error_mm - scratch.mean_distance_m * 1e3)
        depth = rec.depth(frame)
        inconsistent.extend(inconsistent_keypoints(keypoints(model, result.theta), depth, rec.camera))
    print(name, "data distance minus the from-scratch fit's (mm):", np.round(gaps, 2))
    print(name, f"keypoints consistent: {1 - np.mean(inconsistent):.1%}")
    return np.array(gaps), 1 - float(np.mean(inconsistent))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sr305-open-hand", pytest.param("sr305-spread-fingers", marks=_PROPORTIONS)])
def test_sr305_sequences_are_tracked_as_well_as_fitted_from_scratch(model, shared_data, name):
    """Every frame tracked (full DoF, the fit monitor on), each frame's mean data distance
    within 1 mm of a from-scratch fit of that frame's points, and >= 95 % of the tracked
    keypoints consistent with free space (nothing measured within 3 px, or only more than
    20 mm behind the keypoint, is inconsistent)."""
    gaps, consistent = _track_and_judge(model, Recording(shared_data / "depth" / name), name)
    assert gaps.max() < 1.0
    assert consistent >= 0.95


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sr305-open-hand", pytest.param("sr305-spread-fingers", marks=_CALIBRATED)])
def test_sr305_sequences_tracked_with_the_hand_calibrated_on_them(shared_data, name):
    """The same checks with the hand ``handik calibrate`` fits to the sequence (10 frames)."""
    from handik.run.calibrate import calibrate_hand
    from handik.sensor.sources import open_source

    path = shared_data / "depth" / name
    with open_source(path) as source:
        hand = calibrate_hand(source).model
    gaps, consistent = _track_and_judge(hand, Recording(path), name)
    assert gaps.max() < 1.0
    assert consistent >= 0.95


@pytest.mark.parametrize("name", ["sr305-open-hand", "sr305-spread-fingers"])
def test_sr305_frames_segment_the_raised_hand_not_the_head(shared_data, name):
    """The same hand in every frame: the segmented points' centre within 15 cm of the
    sequence's median centre (in spread-fingers the person's head, behind and beside the hand,
    was taken for it in frames 1 and 7: its body object's nearest surface, the other arm at
    the border, is nearer than the hand)."""
    from handik.preprocess.segment import segment_hand

    rec = Recording(shared_data / "depth" / name)
    centres = np.array([segment_hand(rec.depth(i), rec.camera).points.mean(axis=0) for i in range(len(rec))])
    off = np.linalg.norm(centres - np.median(centres, axis=0), axis=1)
    assert off.max() < 0.15, np.round(off, 3)
