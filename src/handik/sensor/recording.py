"""Recording folders: 16-bit depth PNGs + ``intrinsics.json`` (+ ``ground_truth.csv``).

Layout (DESIGN.md): the depth PNGs sorted by name (numerically where names hold numbers, so
``30.png`` comes before ``110.png``), ``intrinsics.json`` with ``width, height, fx, fy, cx, cy,
depth_unit_m``, optionally ``ground_truth.csv`` in the theta column layout, colour images in
``color/`` and masks in ``mask/`` with the same names.
"""

from __future__ import annotations

import re
import struct
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from handik.files import read_head
from handik.io.pose_csv import read_theta_csv, write_pose_csv
from handik.sensor.camera import CameraIntrinsics

INTRINSICS = "intrinsics.json"
GROUND_TRUTH = "ground_truth.csv"
COLOUR_FOLDER = "color"  # the folder's name in the recording format (DESIGN.md)
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def natural_key(name: str) -> list:
    """Sort key that orders embedded numbers by value (``2.png`` before ``10.png``)."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def file_numbers(paths: Sequence[Path]) -> list[int] | None:
    """The frame number each file's name gives (the last run of digits in its stem:
    ``120.png`` 120, ``frame_0007.png`` 7), or None where a name has none or two names give
    the same number (then the files are numbered by their order instead)."""
    numbers = []
    for path in paths:
        digits = re.findall(r"\d+", path.stem)
        if not digits:
            return None
        numbers.append(int(digits[-1]))
    return numbers if len(set(numbers)) == len(numbers) else None


def png_header(path: str | Path) -> tuple[int, int, int, int]:
    """``(width, height, bit depth, colour type)`` from a PNG's header, read without decoding
    anything (a 100-byte file may declare 30000x30000 pixels); ``ValueError`` names the file:
    no such file, not a regular file, not a PNG."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        raise ValueError(f"{path}: no such file")
    head = read_head(path, "PNG image", 26)
    if len(head) < 26 or not head.startswith(_PNG_SIGNATURE) or head[12:16] != b"IHDR":
        raise ValueError(f"{path}: cannot read PNG (not a PNG file, or its header is cut short)")
    width, height = struct.unpack(">II", head[16:24])
    return width, height, head[24], head[25]


def _open_png(path: Path, what: str, camera: CameraIntrinsics | None) -> Image.Image:
    """The PNG at ``path``, opened (not decoded) once its header's size matches ``camera``."""
    width, height, _, _ = png_header(path)
    if camera is not None and (width, height) != (camera.width, camera.height):
        raise ValueError(f"{path}: {what} is {width}x{height}, intrinsics say {camera.width}x{camera.height}")
    try:
        return Image.open(path, formats=["PNG"])
    except Image.DecompressionBombError:
        raise ValueError(f"{path}: cannot read PNG (it declares {width}x{height} pixels)") from None
    except (OSError, SyntaxError) as exc:  # Pillow raises these for truncated or foreign files
        raise ValueError(f"{path}: cannot read PNG ({exc})") from exc


def read_depth_png(path: str | Path, camera: CameraIntrinsics | None = None) -> np.ndarray:
    """Raw 16-bit depth counts (H, W) uint16 of a PNG; ``ValueError`` names the file and problem.

    With ``camera``, a PNG whose header declares another size is refused before it is decoded.
    8-bit images are refused: their values are no depth counts (255 counts of 0.125 mm are 3 cm).
    """
    path = Path(path)
    try:
        with _open_png(path, "image", camera) as image:
            if image.mode not in ("I;16", "I;16B", "I;16L", "I"):
                raise ValueError(f"{path}: not a 16-bit greyscale image (mode {image.mode}); depth frames must be "
                                 "16-bit counts")  # fmt: skip
            image.load()
            raw = np.array(image)
    except (OSError, SyntaxError, Image.DecompressionBombError) as exc:  # damage found while decoding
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


def _read_side_image(path: Path, camera: CameraIntrinsics, what: str, mode: str) -> np.ndarray | None:
    """A ``color/`` or ``mask/`` image converted to ``mode``, None where there is none; its
    size is checked against ``camera`` before it is decoded."""
    if not path.exists():
        return None
    try:
        with _open_png(path, what, camera) as image:
            return np.array(image.convert(mode))
    except (OSError, SyntaxError, Image.DecompressionBombError) as exc:
        raise ValueError(f"{path}: cannot read {what} ({exc})") from exc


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
    numbers : list of int or None
        Each depth PNG's frame number by its name (:func:`file_numbers`; None where the names
        do not number the frames).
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
        _refuse_8_bit(self.depth_files[0])
        self.numbers = file_numbers(self.depth_files)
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
        return _read_side_image(path, self.camera, "colour image", "RGB")

    def mask(self, index: int) -> np.ndarray | None:
        """The hand mask (H, W) bool of frame ``index`` from ``mask/`` (any non-zero pixel is
        hand), if there is one. A mask restricts the segmentation to its pixels."""
        mask = _read_side_image(self.path / "mask" / self.depth_files[index].name, self.camera, "mask", "L")
        return None if mask is None else mask > 0


def _refuse_8_bit(path: Path) -> None:
    """A recording whose first depth PNG is not 16-bit (an 8-bit one) is refused as a whole,
    naming that file (rather than every frame skipped for it); later such frames are skipped."""
    try:
        bit_depth = png_header(path)[2]
    except ValueError:  # an unreadable first frame is skipped like any other
        return
    if bit_depth != 16:
        raise ValueError(f"{path}: {bit_depth} bits per sample; depth frames must be 16-bit counts")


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
