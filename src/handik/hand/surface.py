"""Fixed samples of the model surface, attached to joints (for model-to-data correspondences)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from handik.geometry.capsules import sample_capsule_surface
from handik.hand.model import HandModel


class SurfaceSamples(NamedTuple):
    """Points fixed on the capsules, in the frames of the joints they are attached to.

    Attributes
    ----------
    joints : ndarray of int64, shape (m,)
    points : ndarray, shape (m, 3)
        Positions in the joint frames (m, scaled).
    normals : ndarray, shape (m, 3)
        Outward unit normals in the joint frames.
    """

    joints: np.ndarray
    points: np.ndarray
    normals: np.ndarray


def surface_samples(model: HandModel, n: int, seed: int = 0) -> SurfaceSamples:
    """``n`` area-uniform random samples of every capsule's own surface (not just the union's).

    Samples that end up inside another capsule in some posture are filtered by the user at
    that posture, so the set can be made once per model.
    """
    a = model.arrays
    points, seg, normals = sample_capsule_surface(
        a.segment_starts, a.segment_ends, a.segment_radii, n, np.random.default_rng(seed), union=False
    )
    return SurfaceSamples(a.segment_joints[seg], points, normals)
