"""Intel RealSense input through ``pyrealsense2`` (optional: the ``realsense`` extra, :mod:`handik.extras`).

- :class:`RealSensePlayback`: a recording, ``.db3`` (ROS 2 bag) or ``.bag`` (ROS 1 bag), played
  back every frame, as fast as the tracker takes them (``set_real_time(False)``);
- :class:`RealSenseCamera`: a live camera (``realsense://`` or ``realsense://SERIAL``);
- :func:`handik.sensor.realsense_writer.write_realsense_recording`: frames you make, written
  through librealsense's software device and recorder, so the RealSense path can be tested
  without hardware.

Which format the recorder writes depends on the librealsense version: up to 2.57 a ROS 1
``.bag`` whatever the file is called; from 2.58 a ROS 2 ``.db3`` (SQLite) file, and it refuses
any other name. Reading handles both (2.59 still plays ROS 1 bags; 2.57 cannot read ``.db3``).

Both sources use the depth stream's own intrinsics and depth unit (the recorded one for a
recording). librealsense stores them as float32; they are turned into the shortest decimal that
rounds to the same float32 (``0.0001250000059`` becomes ``0.000125``), which is the value the
firmware or the writer meant, so a recording gives the same metric depth as the folder it was
made from. Only the depth stream is read (colour would need registering to depth first).

``pyrealsense2`` needs the system's libusb (Debian/Ubuntu package ``libusb-1.0-0``); importing
this module does not import it, opening a source does (:func:`import_pyrealsense2`).
"""

from __future__ import annotations

import gc
import queue
import re
import threading
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import parse_qs, urlparse

import numpy as np

from handik.extras import MissingExtra, require
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.frames import REALSENSE_SCHEME, Frame, FrameSource
from handik.sensor.rosbag import count_depth_frames

LIBUSB_HINT = "and the system libusb (Debian/Ubuntu: apt-get install libusb-1.0-0)"


class RealSenseUnavailable(MissingExtra):
    """pyrealsense2 (or the libusb it loads) is missing; the message says what to install.

    A ValueError too, so the command line reports it in one line like other bad input.
    """


def import_pyrealsense2():
    """The ``pyrealsense2`` module, or :class:`RealSenseUnavailable` with a one-line fix."""
    # not installed, or libusb-1.0.so.0 missing
    return require("realsense", "RealSense input", LIBUSB_HINT, RealSenseUnavailable)


def librealsense_version() -> tuple[int, ...]:
    """Version of the installed pyrealsense2, e.g. ``(2, 59, 1)``."""
    rs = import_pyrealsense2()
    text = getattr(rs, "__version__", None)
    if text is None:  # older wheels have no __version__
        from importlib.metadata import version

        text = version("pyrealsense2")
    return tuple(int(part) for part in re.findall(r"\d+", text)[:3])


def recorder_suffix() -> str:
    """The file type the installed librealsense's recorder writes: ``.db3`` (>= 2.58) or ``.bag``.

    Measured: 2.56.5 and 2.57.7 write ROS 1 bags (even into a file named ``*.db3``); 2.58.4 and
    2.59.1 write ROS 2 ``.db3`` files and refuse other names.
    """
    return ".db3" if librealsense_version() >= (2, 58) else ".bag"


def _f32(value: float) -> float:
    """The shortest decimal that rounds to the same float32 as ``value`` (see the module docstring)."""
    return float(np.format_float_scientific(np.float32(value), unique=True))


def camera_from_intrinsics(intrinsics, depth_scale: float, name: str = "") -> CameraIntrinsics:
    """:class:`CameraIntrinsics` of an ``rs.intrinsics`` and a depth scale (metres per count).

    Lens distortion is not modelled: a non-zero distortion gives a warning.
    """
    if any(c != 0 for c in intrinsics.coeffs):
        warnings.warn(
            f"{name}: the depth stream has {intrinsics.model} distortion {list(intrinsics.coeffs)}, "
            "which handik's pinhole model ignores",
            stacklevel=2,
        )
    return CameraIntrinsics(
        int(intrinsics.width), int(intrinsics.height), _f32(intrinsics.fx), _f32(intrinsics.fy),
        _f32(intrinsics.ppx), _f32(intrinsics.ppy), _f32(depth_scale),
    )  # fmt: skip


# -- playback ---------------------------------------------------------------------------------


