"""Checks of what the public API is given: images, target points, cameras, models, poses.

Called once where a caller's data comes in (:func:`handik.preprocess.segment.segment_hand`,
:class:`handik.tracker.Tracker`); the kernels behind them trust their inputs. A wrong type or
dtype is a ``TypeError``, a wrong shape or value a ``ValueError``, each naming the argument and
what was expected: a bool image would otherwise be fitted as depth 1 m, a complex one lose its
imaginary part, float RGB make every frame no-hand, NaN points fail deep inside the solver.
"""

from __future__ import annotations

import numpy as np

from handik.hand.layout import MAX_POSITION_M, N_PARAMS, PARAM_NAMES, implausible

_REAL = "uif"  # numpy dtype kinds of real numbers (not bool "b", complex "c", object "O", ...)


def check_instance(value, cls: type, name: str, optional: bool = False):
    """``value`` if it is a ``cls`` (or None where ``optional``), else ``TypeError``."""
    if (value is None and optional) or isinstance(value, cls):
        return value
    raise TypeError(f"{name} must be a {cls.__name__}{' or None' if optional else ''}, got {type(value).__name__}")


def real_array(value, name: str, what: str) -> np.ndarray:
    """``value`` as an array of real numbers (any int or float dtype), else ``TypeError``."""
    array = np.asarray(value)
    if array.dtype.kind not in _REAL:
        raise TypeError(f"{name} must hold real numbers ({what}), got {array.dtype}")
    return array


def check_depth_image(depth_m, shape: tuple[int, int]) -> np.ndarray:
    """A metric depth image (H, W) of ``shape`` as float64; NaN, infinite and non-positive
    values stay (they count as no measurement)."""
    depth = real_array(depth_m, "depth_m", "metres")
    if depth.shape != shape:
        raise ValueError(f"depth image has shape {depth.shape}, the intrinsics say {shape}")
    return depth.astype(np.float64, copy=False)


def check_colour(colour, shape: tuple[int, int]) -> np.ndarray | None:
    """An RGB image (H, W, 3) uint8 registered to a depth image of ``shape``, or None."""
    if colour is None:
        return None
    colour = np.asarray(colour)
    if colour.dtype != np.uint8:
        raise TypeError(f"colour must be an RGB image of uint8 (0-255), got {colour.dtype}")
    if colour.shape != (*shape, 3):
        raise ValueError(f"colour image has shape {colour.shape}, expected {(*shape, 3)} (the depth image's, RGB)")
    return colour


def check_mask(mask, shape: tuple[int, int]) -> np.ndarray | None:
    """A hand mask (H, W) of bool (or integers, non-zero = hand) of ``shape``, as bool, or None."""
    if mask is None:
        return None
    mask = np.asarray(mask)
    if mask.dtype.kind not in "bui":
        raise TypeError(f"mask must hold bool (or integers, non-zero = hand), got {mask.dtype}")
    if mask.shape != shape:
        raise ValueError(f"mask has shape {mask.shape}, the depth image {shape}")
    return mask.astype(bool, copy=False)


def check_points(points, name: str = "points", min_points: int = 1) -> np.ndarray:
    """Target points (k, 3) in the camera frame (metres) as float64: at least ``min_points``,
    finite, within :data:`handik.hand.layout.MAX_POSITION_M` of the camera."""
    array = real_array(points, name, "metres")
    if array.ndim != 2 or array.shape[1] != 3:
        raise ValueError(f"{name} must have shape (k, 3), got {array.shape}")
    if len(array) < min_points:
        raise ValueError(f"{name}: {len(array)} points, at least {min_points} needed")
    array = array.astype(np.float64, copy=False)
    bad = np.flatnonzero(~np.all(np.abs(array) <= MAX_POSITION_M, axis=1))  # NaN fails too
    if len(bad):
        raise ValueError(f"{name}: point {bad[0]} is {array[bad[0]].tolist()}; points must be finite and within "
                         f"{MAX_POSITION_M:g} m of the camera")  # fmt: skip
    return array


def check_normals(normals, k: int) -> np.ndarray | None:
    """Unit normals (k, 3) of ``k`` target points (zero where unknown) as float64, or None."""
    if normals is None:
        return None
    array = real_array(normals, "normals", "unit vectors")
    if array.shape != (k, 3):
        raise ValueError(f"normals must have shape ({k}, 3) like the points, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError("normals must be finite")
    return array.astype(np.float64, copy=False)


def check_theta(theta, name: str = "theta") -> np.ndarray:
    """A parameter vector (26,) as float64, every value plausible (:func:`handik.hand.layout.implausible`)."""
    array = real_array(theta, name, "metres and radians")
    if array.shape != (N_PARAMS,):
        raise ValueError(f"{name} must have shape ({N_PARAMS},), got {array.shape}")
    bad = implausible(array[None])
    if bad is not None:
        raise ValueError(f"{name}: {PARAM_NAMES[bad[1]]} {bad[2]}")
    return array.astype(np.float64)
