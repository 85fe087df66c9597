"""The model-to-data evidence of one fit as residuals, for the calibrations' objectives.

The tracker's IK takes the silhouette and free-space terms as correspondences inside its
compiled loop (:mod:`handik.solve.silhouette`, :mod:`handik.solve.free_space`); a calibration
compares hands of different shapes by an objective instead, and needs the same evidence as
distances: for each model sample (:func:`handik.solve.silhouette.model_samples`) how far it
lies outside the frame's silhouette (to the nearest hand pixel at its own depth), and how far
its front surface lies in front of the measured depth (where it is more than a margin in
front; the distance it would be moved back along its viewing ray). A hand too long or too
large costs nothing in the data term (data to model only): its fingertips end where the
camera saw nothing (outside) or, folded over the hand, in front of what it measured there
(in front).

Units: metres; the camera frame of :mod:`handik.hand.kinematics`.
"""

from __future__ import annotations

import numpy as np

from handik.hand.kinematics import kinematics
from handik.hand.model import HandModel
from handik.solve.free_space import free_space_targets
from handik.solve.silhouette import SilhouetteMap, model_sample_radii, model_samples, silhouette_targets


class SampleResiduals:
    """The samples of one hand (:func:`model_samples`, their radii), for :meth:`of`."""

    def __init__(self, hand: HandModel) -> None:
        self.hand = hand
        self.joints, self.local = model_samples(hand)
        self.radii = model_sample_radii(hand)

    def __len__(self) -> int:
        return len(self.joints)

    def of(
        self, theta: np.ndarray, silhouette: SilhouetteMap, margin_m: float = 0.005
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(outside, in_front)``, each (n,) m, of the pose ``theta`` (26,) against the frame's
        ``silhouette``: each sample's distance outside it (0 inside), and the distance its front
        lies more than ``margin_m`` in front of the measured depth (0 where not, and where the
        map has no depth)."""
        frames = kinematics(self.hand, np.asarray(theta, dtype=np.float64)).frames
        at = (frames[self.joints, :3, :3] @ self.local[..., None] + frames[self.joints, :3, 3:])[..., 0]
        n = len(self.joints)
        targets, weights = np.empty((n, 3)), np.empty(n)
        inside, nearest_v, nearest_u, grid = silhouette.arrays()
        silhouette_targets(frames, self.joints, self.local, inside, nearest_v, nearest_u, grid, 1.0, targets, weights)
        outside = np.where(weights > 0, np.linalg.norm(targets - at, axis=1), 0.0)
        if silhouette.depth is None:
            return outside, np.zeros(n)
        # (free_space_targets sets only the samples in front: the others keep target = sample)
        targets[:], weights[:] = at, 0.0
        free_space_targets(frames, self.joints, self.local, self.radii, inside, silhouette.depth, grid, 1.0, margin_m,
                           targets, weights)  # fmt: skip
        in_front = np.where(weights > 0, np.linalg.norm(targets - at, axis=1), 0.0)
        return outside, in_front
