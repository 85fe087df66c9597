"""Learning a synergy model from recorded demonstrations (``handik learn``, paper section 5.3).

Each recording is one demonstrated movement. It is tracked with the adaptive method in the
synergies learned so far; the adaptive model learns ``n_correctives`` new directions from the
movement's refined postures, which are then joined into the anchor for the next recording
(:mod:`handik.synergy.demonstration`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from handik.hand.layout import N_POSE
from handik.hand.model import HandModel
from handik.sensor.sources import FolderSource
from handik.solve.ik import IKConfig
from handik.synergy.demonstration import anchor_model, demonstrated_model, empty_anchor, join_learned
from handik.synergy.pca import SynergyModel
from handik.tracker import Tracker, TrackerConfig


def learn_from_recordings(
    recordings: Sequence[str | Path],
    initial_posture: np.ndarray,
    n_correctives: int = 1,
    buffer_size: int = 250,
    points: int = 256,
    model: HandModel | None = None,
    progress: Callable[[], None] | None = None,
    refine_rounds: int = 12,
    anchor: SynergyModel | None = None,
) -> SynergyModel:
    """Track each recording folder with the adaptive method in the synergies learned so far,
    learning ``n_correctives`` new ones from it; ``initial_posture`` (20,) becomes the mean.

    The refinement runs longer than in tracking (``refine_rounds``): it is where the new
    movement's information comes from while the subspace cannot yet express it. Both fits keep
    the solver's own negligible damping, not tracking's: a demonstration must be followed where
    the data show it (the learned directions come out further from the demonstrated ones with
    tracking's dampings, ``docs/evaluation.md``). ``progress()`` is called after each frame.
    ``anchor``: a synergy model to start from instead (its directions the anchor, its mean the
    posture; ``initial_posture`` is then not used); the model returned holds them and the new ones.
    """
    model = model or HandModel.default()
    mean, P = empty_anchor(initial_posture)
    if anchor is not None:
        mean, P = np.array(anchor.mean_), np.array(anchor.components_.T)
    postures = []
    for path in recordings:
        source = FolderSource(path)
        config = TrackerConfig(method="adaptive", n_components=P.shape[1], n_correctives=n_correctives,
                               buffer_size=buffer_size, adapt_before_full=True, n_points=points,
                               refine_rounds=refine_rounds, damping=IKConfig.damping,
                               subspace_damping=IKConfig.damping)  # fmt: skip
        start = source.ground_truth[0] if source.ground_truth is not None else None
        if start is None:
            start = model.zero_pose()
            start[N_POSE:] = mean
        tracker = Tracker(model, source.camera, anchor_model(P, mean), config, initial_theta=start)
        refined = []
        for result in tracker.track(source):
            if result.has_hand:
                refined.append(result.refined_theta[N_POSE:])
            if progress is not None:
                progress()
        P = join_learned(P, tracker.adaptive)
        if refined:
            postures.append(np.array(refined))
    return demonstrated_model(P, mean, postures, "demonstration: " + ", ".join(str(p) for p in recordings))