class RealSensePlayback(FrameSource):
    """Every depth frame of a RealSense recording (``.db3`` or ``.bag``), in order, once.

    The playback runs in non-real-time mode: librealsense reads the next frame only when the
    previous one has been handed over, so none is dropped however slow the tracker is.
    ``length`` is counted from the file's index (None if the file has none).
    """

    kind = "realsense-playback"
    END_GRACE_S = 0.5  # how long to wait for a last frame once the playback says it stopped
    STALL_S = 30.0  # no frame and no end for this long: the file is broken

    def __init__(self, path: str | Path) -> None:
        rs = self._rs = import_pyrealsense2()
        self.path = Path(path)
        self.name = str(self.path)
        if not self.path.is_file():
            raise ValueError(f"{self.path}: no such file")
        self._closing = threading.Event()
        self._started = False
        try:
            self._open(rs)
        except BaseException:  # release what was opened before the error
            self.close()
            raise

    def _open(self, rs) -> None:
        try:
            self._context = rs.context()
            self._device = self._context.load_device(str(self.path))
            self._playback = self._device.as_playback()
            self._playback.set_real_time(False)  # every frame, at the consumer's pace
            sensors = list(self._device.query_sensors())
        except RuntimeError as exc:
            raise ValueError(f"{self.path}: cannot open RealSense recording ({exc})") from exc
        found = None
        for s_index, sensor in enumerate(sensors):
            for profile in sensor.get_stream_profiles():
                if profile.stream_type() == rs.stream.depth and profile.format() == rs.format.z16:
                    found = (s_index, sensor, profile)
                    break
            if found:
                break
        if found is None:
            streams = [str(p) for s in sensors for p in s.get_stream_profiles()]
            raise ValueError(
                f"{self.path}: no z16 depth stream in the recording (streams: {', '.join(streams) or 'none'})"
            )
        s_index, self._sensor, self._profile = found
        try:
            depth_scale = self._sensor.as_depth_sensor().get_depth_scale()
        except RuntimeError as exc:
            raise ValueError(f"{self.path}: the recording has no depth units ({exc})") from exc
        intrinsics = self._profile.as_video_stream_profile().get_intrinsics()
        self.camera = camera_from_intrinsics(intrinsics, depth_scale, self.name)
        self.fps = float(self._profile.fps()) or None
        self.length = count_depth_frames(self.path, s_index, self._profile.stream_index())

    def __iter__(self) -> Iterator[Frame]:
        if self._started:
            raise ValueError(f"{self.path}: a RealSense playback can be read once; open it again")
        self._started = True
        stopped, closing = self._rs.playback_status.stopped, self._closing
        frames: queue.Queue = queue.Queue(maxsize=4)

        def on_frame(frame) -> None:  # on librealsense's thread; the playback waits until it returns
            if closing.is_set():
                return
            try:
                item = (np.array(np.asanyarray(frame.get_data()), copy=True), frame.get_timestamp(),
                        int(frame.get_frame_number()))  # fmt: skip
            except Exception as exc:  # never raise into librealsense
                item = ValueError(f"cannot read depth frame ({exc})")
            while not closing.is_set():  # a plain blocking put would hang close() while we are full
                try:
                    frames.put(item, timeout=0.1)
                    return
                except queue.Full:
                    pass

        # The end of the file is found by polling the status, not by a status callback: a
        # callback can arrive on librealsense's thread after close(), even while Python exits.
        self._sensor.open(self._profile)
        self._sensor.start(on_frame)
        index, last, playing = 0, time.monotonic(), False
        try:
            while self.length is None or index < self.length:
                try:
                    item = frames.get(timeout=0.05)
                except queue.Empty:
                    now = time.monotonic()
                    status = self._playback.current_status()
                    # "stopped" is also the state before the first frame: only trust it later
                    if status == stopped and (playing or index > 0) and now - last > self.END_GRACE_S:
                        break
                    playing = playing or status != stopped
                    if now - last > self.STALL_S:
                        raise ValueError(f"{self.path}: playback stalled after {index} frames") from None
                    continue
                last, playing = time.monotonic(), True
                where = f"{self.path} frame {index}"
                if isinstance(item, ValueError):
                    yield Frame(index, ValueError(f"{where}: {item}"))
                else:
                    counts, timestamp_ms, number = item
                    depth = _counts_to_metres(counts, self.camera, where)
                    yield Frame(index, depth, None, timestamp_ms / 1000.0, number=number)
                index += 1
        finally:
            self.close()

    def close(self) -> None:
        if self._closing.is_set():
            return
        self._closing.set()  # lets a callback blocked on the full queue return
        if self._started:
            for call in (self._sensor.stop, self._sensor.close):
                try:
                    call()
                except RuntimeError:  # already stopped at the end of the file
                    pass
        # release librealsense's objects (and join its threads) now, not at interpreter exit
        self._sensor = self._profile = self._playback = self._device = self._context = None
        gc.collect()


