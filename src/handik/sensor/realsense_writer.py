"""RealSense recordings written without hardware: frames you make, through librealsense's
software device and recorder (``pyrealsense2``), so the RealSense input can be tested and
reproduced anywhere the wheel installs."""

from __future__ import annotations

import gc
import time
from pathlib import Path

import numpy as np

from handik.sensor.camera import CameraIntrinsics
from handik.sensor.realsense import import_pyrealsense2, librealsense_version, recorder_suffix


def write_realsense_recording(
    path: str | Path,
    depth_counts: np.ndarray,
    camera: CameraIntrinsics,
    depth_unit_m: float | None = None,
    fps: float = 30.0,
    real_time: bool = False,
) -> Path:
    """Write depth frames to a RealSense recording through librealsense's software device.

    Parameters
    ----------
    path : path
        Ending in :func:`recorder_suffix` (``.db3`` for librealsense >= 2.58, else ``.bag``).
    depth_counts : ndarray of uint16, shape (n, H, W)
        Raw counts in units of ``depth_unit_m``, 0 = no measurement.
    camera : CameraIntrinsics
        The pinhole intrinsics recorded for the depth stream.
    depth_unit_m : float, optional
        Metres per count (default ``camera.depth_unit_m``), recorded as the depth units option.
    fps : float
        Frame rate: frame ``i`` gets the timestamp ``i / fps`` seconds and frame number ``i``.
    real_time : bool
        Hand the frames over at ``fps`` (sleeping in between). The recorder files each frame
        under the time it arrived, and a real-time playback (a pipeline, as from a camera)
        follows those times; without pacing the whole recording spans a few milliseconds.
    """
    rs = import_pyrealsense2()
    path = Path(path)
    depth_counts = np.asarray(depth_counts)
    if depth_counts.dtype != np.uint16 or depth_counts.ndim != 3 or len(depth_counts) == 0:
        raise ValueError(
            f"depth counts must be uint16 of shape (n, H, W), got {depth_counts.dtype} {depth_counts.shape}"
        )
    if depth_counts.shape[1:] != (camera.height, camera.width):
        raise ValueError(
            f"depth frames are {depth_counts.shape[1:]}, the intrinsics say ({camera.height}, {camera.width})"
        )
    suffix = recorder_suffix()
    if path.suffix.lower() != suffix:
        version = ".".join(map(str, librealsense_version()))
        raise ValueError(f"{path}: librealsense {version} records {suffix} files; name the file *{suffix}")
    unit = camera.depth_unit_m if depth_unit_m is None else float(depth_unit_m)
    height, width = camera.height, camera.width

    intrinsics = rs.intrinsics()
    intrinsics.width, intrinsics.height = width, height
    intrinsics.fx, intrinsics.fy, intrinsics.ppx, intrinsics.ppy = camera.fx, camera.fy, camera.cx, camera.cy
    intrinsics.model = rs.distortion.none
    intrinsics.coeffs = [0.0] * 5
    stream = rs.video_stream()
    stream.type, stream.index, stream.uid = rs.stream.depth, 0, 0
    stream.width, stream.height, stream.fps, stream.bpp = width, height, round(fps), 2
    stream.fmt = rs.format.z16
    stream.intrinsics = intrinsics

    device = rs.software_device()
    device.register_info(rs.camera_info.name, "handik software depth camera")
    sensor = device.add_sensor("Depth")
    profile = sensor.add_video_stream(stream).as_video_stream_profile()
    sensor.add_read_only_option(rs.option.depth_units, unit)
    path.parent.mkdir(parents=True, exist_ok=True)
    recorder = rs.recorder(str(path), device)
    sink = rs.frame_queue(1)  # the recorder writes every frame before the sink sees it
    sensor.open(profile)
    sensor.start(sink)
    started = time.perf_counter()
    for i, counts in enumerate(depth_counts):
        if real_time:
            time.sleep(max(0.0, started + i / fps - time.perf_counter()))
        frame = rs.software_video_frame()
        frame.pixels = np.ascontiguousarray(counts)  # copied by pyrealsense2
        frame.bpp, frame.stride = 2, width * 2
        frame.timestamp = i * 1000.0 / fps  # milliseconds
        frame.domain = rs.timestamp_domain.hardware_clock
        frame.frame_number = i
        frame.profile = profile
        sensor.on_video_frame(frame)
    sensor.stop()
    sensor.close()
    recorder.pause()
    # the file is finished (a ROS 1 bag gets its index) when the recorder is destroyed
    del frame, sink, recorder, profile, sensor, device
    gc.collect()
    return path
