"""The kernels a tracker runs on: compiled, or the plain NumPy/SciPy specification."""

from __future__ import annotations

from typing import NamedTuple

from handik.preprocess import morphology
from handik.solve import lm


class Backend(NamedTuple):
    """The kernels a tracker runs on: how its IK loop runs and which binary-image operations
    segment its frames. :data:`FAST` and :data:`REFERENCE` agree to rounding (tested)."""

    name: str
    loop: lm.Loop
    morphology: morphology.Morphology


FAST = Backend("fast", lm.COMPILED, morphology.NUMBA)
REFERENCE = Backend("reference", lm.INTERPRETED, morphology.SCIPY)  # plain NumPy/SciPy: the specification
BACKENDS = {b.name: b for b in (FAST, REFERENCE)}
