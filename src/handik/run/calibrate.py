"""The user's own hand from a recording (``handik calibrate``).

The recording is tracked with full DoF and the fit monitor, with the hand model given; of the
frames the monitor trusted, ``n_frames`` spread over the recording are segmented again with
``points`` target points each (many: a fingertip holds few of them). The hand's global scale is
fitted to them first (:func:`handik.solve.calibrate.calibrate_scale`, with each frame's
silhouette: the points alone favour a hand too large), then its proportions
(:func:`handik.solve.proportions.calibrate_proportions`, each phalanx's length, the palm's
length and width), with each frame's silhouette (the tracker's map,
:meth:`handik.solve.silhouette.SilhouetteMap.around_hand`) and a prior along each digit
(:data:`CHAIN_WEIGHT`). The result is a :class:`~handik.hand.model.HandModel` to save as JSON
and track with (``--hand-model``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from handik.hand.model import HandModel
from handik.sensor.sources import FrameSource
from handik.solve.calibrate import ScaleConfig, calibrate_scale
from handik.solve.proportions import ProportionCalibration, ProportionConfig, calibrate_proportions
from handik.solve.silhouette import SilhouetteMap
from handik.tracker import Tracker, TrackerConfig

CHAIN_WEIGHT = 3e-8  # the prior along each digit (ProportionConfig.chain_weight) the command fits with


@dataclass
class HandCalibration:
    """What :func:`calibrate_hand` found: the ``model``, its global ``scale`` and proportions
    (``proportions.factors`` (17,)), the source frames used (``frames``, their indices), the
    frames tracked and trusted, and the mean point distance (m) before and after."""

    model: HandModel
    scale: float
    proportions: ProportionCalibration
    frames: list[int]
    tracked: int
    trusted: int
    distance_before_m: float
    distance_m: float


def calibrate_hand(
    source: FrameSource,
    model: HandModel | None = None,
    n_frames: int = 10,
    points: int = 1000,
    progress: Callable[[], None] | None = None,
    scale_config: ScaleConfig | None = None,
    proportion_config: ProportionConfig | None = None,
) -> HandCalibration:
    """Fit the hand's scale and proportions to ``n_frames`` trusted frames of ``source`` (see
    the module docstring; ``scale_config`` and ``proportion_config``: the two fits' settings,
    by default ``ScaleConfig()`` and ``ProportionConfig(chain_weight=CHAIN_WEIGHT)``).
    ``ValueError`` where the recording has no trusted frame."""
    if n_frames < 1:
        raise ValueError(f"n_frames must be at least 1, got {n_frames}")
    model = model or HandModel.default()
    config = TrackerConfig(method="full")
    tracker = Tracker(model, source.camera, config=config)
    dense = Tracker(model, source.camera, config=replace(config, n_points=points))  # (its segmentation)
    # the frames to keep: the first trusted one at or after each of n_frames places spread
    # evenly over a recording of known length; of a live camera, the first n_frames trusted
    known = source.length is not None
    places = list(np.linspace(0, source.length - 1, n_frames).round().astype(int)) if known else [0] * n_frames
    frames, clouds, maps, thetas, tracked, trusted = [], [], [], [], 0, 0
    c = source.camera
    for frame in source:
        tracked += 1
        if progress is not None:
            progress()
        if not frame.ok:
            continue
        result = tracker.track_segmentation(tracker.preprocess(frame.depth, frame.colour, frame.mask)[0])
        if not result.status.trusted:
            continue
        trusted += 1
        if places and frame.index >= places[0]:
            segmentation, _ = dense.preprocess(frame.depth, frame.colour, frame.mask)
            if segmentation.found:
                frames.append(frame.index)
                clouds.append(segmentation.points)
                maps.append(SilhouetteMap.around_hand(segmentation.depth_m, segmentation.mask,
                                                      (c.fx, c.fy, c.cx, c.cy), max(c.width // 160, 1)))  # fmt: skip
                thetas.append(result.theta.copy())
                places.pop(0)
                while known and places and places[0] <= frame.index:
                    places.pop(0)
        if not places and not known:
            break
    if not frames:
        raise ValueError(f"{source.name}: no frame of its {tracked} was tracked well enough to calibrate the hand")
    scaled = calibrate_scale(model, clouds, np.array(thetas), scale_config, silhouettes=maps)
    config = proportion_config or ProportionConfig(chain_weight=CHAIN_WEIGHT)
    proportions = calibrate_proportions(model.with_scale(scaled.scale), clouds, scaled.thetas, config, silhouettes=maps)
    before = np.mean([np.mean(np.abs(tracker.solver.distances(t, c))) for c, t in zip(clouds, thetas, strict=True)])
    return HandCalibration(proportions.model, scaled.scale, proportions, frames, tracked, trusted, float(before),
                           proportions.distance_m)  # fmt: skip
