"""Learning a synergy model by demonstration (paper section 5.3).

Start from one posture (the mean ``mu``) and an empty anchor; for each demonstrated movement,
let an adaptive model with ``d`` corrective directions (the paper: 1) learn from the movement's
refined postures, then join its correctives into the anchor (``P <- orth([P, C])``) and go on
with the next movement. The result is a :class:`SynergyModel` whose directions are the
demonstrated synergies.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from handik.hand.layout import N_POSE, N_POSTURE
from handik.synergy.adaptive import AdaptiveSynergy, join_anchor
from handik.synergy.pca import SynergyModel


def _as_model(anchor: np.ndarray, mean: np.ndarray, postures: list[np.ndarray], source: str) -> SynergyModel:
    if anchor.shape[1] == 0:
        raise ValueError("no synergy was learned: the demonstrations never left the initial posture by s_min")
    X = np.concatenate(postures) - mean
    spread = np.var(X @ anchor, axis=0)
    order = np.argsort(-spread, kind="stable")  # a SynergyModel lists its directions by variance
    variances = np.zeros(N_POSTURE)
    variances[: anchor.shape[1]] = spread[order]
    return SynergyModel(mean, anchor[:, order], variances, len(X), source)


def learn_from_postures(
    demonstrations: Sequence[np.ndarray],
    initial_posture: np.ndarray,
    n_correctives: int = 1,
    buffer_size: int = 250,
    s_min: float = 0.1,
    s_max: float = 3.0,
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
    mean = np.asarray(initial_posture, dtype=np.float64)
    if mean.shape != (N_POSTURE,):
        raise ValueError(f"initial_posture must have shape ({N_POSTURE},), got {mean.shape}")
    anchor = np.zeros((N_POSTURE, 0))
    postures = []
    for demo in demonstrations:
        X = np.atleast_2d(np.asarray(demo, dtype=np.float64))
        if X.shape[1] != N_POSTURE:
            raise ValueError(f"each demonstration must have shape (n, {N_POSTURE}), got {X.shape}")
        learner = AdaptiveSynergy(anchor, mean, n_correctives, buffer_size, s_min, s_max, "incremental", centered,
                                  adapt_before_full=True).fit(X)  # fmt: skip
        anchor = join_anchor(anchor, learner.correctives_[:, : learner.n_active_])
        postures.append(X)
    return _as_model(anchor, mean, postures, "demonstration")


def learn_from_recordings(
    recordings: Sequence[str | Path],
    initial_posture: np.ndarray,
    n_correctives: int = 1,
    buffer_size: int = 250,
    points: int = 256,
    model=None,
    progress=None,
    refine_rounds: int = 12,
) -> SynergyModel:
    """Track each recording (one demonstrated movement each) with the adaptive method in the
    synergies learned so far, learning ``n_correctives`` new ones from it (``handik learn``).

    The refinement runs longer than in tracking (``refine_rounds``): it is where the new
    movement's information comes from while the subspace cannot yet express it. Both fits
    keep the solver's own negligible damping, not tracking's (``TrackerConfig.damping`` and
    ``subspace_damping``, which hold weakly seen joints where they were): a demonstration must
    be followed where the data show it. (With tracking's dampings, the synergies learned in
    ``tests/synergy/test_demonstration.py`` came out 13.8 degrees (pinky) and 33.5 (index)
    from the demonstrated directions, against 7.7 and 39.4 without; with the subspace's alone,
    3.9 and 64.5.)"""
    from handik.hand.model import HandModel
    from handik.sensor.recording import Recording
    from handik.solve.ik import IKConfig
    from handik.tracker import Tracker, TrackerConfig

    model = model or HandModel.default()
    mean = np.asarray(initial_posture, dtype=np.float64)
    anchor = np.zeros((N_POSTURE, 0))
    postures = []
    for path in recordings:
        rec = Recording(path)
        config = TrackerConfig(method="adaptive", n_components=anchor.shape[1], n_correctives=n_correctives,
                               buffer_size=buffer_size, adapt_before_full=True, n_points=points,
                               refine_rounds=refine_rounds, damping=IKConfig.damping,
                               subspace_damping=IKConfig.damping)  # fmt: skip
        start = rec.ground_truth[0] if rec.ground_truth is not None else None
        if start is None:
            start = model.zero_pose()
            start[N_POSE:] = mean
        tracker = Tracker(model, rec.camera, anchor, mean, config, initial_theta=start)
        refined = []
        for i in range(len(rec)):
            result = tracker.process(rec.depth(i), rec.color(i))
            if result.has_hand:
                refined.append(result.refined_theta[N_POSE:])
            if progress is not None:
                progress()
        learner = tracker.adaptive
        anchor = join_anchor(anchor, learner.correctives_[:, : learner.n_active_])
        if refined:
            postures.append(np.array(refined))
    return _as_model(anchor, mean, postures, "demonstration: " + ", ".join(str(p) for p in recordings))
