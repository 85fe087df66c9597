"""Automatic initialisation: a hand pose from a segmented point cloud, with no marked pose.

The points' principal axes give the hand's frame up to two ambiguities: which way the fingers
point along the longest axis, and whether the palm or the back of the hand faces the camera.
Each of the four candidates is fitted (rigid rounds, then all parameters) and the one that
explains the points best is kept.

Measured: on the 19 real RealSense frames of ``../shared/data/depth`` every frame fits from
scratch to a mean point distance of 2.5-3.3 mm. On synthetic frames, whose forearm stub is
longer than the part segmentation keeps, the fingers-versus-forearm choice still goes wrong
in some views (the next step: more roll candidates, scored in both directions).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handik.geometry.rotations import matrix_to_rotvec
from handik.hand.layout import N_POSE
from handik.hand.model import HandModel
from handik.solve.ik import IKResult, IKSolver
from handik.solve.subspace import Subspace

# the centroid of a hand's visible points lies about this far distal of the wrist (default hand)
CENTROID_FROM_WRIST_M = 0.06


@dataclass
class Initialisation:
    """The best candidate's fit, the candidates, and each one's mean point distance (m)."""

    fit: IKResult
    candidates: list[np.ndarray]
    distances_m: list[float]


def pose_candidates(points: np.ndarray, model: HandModel, posture: np.ndarray) -> list[np.ndarray]:
    """Four thetas (26,) with ``posture`` (20,): fingers either way along the cloud's longest axis,
    palm towards or away from the camera (at the origin)."""
    points = np.asarray(points, dtype=np.float64)
    centre = points.mean(axis=0)
    _, _, Vt = np.linalg.svd(points - centre, full_matrices=False)
    long_axis, normal = Vt[0], Vt[2]
    view = centre / np.linalg.norm(centre)
    normal = normal if normal @ view > 0 else -normal  # points away from the camera
    candidates = []
    for distal in (long_axis, -long_axis):
        for dorsal in (normal, -normal):  # back of the hand away from / towards the camera
            x = distal - (distal @ dorsal) * dorsal
            x /= np.linalg.norm(x)
            R = np.column_stack([x, np.cross(dorsal, x), dorsal])
            theta = np.zeros(N_POSE + len(posture))
            theta[3:6] = matrix_to_rotvec(R)
            theta[0:3] = centre - x * CENTROID_FROM_WRIST_M * model.scale
            theta[N_POSE:] = posture
            candidates.append(theta)
    return candidates


def initialise(
    solver: IKSolver,
    points: np.ndarray,
    posture: np.ndarray,
    normals: np.ndarray | None = None,
    subspace: Subspace | None = None,
) -> Initialisation:
    """Fit every candidate of :func:`pose_candidates` with ``solver`` and keep the best.

    Parameters
    ----------
    solver : IKSolver
        Its configuration should start with rigid rounds (the candidates' posture is a guess).
    points : ndarray, shape (k, 3)
    posture : ndarray, shape (20,)
        Starting posture of every candidate (for example a posture database's mean).
    """
    candidates = pose_candidates(points, solver.model, np.asarray(posture, dtype=np.float64))
    best, distances = None, []
    for theta in candidates:
        fit = solver.solve(points, theta, normals, subspace)
        distances.append(fit.mean_distance_m)
        if best is None or fit.mean_distance_m < best.mean_distance_m:
            best = fit
    return Initialisation(best, candidates, distances)
