"""Frames and frame sources: what every input delivers, one frame at a time.

A :class:`FrameSource` (a recording folder, a ``.npz`` stack, a RealSense recording or camera;
see :mod:`handik.sensor.sources`) yields :class:`Frame` objects. A frame that cannot be read
does not end the iteration: its ``depth`` is the ``ValueError`` saying why (naming the file or
frame), so the caller can report it and go on.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

import numpy as np

from handik.hand.layout import N_PARAMS, PARAM_NAMES, implausible
from handik.sensor.camera import CameraIntrinsics

REALSENSE_SCHEME = "realsense://"


class Frame(NamedTuple):
    """One frame of a :class:`FrameSource`.

    Attributes
    ----------
    index : int
        0, 1, 2, ... in the order the source delivers frames (the row of the ground truth).
    depth : ndarray, shape (H, W), or ValueError
        Metric depth (float64 metres, 0 = no measurement), or the error that made the frame
        unreadable.
    colour : ndarray of uint8, shape (H, W, 3), or None
        Colour registered to the depth image, where the source has one.
    timestamp_s : float or None
        Capture time in seconds (the device's clock for RealSense), where the source has one.
    mask : ndarray of bool, shape (H, W), or None
        The hand's pixels, where the source provides them (a recording folder's ``mask/``);
        segmentation then looks only there.
    number : int or None
        The source's own number of the frame, where it numbers its frames: the number in a
        recording folder's file name (``120.png``: 120), a RealSense frame counter. None: the
        source has none (see :attr:`source_frame`).
    """

    index: int
    depth: np.ndarray | ValueError
    colour: np.ndarray | None = None
    timestamp_s: float | None = None
    mask: np.ndarray | None = None
    number: int | None = None

    @property
    def ok(self) -> bool:
        return not isinstance(self.depth, ValueError)

    @property
    def source_frame(self) -> int:
        """The frame as its source names it (the ``frame`` column of every output): its
        :attr:`number`, else its :attr:`index`."""
        return self.index if self.number is None else self.number


class FrameSource:
    """Base class of the frame sources; use as a context manager or call :meth:`close`.

    Attributes
    ----------
    name : str
        What the source is, for messages and summaries (a path or a ``realsense://`` URL).
    kind : str
        ``folder``, ``npz``, ``realsense-playback`` or ``realsense-camera``.
    camera : CameraIntrinsics
        The depth camera, with its depth unit.
    length : int or None
        Number of frames, None where it is not known in advance (a live camera).
    ground_truth : ndarray, shape (length, 26), or None
    is_live : bool
        True for a camera: frames arrive in real time and the stream has no end.
    fps : float or None
        Frame rate, where the source knows it (a RealSense stream's, an ``.npz``'s timestamps).
    """

    name: str = ""
    kind: str = ""
    camera: CameraIntrinsics
    length: int | None = None
    ground_truth: np.ndarray | None = None
    is_live: bool = False
    fps: float | None = None

    def __iter__(self) -> Iterator[Frame]:
        raise NotImplementedError

    def close(self) -> None:
        """Release files and devices (idempotent)."""

    def attach_ground_truth(self, theta: np.ndarray, source: str = "ground truth") -> None:
        """Use ``theta`` (n, 26) as the ground truth; ``n`` must match a known length, and every
        value be a plausible pose (:func:`handik.hand.layout.implausible`)."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.ndim != 2 or theta.shape[1] != N_PARAMS:
            raise ValueError(f"{source}: ground truth must have shape (n, {N_PARAMS}), got {theta.shape}")
        if self.length is not None and len(theta) != self.length:
            raise ValueError(f"{source}: {len(theta)} ground-truth rows for {self.length} frames of {self.name}")
        bad = implausible(theta)
        if bad is not None:
            row, column, why = bad
            raise ValueError(f"{source}: ground truth row {row}, {PARAM_NAMES[column]}: {why}")
        self.ground_truth = theta

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def check_depth(depth_m: np.ndarray, camera: CameraIntrinsics, where: str) -> np.ndarray:
    """``depth_m`` (H, W) as float64 metres, or ``ValueError`` naming ``where`` and the problem.

    Shape must match the intrinsics; NaN counts as no measurement (0), infinite or negative
    values make the frame unreadable (they are not a sensor's output).
    """
    depth = np.asarray(depth_m, dtype=np.float64)
    if depth.shape != (camera.height, camera.width):
        raise ValueError(
            f"{where}: depth image has shape {depth.shape}, the intrinsics say ({camera.height}, {camera.width})"
        )
    if np.isinf(depth).any():
        raise ValueError(f"{where}: depth contains infinite values")
    if (depth < 0).any():
        raise ValueError(f"{where}: depth contains negative values")
    return np.nan_to_num(depth, nan=0.0)
