"""Rotation vectors (axis-angle) and rotation matrices.

The scalar kernels are numba functions so that the kinematics kernels can call them; the
batched NumPy wrappers take any leading batch axes: rotation vectors ``(..., 3)``, matrices
``(..., 3, 3)``.

Singular cases are explicit: below ``SMALL_ANGLE`` (radians) the Rodrigues coefficients
``sin(t)/t`` and ``(1 - cos(t))/t**2`` are replaced by their Taylor series, whose truncation
error there is below 1e-17.
"""

from __future__ import annotations

import numba
import numpy as np

SMALL_ANGLE = 1e-4


@numba.njit(cache=True)
def rodrigues_coefficients(angle: float) -> tuple[float, float]:
    """``(sin(t)/t, (1 - cos(t))/t**2)`` for ``t = angle >= 0``, with a series near zero."""
    if angle < SMALL_ANGLE:
        t2 = angle * angle
        return 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    return np.sin(angle) / angle, (1.0 - np.cos(angle)) / (angle * angle)


@numba.njit(cache=True)
def rotvec_to_matrix_into(rotvec: np.ndarray, out: np.ndarray) -> None:
    """Write the rotation matrix of ``rotvec`` (shape (3,)) into ``out`` (shape (3, 3))."""
    x, y, z = rotvec[0], rotvec[1], rotvec[2]
    a, b = rodrigues_coefficients(np.sqrt(x * x + y * y + z * z))
    # R = I + a [r]_x + b [r]_x^2
    out[0, 0] = 1.0 - b * (y * y + z * z)
    out[0, 1] = -a * z + b * x * y
    out[0, 2] = a * y + b * x * z
    out[1, 0] = a * z + b * x * y
    out[1, 1] = 1.0 - b * (x * x + z * z)
    out[1, 2] = -a * x + b * y * z
    out[2, 0] = -a * y + b * x * z
    out[2, 1] = a * x + b * y * z
    out[2, 2] = 1.0 - b * (x * x + y * y)


@numba.njit(cache=True)
def axis_angle_matrix_into(axis: np.ndarray, angle: float, out: np.ndarray) -> None:
    """Rotation by ``angle`` (radians) about the unit vector ``axis`` (3,), into ``out`` (3, 3)."""
    x, y, z = axis[0], axis[1], axis[2]
    c = np.cos(angle)
    s = np.sin(angle)
    v = 1.0 - c
    out[0, 0] = c + x * x * v
    out[0, 1] = x * y * v - z * s
    out[0, 2] = x * z * v + y * s
    out[1, 0] = y * x * v + z * s
    out[1, 1] = c + y * y * v
    out[1, 2] = y * z * v - x * s
    out[2, 0] = z * x * v - y * s
    out[2, 1] = z * y * v + x * s
    out[2, 2] = c + z * z * v


@numba.njit(cache=True)
def matrix_to_rotvec_into(R: np.ndarray, out: np.ndarray) -> None:
    """Rotation vector (angle in [0, pi]) of the rotation matrix ``R`` (3, 3), into ``out`` (3,).

    Goes through a unit quaternion chosen by Shepperd's method (largest diagonal term), which
    stays accurate near 0 and near pi where the arccos of the trace does not.
    """
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr >= R[0, 0] and tr >= R[1, 1] and tr >= R[2, 2]:
        w = 0.5 * np.sqrt(max(1.0 + tr, 0.0))
        f = 0.25 / w
        qx = (R[2, 1] - R[1, 2]) * f
        qy = (R[0, 2] - R[2, 0]) * f
        qz = (R[1, 0] - R[0, 1]) * f
    elif R[0, 0] >= R[1, 1] and R[0, 0] >= R[2, 2]:
        qx = 0.5 * np.sqrt(max(1.0 + 2.0 * R[0, 0] - tr, 0.0))
        f = 0.25 / qx
        w = (R[2, 1] - R[1, 2]) * f
        qy = (R[0, 1] + R[1, 0]) * f
        qz = (R[0, 2] + R[2, 0]) * f
    elif R[1, 1] >= R[2, 2]:
        qy = 0.5 * np.sqrt(max(1.0 + 2.0 * R[1, 1] - tr, 0.0))
        f = 0.25 / qy
        w = (R[0, 2] - R[2, 0]) * f
        qx = (R[0, 1] + R[1, 0]) * f
        qz = (R[1, 2] + R[2, 1]) * f
    else:
        qz = 0.5 * np.sqrt(max(1.0 + 2.0 * R[2, 2] - tr, 0.0))
        f = 0.25 / qz
        w = (R[1, 0] - R[0, 1]) * f
        qx = (R[0, 2] + R[2, 0]) * f
        qy = (R[1, 2] + R[2, 1]) * f
    if w < 0.0:  # the same rotation; pick the representative with angle <= pi
        w, qx, qy, qz = -w, -qx, -qy, -qz
    vnorm = np.sqrt(qx * qx + qy * qy + qz * qz)
    angle = 2.0 * np.arctan2(vnorm, w)
    # angle / vnorm -> 2 / w as vnorm -> 0 (series of 2 atan(v/w)/v)
    scale = 2.0 / w * (1.0 - vnorm * vnorm / (3.0 * w * w)) if vnorm < SMALL_ANGLE else angle / vnorm
    out[0] = qx * scale
    out[1] = qy * scale
    out[2] = qz * scale


