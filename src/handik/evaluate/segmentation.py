"""How well segmentation finds the hand, scored against a scene's per-pixel labels.

A frame's outcome (:data:`OUTCOMES`), from the kept mask against the labels of
:mod:`handik.synthetic.scenes`:

- ``hand``: at least :data:`MIN_RECALL` of the visible hand pixels kept, and at least
  :data:`MIN_HAND_SHARE` of the kept pixels are hand (a little of the forearm is kept on purpose);
- ``fragment``: mostly hand, but less than :data:`MIN_RECALL` of it (a finger, a palm without
  its fingers);
- ``forearm``, ``other object``: the kept pixels are mostly arm, or mostly something else;
- ``missed``: no hand found in a frame that shows at least :data:`MIN_HAND_AREA_M2` of hand;
- ``too little hand``: less than that is visible (not scored);
- ``none``: no hand in the scene, and none found; ``false hand``: one reported there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handik.preprocess.segment import Segmentation
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.scenes import ARM, HAND, OTHER, SceneFrame

MIN_RECALL = 0.6
MIN_HAND_SHARE = 0.6
MIN_HAND_AREA_M2 = 20e-4  # 20 cm^2
OUTCOMES = ("hand", "fragment", "forearm", "other object", "missed", "too little hand", "none", "false hand")
SCORED = ("hand", "fragment", "forearm", "other object", "missed")


@dataclass(frozen=True)
class SegmentationScore:
    """One frame: its ``outcome``, the segmentation's ``reason``, the visible hand area (cm^2),
    the share of the hand's pixels kept (``recall``) and the shares of the kept pixels that are
    hand, arm and other."""

    outcome: str
    reason: str
    hand_area_cm2: float
    recall: float
    hand_share: float
    arm_share: float
    other_share: float


def score(segmentation: Segmentation, frame: SceneFrame, camera: CameraIntrinsics) -> SegmentationScore:
    """The outcome of ``segmentation`` on a rendered scene ``frame``."""
    hand = frame.labels == HAND
    kept = segmentation.mask & (frame.depth_m > 0)
    n_kept = max(int(kept.sum()), 1)
    recall = float((kept & hand).sum() / max(int(hand.sum()), 1))
    shares = [float((kept & (frame.labels == label)).sum() / n_kept) for label in (HAND, ARM, OTHER)]
    area = frame.hand_area_m2(camera)
    if frame.theta is None:
        outcome = "false hand" if segmentation.found else "none"
    elif area < MIN_HAND_AREA_M2:
        outcome = "too little hand"
    elif not segmentation.found:
        outcome = "missed"
    elif shares[0] < MIN_HAND_SHARE:
        outcome = "forearm" if shares[1] >= shares[2] else "other object"
    elif recall < MIN_RECALL:
        outcome = "fragment"
    else:
        outcome = "hand"
    return SegmentationScore(outcome, segmentation.reason, area * 1e4, recall, *shares)


def outcome_counts(scores: list[SegmentationScore]) -> dict[str, int]:
    """How many frames had each outcome (:data:`OUTCOMES` order, zeros left out)."""
    counts = {o: sum(s.outcome == o for s in scores) for o in OUTCOMES}
    return {o: n for o, n in counts.items() if n}


def hand_rate(scores: list[SegmentationScore]) -> float:
    """The share of scored frames (enough hand visible) whose outcome is ``hand`` (NaN if none)."""
    scored = [s for s in scores if s.outcome in SCORED]
    return float(np.mean([s.outcome == "hand" for s in scored])) if scored else float("nan")
