"""Write ``realsense-ros1.bag``, the ROS 1 RealSense recording that tests/sensor/test_realsense.py reads.

librealsense 2.58 and later record only ROS 2 ``.db3`` files, so the ROS 1 fixture is made
with an older one, once, and kept in the repository:

    python3 -m venv /tmp/rs257 && /tmp/rs257/bin/pip install "pyrealsense2==2.57.7.10387" numpy pillow
    PYTHONPATH=src /tmp/rs257/bin/python tests/sensor/data/make_ros1_bag.py
"""

from pathlib import Path

import numpy as np

from handik.sensor.camera import CameraIntrinsics
from handik.sensor.realsense_writer import write_realsense_recording

CAMERA = CameraIntrinsics(16, 12, 12.5, 12.25, 7.5, 5.75, 0.000125)
FRAMES = 3


def counts(i: int) -> np.ndarray:
    """Depth counts (12, 16) uint16 of frame ``i``: a ramp, shifted per frame, with some zeros."""
    ramp = (np.arange(CAMERA.height * CAMERA.width).reshape(CAMERA.height, CAMERA.width) * 97 + 1000 * i) % 4000
    return np.where(ramp < 200, 0, ramp + 2000).astype(np.uint16)


if __name__ == "__main__":
    out = Path(__file__).with_name("realsense-ros1.bag")
    write_realsense_recording(out, np.stack([counts(i) for i in range(FRAMES)]), CAMERA, fps=30)
    print(f"wrote {out} ({out.stat().st_size} bytes)")