@numba.njit(cache=True)
def compose_rotvec_into(increment: np.ndarray, rotvec: np.ndarray, out: np.ndarray) -> None:
    """Rotation vector of ``exp([increment]_x) @ exp([rotvec]_x)`` (each (3,)) into ``out`` (3,)."""
    A = np.empty((3, 3))
    B = np.empty((3, 3))
    rotvec_to_matrix_into(increment, A)
    rotvec_to_matrix_into(rotvec, B)
    matrix_to_rotvec_into(A @ B, out)


def rotvec_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Rotation matrices of rotation vectors.

    Parameters
    ----------
    rotvec : ndarray, shape (..., 3)
        Axis times angle, radians.

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    rotvec = np.asarray(rotvec, dtype=np.float64)
    flat = rotvec.reshape(-1, 3)
    out = np.empty((flat.shape[0], 3, 3))
    for i in range(flat.shape[0]):
        rotvec_to_matrix_into(flat[i], out[i])
    return out.reshape(rotvec.shape[:-1] + (3, 3))


def matrix_to_rotvec(R: np.ndarray) -> np.ndarray:
    """Rotation vectors (angle in [0, pi]) of rotation matrices.

    Parameters
    ----------
    R : ndarray, shape (..., 3, 3)

    Returns
    -------
    ndarray, shape (..., 3)
    """
    R = np.asarray(R, dtype=np.float64)
    flat = R.reshape(-1, 3, 3)
    out = np.empty((flat.shape[0], 3))
    for i in range(flat.shape[0]):
        matrix_to_rotvec_into(flat[i], out[i])
    return out.reshape(R.shape[:-2] + (3,))


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Angle (radians, in [0, pi]) of rotation matrices ``(..., 3, 3)``, shape ``(...)``.

    Through :func:`matrix_to_rotvec`'s quaternion, so accurate near 0 and near pi, where
    ``arccos((trace(R) - 1) / 2)`` loses half the digits (at 1e-8 rad it returns 0).
    """
    return np.linalg.norm(matrix_to_rotvec(R), axis=-1)


def angle_between(rotvec_a: np.ndarray, rotvec_b: np.ndarray) -> np.ndarray:
    """Angle (radians) of the rotation from ``rotvec_a`` to ``rotvec_b`` (each (..., 3)), shape (...)."""
    Ra, Rb = rotvec_to_matrix(rotvec_a), rotvec_to_matrix(rotvec_b)
    return rotation_angle(np.swapaxes(Ra, -1, -2) @ Rb)


def compose_rotvec(increment: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """Rotation vector of ``exp([increment]_x) @ exp([rotvec]_x)``: a rotation applied on the left.

    This is how the solvers update ``theta[3:6]``: the step is a small rotation in the camera
    frame, so the update has no gimbal lock whatever the current orientation.

    Parameters
    ----------
    increment, rotvec : ndarray, shape (3,)
    """
    out = np.empty(3)
    compose_rotvec_into(
        np.ascontiguousarray(increment, dtype=np.float64), np.ascontiguousarray(rotvec, dtype=np.float64), out
    )
    return out


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrices ``[v]_x`` with ``[v]_x @ w == cross(v, w)``; (..., 3) -> (..., 3, 3)."""
    v = np.asarray(v, dtype=np.float64)
    out = np.zeros(v.shape[:-1] + (3, 3))
    out[..., 0, 1] = -v[..., 2]
    out[..., 0, 2] = v[..., 1]
    out[..., 1, 0] = v[..., 2]
    out[..., 1, 2] = -v[..., 0]
    out[..., 2, 0] = -v[..., 1]
    out[..., 2, 1] = v[..., 0]
    return out
