"""Learning a synergy model by demonstration (paper section 5.3).

Start from one posture (the mean ``mu``) and an empty anchor; for each demonstrated movement,
let an adaptive model with ``d`` corrective directions (the paper: 1) learn from the movement's
refined postures, then join its correctives into the anchor (``P <- orth([P, C])``) and go on
with the next movement. The result is a :class:`SynergyModel` whose directions are the
demonstrated synergies. Learning from recordings (tracking each one) is
:func:`handik.run.learn.learn_from_recordings`; this module is the synergy side of it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from handik.hand.layout import N_POSTURE
from handik.synergy.adaptive import AdaptiveSynergy, join_anchor
from handik.synergy.pca import SynergyModel


def empty_anchor(initial_posture: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(mean (20,), P (20, 0))``: where learning by demonstration starts, checked."""
    mean = np.asarray(initial_posture, dtype=np.float64)
    if mean.shape != (N_POSTURE,):
        raise ValueError(f"initial_posture must have shape ({N_POSTURE},), got {mean.shape}")
    return mean, np.zeros((N_POSTURE, 0))


def anchor_model(posture_basis: np.ndarray, mean: np.ndarray) -> SynergyModel:
    """The anchor ``P`` (20, l) (columns, possibly none) around ``mean`` (20,) as a
    :class:`SynergyModel` to learn further directions from (variances not known yet: zero)."""
    P = np.asarray(posture_basis, dtype=np.float64)
    return SynergyModel(mean, P.T, np.zeros(P.shape[1]), 0.0)


def join_learned(posture_basis: np.ndarray, learner: AdaptiveSynergy) -> np.ndarray:
    """``orth([P, C])`` (20, l + r): the anchor ``P`` (20, l) with the learner's active
    correctives joined in."""
    C = learner.components_[: learner.n_active_].T
    return join_anchor(posture_basis, C)


def demonstrated_model(posture_basis: np.ndarray, mean: np.ndarray, postures: list[np.ndarray], source: str):
    """The learned directions ``P`` (20, l) as a :class:`SynergyModel`, ordered by the variance
    of the demonstrated ``postures`` (each (n_i, 20)) along them, which is their
    ``explained_variance_`` (the postures' total variance is ``total_variance_``)."""
    if posture_basis.shape[1] == 0:
        raise ValueError("no synergy was learned: the demonstrations never left the initial posture by s_min_rad")
    X = np.concatenate(postures) - mean
    spread = np.var(X @ posture_basis, axis=0)
    order = np.argsort(-spread, kind="stable")  # a SynergyModel lists its directions by variance
    total = float(np.var(X, axis=0).sum())
    return SynergyModel(mean, posture_basis[:, order].T, spread[order], total, len(X), source)


def learn_from_postures(
    demonstrations: Sequence[np.ndarray],
    initial_posture: np.ndarray,
    n_correctives: int = 1,
    buffer_size: int = 250,
    s_min_rad: float = 0.1,
    s_max_rad: float = 3.0,
    centered: bool = True,
) -> SynergyModel:
    """Learn from the (refined) postures of each demonstration, ``(n_i, 20)`` radians, in order.

    Parameters
    ----------
    demonstrations : sequence of ndarray, shape (n_i, 20)
    initial_posture : ndarray, shape (20,)
        The manually defined starting posture; it becomes the model's mean.
    n_correctives : int
        Directions learned per demonstration.
    """
    mean, P = empty_anchor(initial_posture)
    postures = []
    for demo in demonstrations:
        X = np.atleast_2d(np.asarray(demo, dtype=np.float64))
        if X.shape[1] != N_POSTURE:
            raise ValueError(f"each demonstration must have shape (n, {N_POSTURE}), got {X.shape}")
        learner = AdaptiveSynergy(anchor_model(P, mean), n_correctives, buffer_size, s_min_rad, s_max_rad,
                                  "incremental", centered, adapt_before_full=True).fit(X)  # fmt: skip
        P = join_learned(P, learner)
        postures.append(X)
    return demonstrated_model(P, mean, postures, "demonstration")
