"""Recovery experiments: a hand that leaves the view and comes back elsewhere.

:func:`leave_and_return` turns a ground-truth motion into one in which the hand leaves the
view for ``gap`` frames and returns moved and turned; :func:`frames_to_reacquire` counts the
frames after the return until the tracker is back at its normal accuracy, measured against a
run that saw the same motion without the gap.
"""

from __future__ import annotations

import numpy as np

from handik.evaluate.experiments import PreparedFrames
from handik.geometry.rotations import matrix_to_rotvec, rotvec_to_matrix
from handik.preprocess.segment import Segmentation
from handik.tracker import FrameResult, Tracker


def _min_jerk(tau: np.ndarray) -> np.ndarray:
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def leave_and_return(
    truth: np.ndarray,
    leave: int,
    gap: int,
    offset_m=(0.06, -0.03, 0.04),
    rotation_rad=(0.0, 0.3, 0.5),
) -> tuple[np.ndarray, np.ndarray]:
    """A motion in which the hand is out of view for frames ``leave .. leave + gap - 1``.

    Parameters
    ----------
    truth : ndarray, shape (n, 26)
        The motion (for example a scenario's ``theta``).
    leave, gap : int
        First hidden frame and number of hidden frames.
    offset_m : (3,), rotation_rad : (3,)
        Where the hand comes back: from frame ``leave + gap`` on every pose is moved by
        ``offset_m`` (camera frame) and turned about its wrist by the rotation vector
        ``rotation_rad`` (camera frame). During the hidden frames the move is blended in with
        minimum-jerk timing, so a run without the gap sees one continuous motion.

    Returns
    -------
    theta : ndarray, shape (n, 26)
    visible : ndarray of bool, shape (n,)
        False on the hidden frames.
    """
    theta = np.array(truth, dtype=np.float64)
    n = len(theta)
    if not 0 < leave < leave + gap < n:
        raise ValueError(f"the gap {leave}..{leave + gap - 1} must lie inside the {n} frames")
    blend = np.ones(n)
    blend[:leave] = 0.0
    blend[leave : leave + gap] = _min_jerk(np.arange(1, gap + 1) / (gap + 1))
    offset = np.asarray(offset_m, dtype=np.float64)
    rotation = np.asarray(rotation_rad, dtype=np.float64)
    for i in range(leave, n):
        theta[i, 0:3] += blend[i] * offset
        theta[i, 3:6] = matrix_to_rotvec(rotvec_to_matrix(blend[i] * rotation) @ rotvec_to_matrix(theta[i, 3:6]))
    visible = np.ones(n, dtype=bool)
    visible[leave : leave + gap] = False
    return theta, visible


def frames_to_reacquire(
    error: np.ndarray,
    reference: np.ndarray,
    start: int,
    tolerance: float = 1.0,
    relative: float = 0.1,
) -> int | None:
    """Frames after ``start`` (the first frame back) until the per-frame error stays within
    ``max(tolerance, relative * reference)`` of ``reference`` for every later frame.

    Parameters
    ----------
    error, reference : ndarray, shape (n,)
        Per-frame errors (for example joint-angle errors in degrees, or joint-position errors
        in mm, with ``tolerance`` in the same unit) of the run with the gap and of a run that
        saw the same motion without it.
    start : int
        The first frame back in view.

    Returns
    -------
    int or None
        0 when the first frame back is already within tolerance; None when the run never gets
        back within it for good.
    """
    error = np.asarray(error, dtype=np.float64)[start:]
    reference = np.asarray(reference, dtype=np.float64)[start:]
    within = error <= reference + np.maximum(tolerance, relative * reference)
    bad = np.flatnonzero(~within)
    if len(bad) == 0:
        return 0
    if bad[-1] == len(error) - 1:
        return None
    return int(bad[-1] + 1)


def track_prepared(tracker: Tracker, frames: PreparedFrames, visible: np.ndarray | None = None) -> list[FrameResult]:
    """Track prepared frames (see :func:`handik.evaluate.experiments.prepare_synthetic`); a frame
    that is not ``visible`` (n,) bool is a frame without a hand for the tracker."""
    segmentations = frames.segmentations
    if visible is not None:
        hidden = Segmentation("out of view", np.zeros(frames.depth[0].shape, dtype=bool))
        segmentations = [s if seen else hidden for s, seen in zip(segmentations, visible, strict=True)]
    return list(tracker.track(segmentations))
