"""What the tracker makes of a frame: its :class:`Status` and :class:`FrameResult`."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from handik.tracker.monitor import FitCheck
from handik.tracker.visibility import Visibility


class Status(str, Enum):
    """What the tracker made of a frame (the ``status`` column of every output)."""

    OK = "ok"  # tracked from the previous frame, and the fit monitor passed it
    INITIALISED = "initialised"  # fitted from scratch: the first frame without a given pose
    REINITIALISED = "reinitialised"  # fitted by the search: back after frames without a hand, or it looked lost
    LOST = "lost"  # it looked lost and the search did no better (without the fit monitor)
    SUSPECT = "suspect"  # the fit monitor failed it, and the search found nothing it prefers
    NO_HAND = "no-hand"  # segmentation found no hand; the estimate is kept
    SKIPPED = "skipped"  # the frame could not be read; the reason names the file

    def __str__(self) -> str:
        return self.value

    @property
    def has_hand(self) -> bool:
        """Whether a frame of this status was fitted."""
        return self in (Status.OK, Status.INITIALISED, Status.REINITIALISED, Status.LOST, Status.SUSPECT)

    @property
    def trusted(self) -> bool:
        """Whether a frame of this status was fitted and not doubted (not ``lost`` or ``suspect``)."""
        return self in (Status.OK, Status.INITIALISED, Status.REINITIALISED)


@dataclass
class FrameResult:
    """What the tracker made of one frame.

    Attributes
    ----------
    theta : ndarray, shape (26,)
        The estimate (the previous one again when there is no hand; NaN before the first).
    status : Status
    reason : str
        Why a frame is not ``ok`` (and, on the frame that calibrated the hand size, the scale).
    check : FitCheck or None
        The fit monitor's verdict on the frame's fit (None without a hand, or without the
        monitor).
    constraint_error_mm : float
        Mean distance from the target points to the fitted model surface (NaN without a hand).
    iterations : int
        Gauss-Newton iterations of the frame (tracking and refinement).
    timings_ms : dict
        Milliseconds per stage: ``segment``, ``track``, ``refine``, ``adapt`` (and
        ``calibrate`` on the frame that calibrated the hand size).
    n_points : int
    refined_theta : ndarray, shape (26,), or None
        The full-DoF refinement (``pca-refine``, ``adaptive``).
    adapted : bool
        Whether the refined posture entered the adaptive model's buffer.
    frame : int
        The frame's index in its source, 0, 1, 2, ... (set by :meth:`Tracker.track`; -1
        otherwise).
    source_frame : int
        The frame as its source names it (:attr:`handik.sensor.frames.Frame.source_frame`: a
        recording folder's file number; else the index; set by :meth:`Tracker.track`, -1
        otherwise).
    points : ndarray, shape (k, 3), or None
        The target points fitted (camera frame, m; set by :meth:`Tracker.track`).
    hand : str
        ``"right"`` or ``"left"``: the hand model the frame was tracked with (``""`` where
        not set by the tracker).
    visibility : Visibility or None
        Per part of the hand and per keypoint, what the camera saw of the fit and whether the
        monitor trusts it (:mod:`handik.tracker.visibility`; None without a hand or an image,
        or with ``TrackerConfig.visibility`` off).
    """

    theta: np.ndarray
    status: Status
    reason: str = ""
    constraint_error_mm: float = float("nan")
    iterations: int = 0
    timings_ms: dict = field(default_factory=dict)
    n_points: int = 0
    refined_theta: np.ndarray | None = None
    adapted: bool = False
    frame: int = -1
    source_frame: int = -1
    points: np.ndarray | None = field(default=None, repr=False)
    check: FitCheck | None = None
    hand: str = ""
    visibility: Visibility | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self.status = Status(self.status)  # also from its string, "ok"

    @property
    def has_hand(self) -> bool:
        """Whether the frame was fitted (``ok``, ``initialised``, ``reinitialised``, ``lost`` or ``suspect``)."""
        return self.status.has_hand
