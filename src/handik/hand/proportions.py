"""A hand's proportions: the length of each phalanx, and the palm's length and width.

A user's hand is not the default hand scaled: one person's thumb is short, another's fingers are
long for their palm. :func:`with_proportions` makes the model of such a hand from 17 factors
(:data:`PROPORTION_NAMES`), each multiplying one length of the model as it is (1: unchanged):

- a **phalanx** (``thumb_mc`` .. ``pinky_dp``, 15 of them): its capsule's length and the offset
  of the joint at its far end (the next phalanx starts where it ends);
- ``palm_length``: the palm along the hand frame's ``x`` (wrist to knuckles): the offsets of the
  knuckles (MCP joints) and the thumb's CMC joint, and the palm's capsules;
- ``palm_width``: the same across ``y``.

Radii are left as they are, and so are the forearm stub, the joint axes and the limits; angles
mean the same on every such hand. Lengths are in the model's unscaled metres (``scale`` still
multiplies everything).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from handik.hand.model import HandModel

PHALANGES = (
    "thumb_mc", "thumb_pp", "thumb_dp",
    "index_pp", "index_mp", "index_dp", "middle_pp", "middle_mp", "middle_dp",
    "ring_pp", "ring_mp", "ring_dp", "pinky_pp", "pinky_mp", "pinky_dp",
)  # fmt: skip
PROPORTION_NAMES = (*PHALANGES, "palm_length", "palm_width")
N_PROPORTIONS = len(PROPORTION_NAMES)
PALM_SEGMENT_PREFIX = "palm_"


def with_proportions(model: HandModel, factors) -> HandModel:
    """``model`` with each length of :data:`PROPORTION_NAMES` multiplied by its factor
    (``factors`` (17,), positive; 1 leaves a length as it is)."""
    factors = np.asarray(factors, dtype=np.float64)
    if factors.shape != (N_PROPORTIONS,):
        raise ValueError(f"factors must have shape ({N_PROPORTIONS},), got {factors.shape}")
    if not (np.all(np.isfinite(factors)) and np.all(factors > 0)):
        raise ValueError(f"proportion factors must be positive and finite, got {factors}")
    offsets, starts, ends = model.offsets.copy(), model.segment_starts.copy(), model.segment_ends.copy()
    palm = np.array([1.0, 1.0, 1.0])
    palm[0], palm[1] = factors[-2], factors[-1]
    for s, name in enumerate(model.segment_names):
        if name.startswith(PALM_SEGMENT_PREFIX):
            starts[s] *= palm
            ends[s] *= palm
    for j in range(len(model.joint_names)):
        if model.parents[j] == 0:  # a digit's base joint: where the palm places it
            offsets[j] *= palm
    for name, factor in zip(PHALANGES, factors, strict=False):
        s = model.segment_names.index(name)
        joint = model.segment_joints[s]
        starts[s] *= factor
        ends[s] *= factor
        for child in np.flatnonzero(model.parents == joint):
            offsets[child] *= factor
    return replace(model, offsets=offsets, segment_starts=starts, segment_ends=ends)


def proportions_of(model: HandModel, reference: HandModel) -> np.ndarray:
    """The factors (17,) that make ``reference`` into ``model`` (both of one topology; the
    inverse of :func:`with_proportions` for a model made by it)."""
    out = np.empty(N_PROPORTIONS)
    for k, name in enumerate(PHALANGES):
        s = reference.segment_names.index(name)
        out[k] = np.linalg.norm(model.segment_ends[s] - model.segment_starts[s]) / np.linalg.norm(
            reference.segment_ends[s] - reference.segment_starts[s]
        )
    base = np.flatnonzero(reference.parents == 0)
    for axis, k in ((0, -2), (1, -1)):
        ref = reference.offsets[base, axis]
        mask = np.abs(ref) > 1e-6
        out[k] = float(np.median(model.offsets[base, axis][mask] / ref[mask]))
    return out


def lengths_m(model: HandModel) -> np.ndarray:
    """The 17 lengths of :data:`PROPORTION_NAMES` (m, ``scale`` applied), shape (17,): each
    phalanx's capsule length; the palm's length, wrist to the middle finger's knuckle along
    ``x``; its width, the index knuckle to the little finger's across ``y``."""
    out = np.empty(N_PROPORTIONS)
    for k, name in enumerate(PHALANGES):
        s = model.segment_names.index(name)
        out[k] = np.linalg.norm(model.segment_ends[s] - model.segment_starts[s])
    mcp = {name: model.joint_names.index(f"{name}_mcp") for name in ("index", "middle", "pinky")}
    out[-2] = abs(model.offsets[mcp["middle"], 0])
    out[-1] = abs(model.offsets[mcp["index"], 1] - model.offsets[mcp["pinky"], 1])
    return out * model.scale
