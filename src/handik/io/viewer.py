"""Live viewer and recordings of a tracking run with rerun (optional: the ``viewer`` extra, :mod:`handik.extras`).

Each frame logs, on the ``frame`` timeline (and the ``time`` timeline when a timestamp is given):

=============================  =========================================================================
entity                         what
=============================  =========================================================================
``world``                      view coordinates of the camera frame (static): x right, y down, z forward
``world/camera``               the pinhole camera (static, re-logged when the intrinsics change)
``world/camera/depth``         the depth image (``rr.DepthImage``, uint16 millimetres, ``meter=1000``)
``world/points``               the segmented target points (``rr.Points3D``, metres)
``world/hand/capsules``        the fitted capsules (``rr.Capsules3D``), coloured by digit
``world/hand/keypoints``       the 21 keypoints (``rr.Points3D``, names as hover labels)
``world/hand/skeleton``        the keypoint skeleton, one line strip per digit (``rr.LineStrips3D``)
``joint_angles_deg/<digit>``   the digit's four posture angles in degrees (``rr.Scalars``), one plot
                               per digit, series named as in the CSV columns
``constraint_error_mm``        the fit's mean point distance, when given (``rr.Scalars``)
``status``                     the frame's status (``rr.TextLog``; ``WARN`` unless ok or initialised)
=============================  =========================================================================

Everything is in the camera frame (metres), which is also rerun's world here. A frame without
a hand (non-finite ``theta``) clears ``world/hand`` and leaves a gap in the angle curves; a
frame without depth or points (``None``) clears those entities, so the viewer never shows
stale data as current.

Depth is logged as uint16 millimetres rather than float32 metres: half the size in a
recording, and a millimetre is below the noise of the depth cameras this tracks from.

A saved recording (``save_path``) is written as the run goes; :meth:`RerunViewer.close` writes
the file's footer. A killed run leaves the chunks written so far, which rerun's reader streams
(``rr.chunk.RrdReader(path).stream()``) without the footer.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from pathlib import Path

import numpy as np

from handik.extras import MissingExtra, require
from handik.hand.keypoints import keypoints as hand_keypoints
from handik.hand.kinematics import capsules as hand_capsules
from handik.hand.layout import FINGERS, KEYPOINT_NAMES, N_PARAMS, POSTURE, POSTURE_NAMES
from handik.hand.model import HandModel

# One colour per digit (thumb .. pinky), and grey for the palm and forearm.
_DIGIT_COLOURS = np.array(
    [[230, 97, 1], [253, 184, 99], [94, 160, 60], [91, 155, 213], [153, 112, 171]], dtype=np.uint8
)
_PALM_COLOUR = np.array([180, 180, 180], dtype=np.uint8)
_POINTS_COLOUR = np.array([120, 200, 255], dtype=np.uint8)
_OK_STATUSES = ("ok", "initialised")


class ViewerUnavailableError(MissingExtra):
    """rerun-sdk is not installed. Also a ``ValueError`` so that the CLI reports it as one line."""


def import_rerun():
    """The ``rerun`` module, or :class:`ViewerUnavailableError` naming the install command of the
    ``viewer`` extra (``handik track`` checks it so before it creates any output)."""
    return require("viewer", "the viewer", error=ViewerUnavailableError)


class RerunViewer:
    """Streams a tracking run to a rerun viewer and/or records it to an ``.rrd`` file.

    Parameters
    ----------
    spawn : bool
        Start a rerun viewer process (the ``rerun`` executable that rerun-sdk installs) and
        stream to it.
    save_path : str or Path, optional
        Record everything to this ``.rrd`` file (overwritten), readable with ``rerun FILE`` or
        ``rr.chunk.RrdReader``.
    model : HandModel, optional
        Default hand model for :meth:`log_frame` (the default hand if omitted).
    application_id : str
        The rerun application id the viewer groups recordings by.
    port : int
        Port of the spawned viewer.

    Raises
    ------
    ViewerUnavailableError
        rerun-sdk is not installed (the message names the ``viewer`` extra's install command).
    ValueError
        Neither ``spawn`` nor ``save_path`` given, or ``spawn`` on a Linux machine without a
        display (the viewer could not open a window; save a recording and open it elsewhere).
    """

    def __init__(
        self,
        spawn: bool = False,
        save_path: str | Path | None = None,
        *,
        model: HandModel | None = None,
        application_id: str = "handik",
        port: int = 9876,
    ) -> None:
        if not spawn and save_path is None:
            raise ValueError("RerunViewer needs spawn=True or a save_path (or both)")
        if spawn and not _has_display():
            # without this check the spawned viewer dies and rerun retries its connection for seconds
            raise ValueError(
                "the rerun viewer needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
                "record to a file instead and open it with `rerun FILE` where there is one"
            )
        rr = import_rerun()
        self._rr = rr
        self.model = model or HandModel.default()
        self.save_path = None if save_path is None else Path(save_path)
        if self.save_path is not None and not self.save_path.parent.is_dir():
            raise ValueError(f"{self.save_path}: no such folder to save the rerun recording in")
        if self.save_path is not None and not os.access(self.save_path.parent, os.W_OK):
            raise ValueError(f"{self.save_path}: cannot write the rerun recording (the folder is read-only)")
        self._stream = rr.RecordingStream(application_id)
        if spawn and self.save_path is not None:
            self._stream.spawn(port=port, connect=False)
            self._stream.set_sinks(rr.GrpcSink(f"rerun+http://127.0.0.1:{port}/proxy"), rr.FileSink(self.save_path))
        elif spawn:
            self._stream.spawn(port=port, connect=True)
        else:
            try:
                self._stream.save(self.save_path)
            except RuntimeError as exc:  # rerun's own error (a read-only folder or file system)
                raise ValueError(f"{self.save_path}: cannot write the rerun recording ({exc})") from None
        self._camera = None
        self._closed = False
        self._log_static()

    # -- per frame ----------------------------------------------------------------------------

    def log_frame(
        self,
        index: int,
        depth_m: np.ndarray | None = None,
        camera=None,
        points: np.ndarray | None = None,
        model: HandModel | None = None,
        theta: np.ndarray | None = None,
        keypoints: np.ndarray | None = None,
        status: str = "",
        timestamp_s: float | None = None,
        constraint_error_mm: float = math.nan,
    ) -> None:
        """Log one frame.

        Parameters
        ----------
        index : int
            Frame number, the ``frame`` timeline.
        depth_m : ndarray, shape (H, W), optional
            Depth in metres; 0 or non-finite means no measurement.
        camera : CameraIntrinsics, optional
            The depth camera (``width, height, fx, fy, cx, cy``); logged once, again if it changes.
        points : ndarray, shape (k, 3), optional
            Segmented target points, camera frame (m).
        model : HandModel, optional
            The tracked hand (the viewer's model if omitted).
        theta : ndarray, shape (26,), optional
            The frame's estimate; not all finite (or None) means no hand.
        keypoints : ndarray, shape (21, 3), optional
            The 21 keypoints (m); computed from ``theta`` if omitted.
        status : str
            The frame's status (``ok``, ``lost``, ``no-hand``, ...).
        timestamp_s : float, optional
            Seconds since the start of the recording, the ``time`` timeline.
        constraint_error_mm : float
            The fit's mean point distance (mm); NaN logs nothing.
        """
        rr, stream = self._rr, self._stream
        model = model or self.model
        stream.set_time("frame", sequence=int(index))
        if timestamp_s is not None and math.isfinite(timestamp_s):
            stream.set_time("time", duration=float(timestamp_s))
        if camera is not None and camera != self._camera:
            self._log_camera(camera)
        if depth_m is None:
            stream.log("world/camera/depth", rr.Clear(recursive=False))
        else:
            stream.log("world/camera/depth", rr.DepthImage(_depth_mm(depth_m), meter=1000.0))
        if points is None:
            stream.log("world/points", rr.Clear(recursive=False))
        else:
            points = _as_points(points, "points")
            stream.log("world/points", rr.Points3D(points, radii=0.0015, colors=_POINTS_COLOUR))
        if theta is not None and np.asarray(theta).shape != (N_PARAMS,):
            raise ValueError(f"theta must have shape ({N_PARAMS},), got {np.asarray(theta).shape}")
        if theta is not None and np.all(np.isfinite(theta)):
            theta = np.asarray(theta, dtype=np.float64)
            self._log_hand(model, theta, keypoints)
            for f, finger in enumerate(FINGERS):
                angles = np.degrees(theta[POSTURE][4 * f : 4 * f + 4])
                stream.log(f"joint_angles_deg/{finger}", rr.Scalars(angles))
        else:
            stream.log("world/hand", rr.Clear(recursive=True))
        if math.isfinite(constraint_error_mm):
            stream.log("constraint_error_mm", rr.Scalars(float(constraint_error_mm)))
        if status:
            level = "INFO" if status in _OK_STATUSES else "WARN"
            stream.log("status", rr.TextLog(f"frame {index}: {status}", level=level))

    def close(self) -> None:
        """Flush everything to the sinks and finish the recording file.

        A viewer that went away (closed window) is warned about, not raised: the recording
        file, if any, is still finished.
        """
        if not self._closed:
            self._closed = True
            try:
                self._stream.flush(timeout_sec=5.0)
            except RuntimeError as exc:  # rerun reports a lost viewer connection this way
                warnings.warn(f"rerun viewer: {exc}", RuntimeWarning, stacklevel=2)
            self._stream.disconnect()

    def __enter__(self) -> RerunViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- helpers ------------------------------------------------------------------------------

    def _log_static(self) -> None:
        rr, stream = self._rr, self._stream
        stream.log("world", rr.ViewCoordinates.RDF, static=True)
        for f, finger in enumerate(FINGERS):
            names = [name[len(finger) + 1 :] for name in POSTURE_NAMES[4 * f : 4 * f + 4]]
            colours = np.clip(_DIGIT_COLOURS[f].astype(int) + np.array([[0], [-40], [40], [-80]]), 0, 255)
            stream.log(f"joint_angles_deg/{finger}", rr.SeriesLines(names=names, colors=colours), static=True)

    def _log_camera(self, camera) -> None:
        rr = self._rr
        self._camera = camera
        pinhole = rr.Pinhole(
            focal_length=[camera.fx, camera.fy],
            principal_point=[camera.cx, camera.cy],
            width=camera.width,
            height=camera.height,
            camera_xyz=rr.ViewCoordinates.RDF,
            image_plane_distance=0.1,  # metres: a small frustum that does not hide the hand
        )
        self._stream.log("world/camera", pinhole, static=True)

    def _log_hand(self, model: HandModel, theta: np.ndarray, keypoints: np.ndarray | None) -> None:
        rr, stream = self._rr, self._stream
        starts, ends, radii = hand_capsules(model, theta)
        axis = ends - starts
        lengths = np.linalg.norm(axis, axis=-1)
        colours = np.array([_segment_colour(name) for name in model.segment_names], dtype=np.uint8)
        stream.log(
            "world/hand/capsules",
            rr.Capsules3D(
                lengths=lengths, radii=radii, translations=starts, quaternions=_quaternions_z_to(axis), colors=colours
            ),
        )
        kp = hand_keypoints(model, theta) if keypoints is None else _as_points(keypoints, "keypoints")
        if kp.shape != (len(KEYPOINT_NAMES), 3):
            raise ValueError(f"keypoints must have shape ({len(KEYPOINT_NAMES)}, 3), got {kp.shape}")
        kp_colours = np.vstack([_PALM_COLOUR] + [np.tile(c, (4, 1)) for c in _DIGIT_COLOURS]).astype(np.uint8)
        stream.log(
            "world/hand/keypoints",
            rr.Points3D(kp, radii=0.003, colors=kp_colours, labels=list(KEYPOINT_NAMES), show_labels=False),
        )
        # wrist -> base -> ... -> tip for each digit (keypoints 1 + 4f .. 4 + 4f)
        strips = [np.vstack([kp[0], kp[1 + 4 * f : 5 + 4 * f]]) for f in range(len(FINGERS))]
        stream.log("world/hand/skeleton", rr.LineStrips3D(strips, radii=0.001, colors=_DIGIT_COLOURS))


def _has_display() -> bool:
    if not sys.platform.startswith("linux"):
        return True  # macOS and Windows always have a window server for a desktop session
    return any(os.environ.get(name) for name in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


def _segment_colour(name: str) -> np.ndarray:
    for f, finger in enumerate(FINGERS):
        if name.startswith(finger + "_"):
            return _DIGIT_COLOURS[f]
    return _PALM_COLOUR


def _quaternions_z_to(axis: np.ndarray) -> np.ndarray:
    """Unit quaternions (x, y, z, w) of the smallest rotations taking +z to each ``axis (S, 3)``.

    rerun's capsules run from their translation along +z; a zero-length axis keeps the identity.
    """
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    d = np.divide(axis, n, out=np.tile([0.0, 0.0, 1.0], (len(axis), 1)), where=n > 0)
    # q = (z x d, 1 + z . d), normalised: half the angle between z and d about their normal
    q = np.stack([-d[:, 1], d[:, 0], np.zeros(len(d)), 1.0 + d[:, 2]], axis=-1)
    opposite = q[:, 3] < 1e-9
    q[opposite] = [1.0, 0.0, 0.0, 0.0]  # d = -z: half a turn about x
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _depth_mm(depth_m: np.ndarray) -> np.ndarray:
    depth = np.asarray(depth_m, dtype=np.float64)
    if depth.ndim != 2:
        raise ValueError(f"depth_m must have shape (H, W), got {depth.shape}")
    # 0 is rerun's "no measurement", as in the recordings; beyond 65.535 m cannot be a hand
    valid = np.isfinite(depth) & (depth > 0) & (depth * 1000.0 < np.iinfo(np.uint16).max)
    return np.where(valid, np.round(np.where(valid, depth, 0.0) * 1000.0), 0.0).astype(np.uint16)


def _as_points(points: np.ndarray, name: str) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"{name} must have shape (k, 3), got {points.shape}")
    return points