def _counts_to_metres(counts: np.ndarray, camera: CameraIntrinsics, where: str) -> np.ndarray | ValueError:
    if counts.shape != (camera.height, camera.width) or counts.dtype != np.uint16:
        return ValueError(
            f"{where}: depth frame is {counts.dtype} {counts.shape}, expected uint16 ({camera.height}, {camera.width})"
        )
    return camera.to_metres(counts)


# -- live cameras -----------------------------------------------------------------------------


class RealSenseCamera(FrameSource):
    """Depth frames from a connected camera, until :meth:`close` (the stream has no end).

    Parameters
    ----------
    serial : str, optional
        The camera's serial number (default: the first camera found).
    width, height, fps : int
        Depth mode; 0 lets librealsense choose (the camera's default).
    timeout_s : float
        A frame not arriving within this raises ``OSError`` (camera unplugged).
    playback_file : path, optional
        Stream a recording through the same pipeline, in real time as if from a camera
        (for tests without hardware; frames may be dropped when the consumer is slow).
    """

    kind = "realsense-camera"
    is_live = True

    def __init__(
        self,
        serial: str | None = None,
        width: int = 0,
        height: int = 0,
        fps: int = 0,
        timeout_s: float = 5.0,
        playback_file: str | Path | None = None,
    ) -> None:
        rs = import_pyrealsense2()
        self.name = (
            f"{REALSENSE_SCHEME}{serial or ''}" if playback_file is None else f"{REALSENSE_SCHEME}{playback_file}"
        )
        self.timeout_s = timeout_s
        self._stopped = False
        self._pipeline = rs.pipeline()
        config = rs.config()
        if playback_file is not None:
            config.enable_device_from_file(str(playback_file), repeat_playback=False)
        elif serial:
            config.enable_device(serial)
        config.enable_stream(rs.stream.depth, width, height, rs.format.z16, fps)
        try:
            profile = self._pipeline.start(config)
        except RuntimeError as exc:  # no camera, busy, unsupported mode
            self._stopped = True
            raise OSError(f"{self.name}: cannot start the camera ({exc})") from exc
        try:
            device = profile.get_device()
            depth_scale = device.first_depth_sensor().get_depth_scale()
            stream = profile.get_stream(rs.stream.depth).as_video_stream_profile()
            self.camera = camera_from_intrinsics(stream.get_intrinsics(), depth_scale, self.name)
            self.fps = float(stream.fps()) or None
            self.serial = device.get_info(rs.camera_info.serial_number) if playback_file is None else None
        except RuntimeError as exc:
            self.close()
            raise OSError(f"{self.name}: cannot read the depth stream's intrinsics ({exc})") from exc

    @classmethod
    def from_url(cls, url: str) -> RealSenseCamera:
        """``realsense://[SERIAL][?width=W&height=H&fps=F]``."""
        parsed = urlparse(url)
        serial = (parsed.netloc + parsed.path).strip("/") or None
        options = {}
        for key, values in parse_qs(parsed.query, strict_parsing=False).items():
            if key not in ("width", "height", "fps"):
                raise ValueError(f"{url}: unknown option {key!r} (realsense://[SERIAL][?width=W&height=H&fps=F])")
            try:
                options[key] = int(values[-1])
            except ValueError:
                raise ValueError(f"{url}: {key} must be an integer, got {values[-1]!r}") from None
        return cls(serial, **options)

    def __iter__(self) -> Iterator[Frame]:
        index = 0
        while not self._stopped:
            try:
                frames = self._pipeline.wait_for_frames(int(self.timeout_s * 1000))
            except RuntimeError as exc:
                raise OSError(f"{self.name}: no frame within {self.timeout_s:g} s ({exc})") from exc
            depth = frames.get_depth_frame()
            where = f"{self.name} frame {index}"
            counts = np.array(np.asanyarray(depth.get_data()), copy=True)
            metres = _counts_to_metres(counts, self.camera, where)
            yield Frame(index, metres, None, depth.get_timestamp() / 1000.0, number=int(depth.get_frame_number()))
            index += 1

    def close(self) -> None:
        if not self._stopped:
            self._stopped = True
            try:
                self._pipeline.stop()
            except RuntimeError:
                pass
