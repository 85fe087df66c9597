"""The kernels a tracker runs on: compiled, or the NumPy/SciPy specifications of the hot stages."""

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
# the IK loop run by Python, its four hot stages on their NumPy specifications (its small
# helpers, the damped step on 26 x 26 and the attachment of points, are the same compiled
# functions the fast loop runs), and SciPy's morphology on the whole image
REFERENCE = Backend("reference", lm.INTERPRETED, morphology.SCIPY)
BACKENDS = {b.name: b for b in (FAST, REFERENCE)}
