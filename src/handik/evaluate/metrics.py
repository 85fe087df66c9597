"""Tracking error metrics: the paper's two and the standard hand-pose ones.

- joint-angle error (degrees): mean absolute difference over the 20 posture angles;
- constraint error (mm): mean distance from the sensor points to their corresponding (closest)
  points on the fitted model surface;
- joint-position error (mm): mean Euclidean distance over the 21 keypoints;
- the fraction of frames whose worst keypoint is within 20, 30, 40 mm.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from handik.hand.keypoints import keypoints
from handik.hand.layout import N_POSE
from handik.hand.model import HandModel

THRESHOLDS_MM = (20.0, 30.0, 40.0)


def joint_angle_error_deg(theta: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Mean absolute posture-angle error (degrees) per frame; (..., 26) x2 -> (...)."""
    return np.rad2deg(np.abs(np.asarray(theta)[..., N_POSE:] - np.asarray(truth)[..., N_POSE:]).mean(axis=-1))


def keypoint_errors_mm(model: HandModel, theta: np.ndarray, truth: np.ndarray, truth_model: HandModel | None = None):
    """Per-keypoint distances (mm), (..., 21), between the fitted and true hands."""
    fitted = keypoints(model, theta)
    actual = keypoints(truth_model or model, truth)
    return np.linalg.norm(fitted - actual, axis=-1) * 1e3


@dataclass(frozen=True)
class ErrorSummary:
    """Sequence-level errors (means over the frames evaluated)."""

    frames: int
    joint_error_deg: float
    constraint_error_mm: float
    joint_position_error_mm: float
    within_20mm: float
    within_30mm: float
    within_40mm: float

    def to_dict(self) -> dict:
        return asdict(self)


def summarise(
    model: HandModel,
    theta: np.ndarray,
    truth: np.ndarray,
    constraint_error_mm: np.ndarray,
    truth_model: HandModel | None = None,
) -> ErrorSummary:
    """Errors of fitted ``theta`` (n, 26) against ``truth`` (n, 26) with per-frame constraint errors (n,)."""
    theta = np.atleast_2d(theta)
    truth = np.atleast_2d(truth)
    kp = keypoint_errors_mm(model, theta, truth, truth_model)
    worst = kp.max(axis=-1)
    within = [float(np.mean(worst <= t)) for t in THRESHOLDS_MM]
    return ErrorSummary(
        frames=len(theta),
        joint_error_deg=float(joint_angle_error_deg(theta, truth).mean()),
        constraint_error_mm=float(np.mean(constraint_error_mm)),
        joint_position_error_mm=float(kp.mean()),
        within_20mm=within[0],
        within_30mm=within[1],
        within_40mm=within[2],
    )
