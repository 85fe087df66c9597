"""Recording folders: 16-bit depth PNGs + ``intrinsics.json`` (+ ``ground_truth.csv``).

Layout (DESIGN.md): the depth PNGs sorted by name (numerically where names hold numbers, so
``30.png`` comes before ``110.png``), ``intrinsics.json`` with ``width, height, fx, fy, cx, cy,
depth_unit_m``, optionally ``ground_truth.csv`` in the theta column layout, colour images in
``color/`` and masks in ``mask/`` with the same names.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

import numpy as np
from PIL import Image

from handik.io.pose_csv import read_theta_csv, write_pose_csv
from handik.sensor.camera import CameraIntrinsics

INTRINSICS = "intrinsics.json"
GROUND_TRUTH = "ground_truth.csv"
COLOUR_FOLDER = "color"  # the folder's name in the recording format (DESIGN.md)


def natural_key(name: str) -> list:
    """Sort key that orders embedded numbers by value (``2.png`` before ``10.png``)."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def read_depth_png(path: str | Path, camera: CameraIntrinsics | None = None) -> np.ndarray:
    """Raw 16-bit depth counts (H, W) uint16 of a PNG; ``ValueError`` names the file and problem."""
    path = Path(path)
    try:
        with Image.open(path) as image:
            image.load()
            if image.mode not in ("I;16", "I;16B", "I;16L", "I", "L"):
                raise ValueError(f"{path}: not a 16-bit depth image (mode {image.mode})")
            raw = np.array(image)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except (OSError, SyntaxError) as exc:  # Pillow raises these for truncated or foreign files
        raise ValueError(f"{path}: cannot read PNG ({exc})") from exc
    if raw.ndim != 2:
        raise ValueError(f"{path}: depth image must have one channel, got shape {raw.shape}")
    if camera is not None and raw.shape != (camera.height, camera.width):
        raise ValueError(
            f"{path}: image is {raw.shape[1]}x{raw.shape[0]}, intrinsics say {camera.width}x{camera.height}"
        )
    if raw.dtype != np.uint16:
        if raw.min() < 0 or raw.max() > 65535:
            raise ValueError(f"{path}: depth values outside the 16-bit range")
        raw = raw.astype(np.uint16)
    return raw


def write_depth_png(path: str | Path, raw: np.ndarray) -> None:
    """Write uint16 depth counts (H, W) as a 16-bit greyscale PNG."""
    raw = np.asarray(raw)
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise ValueError(f"depth counts must be a 2-D uint16 array, got {raw.dtype} {raw.shape}")
    Image.fromarray(raw).save(path, format="PNG")


class Recording:
    """A recording folder, read lazily frame by frame.

    Attributes
    ----------
    path : Path
    camera : CameraIntrinsics
    depth_files : list of Path
        Sorted depth PNGs.
    ground_truth : ndarray, shape (n, 26), or None
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        if not self.path.is_dir():
            raise ValueError(f"{self.path}: not a recording folder")
        self.camera = CameraIntrinsics.load_json(self.path / INTRINSICS)
        self.depth_files = sorted(
            (p for p in self.path.iterdir() if p.suffix.lower() == ".png" and p.is_file()),
            key=lambda p: natural_key(p.name),
        )
        if not self.depth_files:
            raise ValueError(f"{self.path}: no depth PNGs")
        self.ground_truth = None
        gt = self.path / GROUND_TRUTH
        if gt.exists():
            _, theta = read_theta_csv(gt)
            if len(theta) != len(self.depth_files):
                raise ValueError(f"{gt}: {len(theta)} rows for {len(self.depth_files)} depth frames")
            self.ground_truth = theta

    def __len__(self) -> int:
        return len(self.depth_files)

    def raw(self, index: int) -> np.ndarray:
        """Raw depth counts (H, W) uint16 of frame ``index``."""
        return read_depth_png(self.depth_files[index], self.camera)

    def depth(self, index: int) -> np.ndarray:
        """Depth in metres (H, W) of frame ``index`` (0 = no measurement)."""
        return self.camera.to_metres(self.raw(index))

    def colour(self, index: int) -> np.ndarray | None:
        """The RGB image (H, W, 3) uint8 of frame ``index`` from ``color/``, if there is one."""
        path = self.path / COLOUR_FOLDER / self.depth_files[index].name
        if not path.exists():
            return None
        try:
            with Image.open(path) as image:
                colour = np.array(image.convert("RGB"))
        except (OSError, SyntaxError) as exc:
            raise ValueError(f"{path}: cannot read colour image ({exc})") from exc
        if colour.shape[:2] != (self.camera.height, self.camera.width):
            raise ValueError(f"{path}: colour image size differs from the depth image")
        return colour

    def mask(self, index: int) -> np.ndarray | None:
        """The hand mask (H, W) bool of frame ``index`` from ``mask/`` (any non-zero pixel is
        hand), if there is one. A mask restricts the segmentation to its pixels."""
        path = self.path / "mask" / self.depth_files[index].name
        if not path.exists():
            return None
        try:
            with Image.open(path) as image:
                mask = np.array(image.convert("L")) > 0
        except (OSError, SyntaxError) as exc:
            raise ValueError(f"{path}: cannot read mask image ({exc})") from exc
        if mask.shape != (self.camera.height, self.camera.width):
            raise ValueError(f"{path}: mask is {mask.shape[1]}x{mask.shape[0]}, the depth image "
                             f"{self.camera.width}x{self.camera.height}")  # fmt: skip
        return mask


def write_recording(
    out: str | Path,
    camera: CameraIntrinsics,
    depth_frames_m: Iterable[np.ndarray],
    ground_truth: np.ndarray | None = None,
) -> list[Path]:
    """Write a recording folder; returns the depth files written (``000000.png``, ...).

    Parameters
    ----------
    depth_frames_m : iterable of ndarray, shape (H, W)
        Metric depth, 0 where there is no measurement; rounded to the camera's depth unit.
    ground_truth : ndarray, shape (n, 26), optional
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    camera.save_json(out / INTRINSICS)
    files = []
    for i, depth in enumerate(depth_frames_m):
        if depth.shape != (camera.height, camera.width):
            raise ValueError(
                f"frame {i}: depth image has shape {depth.shape}, expected ({camera.height}, {camera.width})"
            )
        path = out / f"{i:06d}.png"
        write_depth_png(path, camera.to_raw(depth))
        files.append(path)
    if ground_truth is not None:
        if len(ground_truth) != len(files):
            raise ValueError(f"{len(ground_truth)} ground-truth rows for {len(files)} frames")
        write_pose_csv(out / GROUND_TRUTH, ground_truth)
    return files
