"""A posture outside the anchor space is fitted much better after adaptation (paper section 5)."""

import numpy as np

from handik.geometry.capsules import sample_capsule_surface
from handik.hand.kinematics import capsules
from handik.solve.ik import IKSolver
from handik.solve.subspace import Subspace
from handik.synergy.adaptive import AdaptiveSynergy
from handik.synergy.pca import SynergyModel


def test_adaptive_subspace_fits_what_the_anchor_cannot(model):
    synergy = SynergyModel.default().truncated(3)
    P, mu = synergy.components_.T, synergy.mean_
    # a movement the anchor does not contain: the ring finger bending on its own
    ring = np.zeros(20)
    ring[13:16] = [0.8, 1.0, 0.6]
    outside = ring - P @ (P.T @ ring)
    outside /= np.linalg.norm(outside)
    rng = np.random.default_rng(0)
    amounts = rng.uniform(0.3, 1.2, size=400)
    postures = mu + amounts[:, None] * outside + 0.01 * rng.normal(size=(400, 20))
    adaptive = AdaptiveSynergy(synergy, n_correctives=3, buffer_size=250).fit(postures)
    assert adaptive.n_active_ == 3

    truth = model.zero_pose()
    truth[6:] = model.clip_to_limits(np.concatenate([np.zeros(6), mu + 1.0 * outside]))[6:]
    targets, _, normals = sample_capsule_surface(*capsules(model, truth), 800, rng)
    start = model.zero_pose()
    start[6:] = mu
    solver = IKSolver(model)
    pca = solver.solve(targets, start, normals, subspace=Subspace.from_posture_basis(P, mu))
    C = adaptive.components_[: adaptive.n_active_].T
    adapted = solver.solve(targets, start, normals, subspace=Subspace.from_posture_basis(np.hstack([P, C]), mu))
    pca_err = np.rad2deg(np.abs(pca.theta[6:] - truth[6:]).mean())
    adapted_err = np.rad2deg(np.abs(adapted.theta[6:] - truth[6:]).mean())
    print(
        f"PCA (3): {pca.mean_distance_m * 1e3:.2f} mm, {pca_err:.2f} deg; "
        f"adaptive (3+3): {adapted.mean_distance_m * 1e3:.2f} mm, {adapted_err:.2f} deg"
    )
    assert adapted.mean_distance_m < 0.25 * pca.mean_distance_m
    assert adapted_err < 0.25 * pca_err
