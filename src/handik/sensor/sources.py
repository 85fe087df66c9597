"""Frame sources: every input ``handik track`` reads, behind one small interface.

:func:`open_source` turns a spec into a :class:`FrameSource`:

- a recording folder (DESIGN.md format: depth PNGs, ``intrinsics.json``, optional
  ``ground_truth.csv`` and ``color/``), see :class:`FolderSource`;
- a ``.npz`` depth stack, see :class:`NpzSource` for the keys;
- a RealSense recording, ``*.db3`` (ROS 2 bag, librealsense >= 2.58) or ``*.bag`` (ROS 1 bag,
  older versions), played back frame by frame, see :class:`handik.sensor.realsense.RealSensePlayback`;
- ``realsense://`` (the first camera) or ``realsense://SERIAL``, optionally with
  ``?width=640&height=480&fps=30``: a live camera, see :class:`handik.sensor.realsense.RealSenseCamera`.

The RealSense sources need the optional ``pyrealsense2`` (the ``realsense`` extra), imported
only when such a source is opened (or checked, :func:`check_source`).

Iterating a source yields one :class:`handik.sensor.frames.Frame` per frame. A frame that
cannot be read does not end the iteration: its ``depth`` is the ``ValueError`` saying why
(naming the file or frame), so the caller can report it and go on.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from handik.files import check_regular, parse_json
from handik.io.pose_csv import read_theta_csv
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.frames import REALSENSE_SCHEME, Frame, FrameSource, check_depth
from handik.sensor.realsense import RealSenseCamera, RealSensePlayback, import_pyrealsense2
from handik.sensor.recording import INTRINSICS, Recording

REALSENSE_SUFFIXES = (".bag", ".db3")


# -- recording folders ------------------------------------------------------------------------


class FolderSource(FrameSource):
    """A recording folder (:class:`handik.sensor.recording.Recording`), read frame by frame;
    each frame's ``number`` is the one in its file's name (``120.png``: 120) where the names
    number the frames (:func:`handik.sensor.recording.file_numbers`)."""

    kind = "folder"

    def __init__(self, path: str | Path) -> None:
        self.recording = Recording(path)
        self.path = self.recording.path
        self.name = str(self.path)
        self.camera = self.recording.camera
        self.length = len(self.recording)
        self.ground_truth = self.recording.ground_truth

    def __iter__(self) -> Iterator[Frame]:
        numbers = self.recording.numbers
        for i in range(len(self.recording)):
            number = None if numbers is None else numbers[i]
            try:
                depth = check_depth(self.recording.depth(i), self.camera, str(self.recording.depth_files[i]))
                colour = self.recording.colour(i)
                mask = self.recording.mask(i)
            except ValueError as exc:  # the file names itself in the message
                yield Frame(i, exc, number=number)
                continue
            yield Frame(i, depth, colour, mask=mask, number=number)


# -- .npz depth stacks ------------------------------------------------------------------------


class NpzSource(FrameSource):
    """A stack of depth frames in one ``.npz`` file (``numpy.savez``; see :func:`write_npz`).

    Keys
    ----
    depth : (n, H, W)
        Unsigned or signed integers: raw counts in units of ``depth_unit_m`` (0 = no
        measurement, 0..65535); floats: metres (0 or NaN = no measurement).
    intrinsics : str, optional
        A JSON object with ``width, height, fx, fy, cx, cy, depth_unit_m`` (as ``intrinsics.json``).
    fx, fy, cx, cy : scalars
        Used where there is no ``intrinsics`` key; ``width`` and ``height`` default to the
        image size and must match it when given.
    depth_unit_m : scalar
        Metres per count; needed for integer depth, optional for float depth (default 0.001).
    ground_truth : (n, 26), optional
        Poses in the theta layout.
    color : (n, H, W, 3) uint8, optional
        Colour registered to the depth images.
    timestamps_s : (n,), optional
        Capture times in seconds.

    Files that do not follow this raise ``ValueError`` naming the file and the key.
    """

    kind = "npz"

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.name = str(self.path)
        if self.path.exists():
            check_regular(self.path, ".npz depth stack")  # np.load would wait for ever on a FIFO
        try:
            with np.load(self.path, allow_pickle=False) as data:
                arrays = {key: data[key] for key in data.files}
        except FileNotFoundError:
            raise ValueError(f"{self.path}: no such file") from None
        except (OSError, ValueError, EOFError) as exc:  # not a zip, truncated, pickled objects
            raise ValueError(f"{self.path}: cannot read .npz ({exc})") from exc
        except Exception as exc:  # zipfile.BadZipFile and other damage inside the archive
            raise ValueError(f"{self.path}: cannot read .npz ({type(exc).__name__}: {exc})") from exc
        if "depth" not in arrays:
            raise ValueError(f"{self.path}: no 'depth' array (keys: {', '.join(sorted(arrays)) or 'none'})")
        depth = arrays["depth"]
        if depth.ndim != 3 or depth.shape[0] == 0:
            raise ValueError(f"{self.path}: 'depth' must have shape (n, H, W) with n >= 1, got {depth.shape}")
        if depth.dtype.kind not in "uif":
            raise ValueError(f"{self.path}: 'depth' must hold integer counts or float metres, got {depth.dtype}")
        if depth.dtype.kind in "ui" and depth.size and (depth.min() < 0 or depth.max() > 65535):
            raise ValueError(f"{self.path}: integer 'depth' counts must lie in 0..65535")
        self._depth = depth
        self.camera = self._read_camera(arrays, depth)
        self.length = len(depth)
        if "ground_truth" in arrays:
            self.attach_ground_truth(_float_array(arrays["ground_truth"], self.path, "ground_truth"), f"{self.path}")
        colour = self._colour = arrays.get("color")
        if colour is not None and (colour.dtype != np.uint8 or colour.shape != (*depth.shape, 3)):
            raise ValueError(
                f"{self.path}: 'color' must be uint8 of shape {(*depth.shape, 3)}, got {colour.dtype} {colour.shape}"
            )
        self._timestamps = None
        if "timestamps_s" in arrays:
            self._timestamps = _float_array(arrays["timestamps_s"], self.path, "timestamps_s")
            if self._timestamps.shape != (self.length,):
                raise ValueError(
                    f"{self.path}: 'timestamps_s' must have shape ({self.length},), got {self._timestamps.shape}"
                )
            steps = np.diff(self._timestamps)
            if len(steps) and np.all(np.isfinite(steps)) and np.median(steps) > 0:
                self.fps = float(1.0 / np.median(steps))

    def _read_camera(self, arrays: dict, depth: np.ndarray) -> CameraIntrinsics:
        _, height, width = depth.shape
        if "intrinsics" in arrays:
            data = parse_json(str(arrays["intrinsics"]), str(self.path), "'intrinsics' as JSON")
            camera = CameraIntrinsics.from_dict(data, source=f"{self.path}: 'intrinsics'")
        else:
            missing = [k for k in ("fx", "fy", "cx", "cy") if k not in arrays]
            if depth.dtype.kind in "ui" and "depth_unit_m" not in arrays:
                missing.append("depth_unit_m")
            if missing:
                raise ValueError(f"{self.path}: no 'intrinsics' and no {', '.join(missing)}")
            values = {k: _scalar(arrays[k], self.path, k) for k in ("fx", "fy", "cx", "cy")}
            values["depth_unit_m"] = (
                _scalar(arrays["depth_unit_m"], self.path, "depth_unit_m") if "depth_unit_m" in arrays else 0.001
            )
            # not int() here: the intrinsics' own check names an infinite or fractional size
            values["width"] = _scalar(arrays["width"], self.path, "width") if "width" in arrays else width
            values["height"] = _scalar(arrays["height"], self.path, "height") if "height" in arrays else height
            camera = CameraIntrinsics.from_dict(values, source=str(self.path))
        if (camera.height, camera.width) != (height, width):
            raise ValueError(
                f"{self.path}: depth images are {width}x{height}, the intrinsics say {camera.width}x{camera.height}"
            )
        return camera

    def __iter__(self) -> Iterator[Frame]:
        for i in range(self.length):
            where = f"{self.path} frame {i}"
            raw = self._depth[i]
            try:
                depth = check_depth(self.camera.to_metres(raw) if raw.dtype.kind in "ui" else raw, self.camera, where)
            except ValueError as exc:
                yield Frame(i, exc)
                continue
            colour = None if self._colour is None else self._colour[i]
            timestamp = None if self._timestamps is None else float(self._timestamps[i])
            yield Frame(i, depth, colour, timestamp)


def _scalar(value: np.ndarray, path: Path, key: str) -> float:
    value = np.asarray(value)
    if value.shape != () or value.dtype.kind not in "uif":
        raise ValueError(f"{path}: '{key}' must be a number, got {value.dtype} of shape {value.shape}")
    return float(value)


def _float_array(value: np.ndarray, path: Path, key: str) -> np.ndarray:
    if value.dtype.kind not in "uif":
        raise ValueError(f"{path}: '{key}' must hold numbers, got {value.dtype}")
    return value.astype(np.float64)


def write_npz(
    path: str | Path,
    depth: np.ndarray,
    camera: CameraIntrinsics,
    ground_truth: np.ndarray | None = None,
    color: np.ndarray | None = None,
    timestamps_s: np.ndarray | None = None,
) -> None:
    """Write a depth stack that :class:`NpzSource` reads.

    Parameters
    ----------
    depth : ndarray, shape (n, H, W)
        uint16 counts in units of ``camera.depth_unit_m``, or float metres.
    ground_truth : ndarray, shape (n, 26), optional
    color : ndarray of uint8, shape (n, H, W, 3), optional
    timestamps_s : ndarray, shape (n,), optional
    """
    arrays = {"depth": np.asarray(depth), "intrinsics": np.array(json.dumps(camera.to_dict()))}
    for key, value in (("ground_truth", ground_truth), ("color", color), ("timestamps_s", timestamps_s)):
        if value is not None:
            arrays[key] = np.asarray(value)
    np.savez_compressed(path, **arrays)


# -- opening a spec ---------------------------------------------------------------------------


def _resolve(spec: str | Path) -> tuple[str, Path | str]:
    """``(kind, path)`` of ``spec``: kind ``camera``, ``folder``, ``npz`` or ``realsense`` (a
    recording); a ROS 2 bag folder resolves to its ``.db3``."""
    text = str(spec)
    if text.startswith(REALSENSE_SCHEME):
        return "camera", text
    path = Path(spec)
    if not path.exists():
        raise ValueError(f"{path}: no such file or folder")
    if path.is_dir():
        bags = sorted(path.glob("*.db3"))
        if not (path / INTRINSICS).exists() and len(bags) == 1:  # a ROS 2 bag folder (metadata.yaml + .db3)
            path = bags[0]
    if path.is_dir():
        return "folder", path
    if path.suffix.lower() == ".npz":
        return "npz", path
    if path.suffix.lower() in REALSENSE_SUFFIXES:
        return "realsense", path
    raise ValueError(
        f"{path}: not a recording folder, .npz depth stack, RealSense .bag/.db3 recording or {REALSENSE_SCHEME}"
    )


def check_source(spec: str | Path) -> None:
    """What :func:`open_source` would refuse before it reads anything, for a command to refuse
    before it creates any output: a ``ValueError`` where ``spec`` is no source, and
    :class:`handik.sensor.realsense.RealSenseUnavailable` where it needs pyrealsense2 (a camera,
    a RealSense recording) and that is not installed."""
    if _resolve(spec)[0] in ("camera", "realsense"):
        import_pyrealsense2()


def open_source(spec: str | Path, ground_truth: str | Path | np.ndarray | None = None) -> FrameSource:
    """The :class:`FrameSource` for ``spec`` (see the module docstring for what it may be).

    Parameters
    ----------
    ground_truth : path of a theta CSV, or ndarray (n, 26), optional
        Attached to the source (replacing a folder's own ``ground_truth.csv``), so that
        ``--init auto`` and the error summary work for any input.
    """
    kind, path = _resolve(spec)
    opener = {"camera": RealSenseCamera.from_url, "folder": FolderSource, "npz": NpzSource,
              "realsense": RealSensePlayback}[kind]  # fmt: skip
    source = opener(path)
    if ground_truth is not None:
        try:
            if isinstance(ground_truth, (str, Path)):
                source.attach_ground_truth(read_theta_csv(ground_truth)[1], str(ground_truth))
            else:
                source.attach_ground_truth(ground_truth)
        except BaseException:
            source.close()
            raise
    return source
