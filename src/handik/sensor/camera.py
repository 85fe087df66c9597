"""Pinhole depth camera: intrinsics, projection, back-projection, JSON.

OpenCV convention: x right, y down, z forward; a pixel ``(u, v)`` (column, row) sees the ray
through ``((u - cx) / fx, (v - cy) / fy, 1)``, and depth is the z coordinate (not the ray
length). Raw depth images hold integers in units of ``depth_unit_m``, 0 meaning no measurement.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from handik.files import read_json, write_json

_FIELDS = ("width", "height", "fx", "fy", "cx", "cy", "depth_unit_m")
MAX_SIDE_PX = 4096  # no depth camera has more pixels per side (a larger image is a mistake or an attack)
FOCAL_PER_SIDE = (0.1, 10.0)  # focal length / the longer image side: fields of view of 157 to 6 degrees
DEPTH_UNIT_M = (1e-5, 1e-2)  # 10 um to 1 cm per count (RealSense 0.1-1 mm, Kinect 1 mm)


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of a depth camera.

    Attributes
    ----------
    width, height : int
        Image size (pixels).
    fx, fy : float
        Focal lengths (pixels).
    cx, cy : float
        Principal point (pixels; the centre of the top-left pixel is (0, 0)).
    depth_unit_m : float
        Metres per raw depth count (0.001 for most RealSense D400 modes, 0.000125 for SR305).

    Every field is checked to be plausible, and a ``ValueError`` names the first that is not:
    at most :data:`MAX_SIDE_PX` pixels per side, focal lengths within :data:`FOCAL_PER_SIDE`
    times the longer side, the principal point within half an image of the image, the depth
    unit within :data:`DEPTH_UNIT_M`.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    depth_unit_m: float = 0.000125

    def __post_init__(self) -> None:
        _validate(self)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def default(cls, width: int = 320, height: int = 240) -> CameraIntrinsics:
        """A short-range structured-light camera like the RealSense SR305, at ``width x height``.

        Its 640x480 mode has fx = fy = 476 px (about 68 degrees horizontal field of view);
        smaller sizes scale the focal length and principal point with the width.
        """
        s = width / 640.0
        return cls(width, height, 476.0 * s, 476.0 * s, (width - 1) / 2.0, (height - 1) / 2.0, 0.000125)

    def scaled(self, width: int, height: int) -> CameraIntrinsics:
        """The same camera resampled to ``width x height`` pixels."""
        sx, sy = width / self.width, height / self.height
        return CameraIntrinsics(
            width, height, self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5,
            self.depth_unit_m,
        )  # fmt: skip

    def grid(self, step: int, offset: int = 0) -> CameraIntrinsics:
        """The camera of every ``step``-th pixel of every ``step``-th row from pixel ``(offset,
        offset)``: its pixel ``(v, u)`` is this camera's ``(offset + step v, offset + step u)``.

        Not checked for plausibility again (this camera was): its rounded size may put a
        camera at the edge of a range a fraction of a pixel past it."""
        if step < 1 or not 0 <= offset < step:
            raise ValueError(f"a grid needs step >= 1 and 0 <= offset < step, got {step}, {offset}")
        grid = object.__new__(CameraIntrinsics)
        values = (
            len(range(offset, self.width, step)), len(range(offset, self.height, step)), self.fx / step,
            self.fy / step, (self.cx - offset) / step, (self.cy - offset) / step, self.depth_unit_m,
        )  # fmt: skip
        for name, value in zip(_FIELDS, values, strict=True):
            object.__setattr__(grid, name, value)
        return grid

    # -- geometry -----------------------------------------------------------------------------

    def project(self, points: np.ndarray) -> np.ndarray:
        """Pixel coordinates of camera-frame points.

        Parameters
        ----------
        points : ndarray, shape (..., 3)
            Metres; z must be positive for a meaningful result.

        Returns
        -------
        ndarray, shape (..., 2)
            ``(u, v)`` in pixels.
        """
        points = np.asarray(points, dtype=np.float64)
        z = points[..., 2]
        return np.stack([self.fx * points[..., 0] / z + self.cx, self.fy * points[..., 1] / z + self.cy], axis=-1)

    def rays(self) -> np.ndarray:
        """Per-pixel ray directions with unit z, shape (height, width, 3)."""
        u = (np.arange(self.width) - self.cx) / self.fx
        v = (np.arange(self.height) - self.cy) / self.fy
        rays = np.empty((self.height, self.width, 3))
        rays[..., 0] = u[None, :]
        rays[..., 1] = v[:, None]
        rays[..., 2] = 1.0
        return rays

    def backproject(self, depth_m: np.ndarray) -> np.ndarray:
        """Camera-frame points of every pixel of a metric depth image.

        Parameters
        ----------
        depth_m : ndarray, shape (height, width)
            Depth in metres; 0 or NaN where there is no measurement.

        Returns
        -------
        ndarray, shape (height, width, 3)
            Points (m); NaN where there is no measurement.
        """
        depth_m = np.asarray(depth_m, dtype=np.float64)
        if depth_m.shape != (self.height, self.width):
            raise ValueError(f"depth image must have shape ({self.height}, {self.width}), got {depth_m.shape}")
        z = np.where(depth_m > 0, depth_m, np.nan)
        return self.rays() * z[..., None]

    def backproject_pixels(self, u: np.ndarray, v: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
        """Points (n, 3) of pixels ``(u, v)`` (n,) at depths ``depth_m`` (n,) in metres."""
        depth_m = np.asarray(depth_m, dtype=np.float64)
        return np.stack(
            [(np.asarray(u) - self.cx) / self.fx * depth_m, (np.asarray(v) - self.cy) / self.fy * depth_m, depth_m],
            axis=-1,
        )

    def to_metres(self, raw: np.ndarray) -> np.ndarray:
        """Raw depth counts (H, W) -> metres (float64), 0 where there is no measurement."""
        return np.asarray(raw, dtype=np.float64) * self.depth_unit_m

    def to_raw(self, depth_m: np.ndarray) -> np.ndarray:
        """Metric depth (H, W) -> uint16 counts, rounded; NaN, <= 0 and out-of-range become 0."""
        counts = np.rint(np.nan_to_num(np.asarray(depth_m, dtype=np.float64), nan=0.0) / self.depth_unit_m)
        counts[(counts <= 0) | (counts > np.iinfo(np.uint16).max)] = 0
        return counts.astype(np.uint16)

    # -- JSON ---------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict, source: str = "intrinsics") -> CameraIntrinsics:
        """From a mapping with the keys ``width, height, fx, fy, cx, cy, depth_unit_m``."""
        if not isinstance(data, dict):
            raise ValueError(f"{source}: intrinsics must be a JSON object")
        missing = [k for k in _FIELDS if k not in data]
        if missing:
            raise ValueError(f"{source}: intrinsics lack {', '.join(missing)}")
        try:
            return cls(**{k: data[k] for k in _FIELDS})
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from exc

    def save_json(self, path: str | Path) -> None:
        write_json(path, self.to_dict())

    @classmethod
    def load_json(cls, path: str | Path) -> CameraIntrinsics:
        """Read ``intrinsics.json``; ``ValueError`` names the file and what is wrong."""
        return cls.from_dict(read_json(path, "intrinsics"), source=str(path))


def _validate(camera: CameraIntrinsics) -> None:
    """Every field of ``camera`` a finite number in its plausible range; ``ValueError``
    ``"intrinsics: <field> ..."`` naming the first that is not, with its value."""
    for name in _FIELDS:
        value = getattr(camera, name)
        if not isinstance(value, numbers.Real) or isinstance(value, bool | np.bool_) or not _finite(value):
            raise ValueError(f"intrinsics: {name} must be a finite number, got {_short(value)}")
    for name in ("width", "height"):
        value = getattr(camera, name)
        if int(value) != value or not 1 <= value <= MAX_SIDE_PX:
            raise ValueError(f"intrinsics: {name} must be a whole number of pixels in 1..{MAX_SIDE_PX}, "
                             f"got {_short(value)}")  # fmt: skip
    side = max(camera.width, camera.height)
    lo, hi = FOCAL_PER_SIDE[0] * side, FOCAL_PER_SIDE[1] * side
    for name in ("fx", "fy"):
        value = getattr(camera, name)
        if not lo <= value <= hi:
            raise ValueError(
                f"intrinsics: {name} = {_short(value)} px is implausible for an image of {int(camera.width)}x"
                f"{int(camera.height)} px (expected {lo:g} to {hi:g} px: a field of view between 6 and 157 degrees)"
            )
    for name, size in (("cx", camera.width), ("cy", camera.height)):
        value = getattr(camera, name)
        if not -0.5 * size <= value <= 1.5 * size:
            raise ValueError(
                f"intrinsics: {name} = {_short(value)} px lies far outside the image ({int(size)} px; expected "
                f"{-0.5 * size:g} to {1.5 * size:g})"
            )
    lo, hi = DEPTH_UNIT_M
    if not lo <= camera.depth_unit_m <= hi:
        raise ValueError(f"intrinsics: depth_unit_m = {_short(camera.depth_unit_m)} is implausible "
                         f"(expected {lo:g} to {hi:g} m per count)")  # fmt: skip


def _finite(value) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an integer too large for a float
        return False


def _short(value) -> str:
    """``repr(value)``, cut short (a 400-digit integer is not a message)."""
    text = repr(value)
    return text if len(text) <= 24 else f"{text[:20]}..."
