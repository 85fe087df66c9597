"""Which hand: the handedness check's votes, --hand left/right/auto on a left and a right hand."""

from collections import Counter

import numpy as np
import pytest

from handik.hand.model import HandModel
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import scenario
from handik.tracker import Status, Tracker, TrackerConfig
from handik.tracker.handedness import HandEvidence, other_hand
from handik.tracker.monitor import FitCheck

FRAMES = 12


def _check(score: float, passed: bool = True) -> FitCheck:
    return FitCheck(score, 0.0, 0.5, 100, 100, passed)


def test_votes_count_frames_where_a_fit_passed_and_a_hand_won_by_the_margin():
    evidence = HandEvidence(evidence_frames=3, max_frames=5, margin=0.01)
    evidence.open_window()
    assert evidence.open and evidence.leader() is None
    evidence.add({"right": _check(0.30, False), "left": _check(0.40, False)})  # both failed: no evidence
    assert evidence.judged == 0 and evidence.leader() is None
    evidence.add({"right": _check(0.05), "left": _check(0.055)})  # within the margin: judged, no vote
    assert evidence.judged == 1 and evidence.votes == {"right": 0, "left": 0} and evidence.leader() is None
    evidence.add({"right": _check(0.60, False), "left": _check(0.02)})  # one passed: a vote for it
    # a big loss counts as one vote, no more (a failed search from scratch must not outweigh)
    assert evidence.votes == {"right": 0, "left": 1} and evidence.leader() == "left"
    evidence.add({"right": _check(0.03), "left": _check(0.05)})
    assert evidence.votes == {"right": 1, "left": 1} and evidence.leader() is None and not evidence.open
    assert "1 of 3 frames judged" in evidence.describe("left")
    evidence.open_window()  # the votes add up over windows ...
    for _ in range(5):  # ... and a window with no evidence closes after max_frames
        assert evidence.open
        evidence.add({"right": None, "left": _check(0.01)})
    assert not evidence.open and evidence.votes == {"right": 1, "left": 1}
    evidence.reset()  # the hand left the view: the votes start again
    assert evidence.votes == {"right": 0, "left": 0} and evidence.judged == 0
    assert other_hand("right") == "left" and other_hand("left") == "right"


def test_settings_are_checked():
    with pytest.raises(ValueError, match="hand must be one of right, left, auto"):
        TrackerConfig(hand="both")
    with pytest.raises(ValueError, match="needs the monitor"):
        TrackerConfig(hand="auto", monitor=None)
    with pytest.raises(ValueError, match="hand_window_frames at least as many"):
        TrackerConfig(hand_evidence_frames=5, hand_window_frames=4)


@pytest.fixture(scope="module")
def sequences():
    """The first frames of the single-finger scenario, rendered with a left and a right hand."""
    camera = CameraIntrinsics.default()
    out = {}
    for hand in ("left", "right"):
        model = HandModel.default(hand)
        truth = scenario("single-finger", model).theta[:FRAMES]
        rng = np.random.default_rng(0)
        out[hand] = truth, [SensorNoise().apply(render_hand(model, t, camera), camera, rng) for t in truth]
    return camera, out


def _track(camera, depth, hand, model=None):
    tracker = Tracker(model or HandModel.default(), camera, config=TrackerConfig(hand=hand))
    return tracker, list(tracker.track(depth))


def test_a_right_hand_model_on_a_left_hand_is_never_ok(sequences):
    """A left hand tracked with --hand right: the right model explains most of its points
    (turned over), but the check finds the left hand better on the first frames, and no frame
    is ok; the reason says which hand fits."""
    camera, frames = sequences
    tracker, results = _track(camera, frames["left"][1], "right")
    assert {r.hand for r in results} == {"right"} and tracker.model.handedness == "right"
    assert not any(r.status == Status.OK for r in results), Counter(r.status.value for r in results)
    assert all("a left hand fits better" in r.reason for r in results[2:])
    assert tracker.hand_evidence.leader() == "left"


def test_auto_picks_the_hand_in_view(sequences, model):
    """--hand auto on the left hand tracks it as a left hand, as --hand left does, frame for frame;
    on the right hand it keeps the right; a left model given with hand right is mirrored."""
    camera, frames = sequences
    for hand in ("left", "right"):
        tracker, results = _track(camera, frames[hand][1], "auto")
        assert [r.hand for r in results] == [hand] * FRAMES and tracker.model.handedness == hand
        assert sum(r.status == Status.OK for r in results) >= FRAMES - 3, Counter(r.status.value for r in results)
        assert not any("hand fits better" in r.reason for r in results)
        _, fixed = _track(camera, frames[hand][1], hand)
        np.testing.assert_allclose([r.theta for r in results], [r.theta for r in fixed], atol=1e-9)
    tracker, results = _track(camera, frames["right"][1], "right", model=HandModel.default("left"))
    assert tracker.model.handedness == "right" and not any(r.status == Status.SUSPECT for r in results[1:])


def test_a_hand_back_in_view_is_checked_again(sequences):
    """A left hand leaves the view of a run that started on a right hand and a left hand comes
    back: auto re-checks on the frame it returns and tracks the left hand from there."""
    camera, frames = sequences
    empty = np.zeros_like(frames["right"][1][0])
    depth = frames["right"][1][:6] + [empty] * 3 + frames["left"][1][:6]
    _, results = _track(camera, depth, "auto")
    assert [r.hand for r in results[:6]] == ["right"] * 6
    assert [r.status for r in results[6:9]] == [Status.NO_HAND] * 3
    assert [r.hand for r in results[9:]] == ["left"] * 6


@pytest.mark.parametrize("method", ["adaptive", "pca-refine"])
def test_a_hard_subspace_estimate_is_not_outvoted_by_the_other_hands_search(method):
    """The benchmark's open hand from the front is nearly mirror-symmetric, and a hard subspace
    estimate fits it a little worse than the mirrored hand's full-DoF search does: the vote
    compares each hand's best fit (the estimate or its full-DoF refinement), so the right hand
    in view is not reported ``suspect`` as a left hand (every frame from the 3rd was, before)."""
    from handik.bench.track import benchmark_frames

    camera = CameraIntrinsics.default(320, 240)
    model = HandModel.default()
    truth, frames = benchmark_frames(camera, 8, model)
    tracker = Tracker(model, camera, config=TrackerConfig(method=method, n_points=512), initial_theta=truth[0])
    results = list(tracker.track(frames))
    assert not any("hand fits better" in r.reason for r in results), [r.reason for r in results]
    assert tracker.hand_evidence.leader() != "left"
