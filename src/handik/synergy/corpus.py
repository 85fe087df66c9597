"""The default posture corpus: natural hand postures generated inside the package.

A fresh install needs a posture database before it can build the PCA anchor (paper section 4),
so the package generates one, deterministically from a seed (about 0.3 s; cached). Real
recordings (see :mod:`handik.synergy.postures`) replace it where they exist. The corpus holds
posture angles only, no pose. ``docs/postures.md`` compares its spectrum with a real database.

How it is made
--------------
Every posture is drawn from one of twelve *families* of grasps and gestures, each a template
with one or two latent parameters drawn uniformly (how closed the grasp is, how far the fingers
spread, which fingers are folded):

========== ==================================================================================
flat       open hand, fingers together, slight hyperextension at MCP and DIP
spread     open hand, fingers and thumb abducted (fan pattern index +, middle ~0, ring/pinky -)
relaxed    the resting cascade: each finger a little more flexed than its radial neighbour
fist       loose to tight, thumb across the middle phalanges of index and middle
power      cylindrical power grasp, object diameter from about 7 cm to 2 cm, thumb opposed
sphere     spherical grasp: spread, moderately flexed fingers, palmar-abducted thumb
hook       hook grasp (carrying a bag): PIP/DIP flexed, MCP nearly straight, thumb relaxed
pinch      thumb tip on index tip (tip to pad pinch), remaining fingers from open (OK sign)
           to curled
tripod     thumb on the tips of index and middle (writing / three-jaw chuck)
lateral    key pinch: thumb pad on the radial side of the curled index
pointing   index extended or slightly flexed, the others folded, thumb up or over the middle
counting   one to five, both styles: index first (thumb holding the folded fingers, thumb
           across the palm for four) and thumb first
========== ==================================================================================

plus *transitions* (12 %): linear blends between an open posture (flat, relaxed, spread) and a
posture of any family, standing in for the movements between postures that a recording holds.
Thumb angles of the contact families were found by placing the thumb tip on its target on the
default capsule hand (:meth:`handik.hand.model.HandModel.default`) with 2 mm clearance.

Couplings, applied to every family: neighbouring fingers flex together (each finger's MCP and
PIP flexion is pulled towards its neighbours' mean by a random 0-20 %, except fingers the thumb
holds folded); fingers converge as they flex (abduction shrinks by up to 60 % at 90 degrees
MCP flexion); DIP follows PIP (``dip = k * pip``, ``k`` uniform in [0.55, 0.8] per posture).

Variation: Gaussian noise per angle (4 degrees flexion, 2 degrees abduction, 3 degrees thumb),
clipped into the default model's joint limits. Where the noise makes non-adjacent capsules of
the default hand overlap by more than ``max_penetration_m`` (1 mm), it is redrawn up to four
times, after which the posture keeps its noise-free angles (how many still overlap:
``docs/postures.md``). The postures are shuffled, so any slice samples every family.

What it does not contain
------------------------
Postures that the adaptive model of paper section 5 has to learn online: DIP flexed with the
PIP straight, or PIP and DIP moving independently; a single finger folded alone with both
neighbours straight (ring alone, the "horns", the Vulcan salute's split); crossed fingers;
abduction beyond the spread template (index 20, pinky -28 degrees); a thumb hyperextended or
opposed to the ring or pinky tip; sign-language hand shapes beyond counting; person-specific
styles (one default hand). It is also cleaner than a recording: no sensor noise or drift, no
values outside the default model's limits, and less DIP variation than ``fingerfist.txt``.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from handik.hand.collision import self_penetration
from handik.hand.layout import N_PARAMS, N_POSE
from handik.hand.model import HandModel

DEFAULT_SIZE = 6000
DEFAULT_SEED = 2014
MAX_PENETRATION_M = 1e-3

FAMILIES: tuple[str, ...] = (
    "flat", "spread", "relaxed", "fist", "power", "sphere", "hook",
    "pinch", "tripod", "lateral", "pointing", "counting", "transition",
)  # fmt: skip
_WEIGHTS = (0.07, 0.06, 0.08, 0.09, 0.11, 0.06, 0.04, 0.10, 0.06, 0.05, 0.06, 0.10)  # transitions take the rest
_OPEN = (0, 1, 2)  # families a transition starts from

# Thumb keyframes (thumb_cmc_abd, thumb_cmc_flex, thumb_mcp_flex, thumb_ip_flex), degrees, at the
# family's closure parameter 0, 0.5, 1 (see the module docstring for how they were found).
_THUMB_KEYS = {
    "pinch": ((8, 20, 17, 9), (24, 20, 20, 10), (30, 14, 20, 18)),
    "tripod": ((13, 26, 20, 9), (26, 24, 22, 11), (37, 14, 31, 46)),
    "lateral": ((1, 10, 15, 11), (10, 10, 20, 20), (12, 10, 20, 50)),
    "fist": ((35, 2, 55, 65), (29, 1, 55, 70), (32, -1, 65, 68)),
    "power": ((40, 15, 15, 10), (35, 10, 28, 25), (30, 5, 40, 40)),
}
# Thumb holding the folded fingers (closure 0, 0.5, 1) when one, two or three fingers are extended
# (over the middle, ring, pinky middle phalanx), and across the palm when four are.
_THUMB_HOLD = (
    ((22, 1, 55, 51), (31, 3, 64, 52), (29, 4, 65, 53)),
    ((22, 10, 64, 49), (33, 15, 64, 51), (32, 17, 65, 52)),
    ((25, 30, 60, 50), (33, 29, 65, 51), (33, 31, 65, 51)),
    ((5, 50, 35, 25),) * 3,
)
_NOISE_RAD = np.radians(np.concatenate([[3.0] * 4, np.tile([2.0, 4.0, 4.0, 4.0], 4)]))  # per angle
_REDRAWS = 4
_SPREAD_PATTERN = np.array([20.0, 4.0, -12.0, -28.0])  # finger MCP abduction at full spread, degrees


class Corpus(NamedTuple):
    """The generated posture database.

    Attributes
    ----------
    postures : ndarray, shape (n, 20)
        Posture angles (rad) in the order of :data:`handik.hand.layout.POSTURE_NAMES`; read-only.
    family : ndarray of int64, shape (n,)
        Index into :data:`FAMILIES` of the family each posture was drawn from.
    seed : int
    """

    postures: np.ndarray
    family: np.ndarray
    seed: int


def default_corpus(
    n: int = DEFAULT_SIZE, seed: int = DEFAULT_SEED, max_penetration_m: float | None = MAX_PENETRATION_M
) -> Corpus:
    """The default posture corpus: ``n`` postures, the same for the same arguments.

    Parameters
    ----------
    n : int
        Number of postures (at least one per family).
    seed : int
    max_penetration_m : float or None
        Largest self-penetration of the default capsule hand that the natural variation may
        cause (see :func:`handik.hand.collision.self_penetration`); None keeps every draw.

    Cached, so repeated calls are free; the arrays are read-only.
    """
    if int(n) < len(FAMILIES):
        raise ValueError(f"the default corpus needs at least {len(FAMILIES)} postures, got n={n}")
    return _generate(int(n), int(seed), None if max_penetration_m is None else float(max_penetration_m))


def default_postures(n: int = DEFAULT_SIZE, seed: int = DEFAULT_SEED) -> np.ndarray:
    """Just the ``(n, 20)`` posture angles (rad) of :func:`default_corpus`."""
    return default_corpus(n, seed).postures


@lru_cache(maxsize=4)
def _generate(n: int, seed: int, max_penetration_m: float | None) -> Corpus:
    rng = np.random.default_rng(seed)
    counts = [int(w * n) for w in _WEIGHTS]
    builders = (_flat, _spread, _relaxed, _fist, _power, _sphere, _hook, _pinch, _tripod, _lateral,
                _pointing, _counting)  # fmt: skip
    parts = [_couple(rng, *build(rng, k)) for build, k in zip(builders, counts, strict=True)]
    family = np.repeat(np.arange(len(builders)), counts)
    # transitions: blend an open posture with one of any family, before the noise
    m = n - sum(counts)
    clean = np.concatenate(parts)
    open_rows = np.flatnonzero(np.isin(family, _OPEN))
    a = clean[rng.choice(open_rows, m)]
    b = clean[rng.integers(0, len(clean), m)]
    t = rng.uniform(0.0, 1.0, (m, 1))
    postures = np.concatenate([clean, (1.0 - t) * a + t * b])  # degrees
    family = np.concatenate([family, np.full(m, len(FAMILIES) - 1)])
    model = HandModel.default()
    postures = _noisy_valid_postures(rng, model, np.radians(postures), max_penetration_m)
    order = rng.permutation(n)  # any slice is a fair sample of every family
    postures, family = postures[order], family[order]
    postures.setflags(write=False)
    family.setflags(write=False)
    return Corpus(postures, family, seed)


# -- coupling and variation ---------------------------------------------------------------------


def _noisy_valid_postures(rng, model: HandModel, clean: np.ndarray, max_penetration_m: float | None) -> np.ndarray:
    """``clean (n, 20)`` (rad) plus noise, clipped into the limits; the noise of postures whose
    capsules interpenetrate by more than ``max_penetration_m`` is redrawn a few times, and those
    still penetrating keep their noise-free (clipped) angles."""
    lower, upper = model.lower[N_POSE:], model.upper[N_POSE:]
    noisy = np.clip(_add_noise(rng, clean), lower, upper)
    if max_penetration_m is None:
        return noisy
    theta = np.zeros((len(clean), N_PARAMS))
    rows = np.arange(len(clean))
    for _ in range(_REDRAWS):
        theta[rows, N_POSE:] = noisy[rows]
        rows = rows[self_penetration(model, theta[rows]) > max_penetration_m]
        if len(rows) == 0:
            return noisy
        noisy[rows] = np.clip(_add_noise(rng, clean[rows]), lower, upper)
    theta[rows, N_POSE:] = noisy[rows]
    rows = rows[self_penetration(model, theta[rows]) > max_penetration_m]
    noisy[rows] = np.clip(clean[rows], lower, upper)
    return noisy


def _couple(rng, thumb, mcp, pip, abd, held=None) -> np.ndarray:
    """Apply the joint couplings to family templates and assemble ``(k, 20)`` angles (degrees).

    ``thumb (k, 4)``; ``mcp, pip, abd (k, 4)`` for index, middle, ring, pinky; ``held (k, 4)``
    marks fingers the thumb holds folded, which their neighbours do not pull.
    """
    k = len(mcp)
    pull = rng.uniform(0.0, 0.2, (k, 1))  # neighbouring fingers flex together
    if held is not None:
        pull = np.where(held, 0.0, pull)
    mcp = mcp + pull * (_neighbour_mean(mcp) - mcp)
    pip = pip + pull * (_neighbour_mean(pip) - pip)
    abd = abd * (1.0 - 0.6 * np.clip(mcp / 90.0, 0.0, 1.0))  # fingers converge as they flex
    dip = rng.uniform(0.55, 0.8, (k, 1)) * pip  # DIP follows PIP
    out = np.empty((k, 20))
    out[:, 0:4] = thumb
    out[:, 4::4], out[:, 5::4], out[:, 6::4], out[:, 7::4] = abd, mcp, pip, dip
    return out


def _neighbour_mean(x: np.ndarray) -> np.ndarray:
    padded = np.concatenate([x[:, :1], x, x[:, -1:]], axis=1)  # the border fingers have one neighbour
    return 0.5 * (padded[:, :-2] + padded[:, 2:])


def _add_noise(rng, postures: np.ndarray) -> np.ndarray:
    return postures + rng.normal(size=postures.shape) * _NOISE_RAD


def _lerp(a, b, t):
    return (1.0 - t) * np.asarray(a, dtype=float) + t * np.asarray(b, dtype=float)


def _thumb_keys(keys, t: np.ndarray) -> np.ndarray:
    """Piecewise-linear thumb keyframes at ``t (k, 1)`` in [0, 1] -> ``(k, 4)`` degrees."""
    keys = np.asarray(keys, dtype=float)
    grid = np.linspace(0.0, 1.0, len(keys))
    return np.stack([np.interp(t[:, 0], grid, keys[:, j]) for j in range(4)], axis=1)


def _u(rng, k, lo, hi, width=1):
    return rng.uniform(lo, hi, (k, width))


# -- families: each returns thumb (k, 4), mcp (k, 4), pip (k, 4), abd (k, 4), degrees ------------


def _flat(rng, k):
    thumb = np.hstack([_u(rng, k, -8, 8), _u(rng, k, -8, 5), _u(rng, k, -5, 10), _u(rng, k, -10, 10)])
    return thumb, _u(rng, k, -12, 5, 4), _u(rng, k, -4, 5, 4), _u(rng, k, -3, 3, 4)


def _spread(rng, k):
    s = _u(rng, k, 0.4, 1.0)
    thumb = np.hstack([_lerp(0, -15, s), _lerp(-5, -22, s), _u(rng, k, -5, 10), _u(rng, k, -10, 5)])
    return thumb, _u(rng, k, -10, 10, 4), _u(rng, k, -3, 8, 4), s * _SPREAD_PATTERN


def _relaxed(rng, k):
    b = _u(rng, k, 8, 35)
    cascade = np.array([0.0, 5.0, 10.0, 15.0])
    thumb = np.hstack([_u(rng, k, 5, 25), _u(rng, k, 0, 15), _u(rng, k, 5, 20), _u(rng, k, 5, 20)])
    return thumb, b + cascade, 1.3 * b + cascade, _u(rng, k, 0.0, 0.4) * _SPREAD_PATTERN


def _fist(rng, k):
    c = _u(rng, k, 0, 1)
    ones = np.ones((1, 4))
    return _thumb_keys(_THUMB_KEYS["fist"], c), _lerp(70, 88, c) * ones, _lerp(90, 105, c) * ones, np.zeros((k, 4))


def _power(rng, k):
    c = _u(rng, k, 0, 1)  # 0: about 7 cm diameter, 1: about 2 cm
    ulnar = np.array([0.0, 0.0, 4.0, 8.0])  # ring and pinky wrap a little more
    mcp, pip = _lerp(30, 65, c) + ulnar, _lerp(40, 85, c) + ulnar
    return _thumb_keys(_THUMB_KEYS["power"], c), mcp, pip, np.zeros((k, 4))


def _sphere(rng, k):
    c, s = _u(rng, k, 0, 1), _u(rng, k, 0.3, 0.7)
    thumb = np.hstack([_u(rng, k, 40, 50), _u(rng, k, 10, 20), _u(rng, k, 5, 15), _u(rng, k, 5, 15)])
    return thumb, _lerp(25, 45, c) * np.ones(4), _lerp(30, 55, c) * np.ones(4), s * _SPREAD_PATTERN


def _hook(rng, k):
    thumb = np.hstack([_u(rng, k, -8, 5), _u(rng, k, -5, 5), _u(rng, k, 0, 10), _u(rng, k, 0, 10)])
    return thumb, _u(rng, k, 0, 15) * np.ones(4), _u(rng, k, 70, 95) * np.ones(4), np.zeros((k, 4))


def _pinch(rng, k):
    c, o = _u(rng, k, 0, 1), _u(rng, k, 0, 1)  # index closure; the others from open (OK sign) to curled
    mcp = np.hstack([_lerp(35, 60, c), _lerp(5, 30, o) * np.ones(3)])
    pip = np.hstack([_lerp(35, 55, c), _lerp(5, 40, o) * np.ones(3)])
    return _thumb_keys(_THUMB_KEYS["pinch"], c), mcp, pip, np.zeros((k, 4))


def _tripod(rng, k):
    c = _u(rng, k, 0, 1)
    mcp = np.hstack([_lerp(40, 60, c), _lerp(40, 60, c), _u(rng, k, 40, 55), _u(rng, k, 45, 60)])
    pip = np.hstack([_lerp(40, 55, c), _lerp(45, 60, c), _u(rng, k, 50, 65), _u(rng, k, 55, 70)])
    abd = np.array([-2.0, 2.0, 0.0, 0.0]) * np.ones((k, 1))
    return _thumb_keys(_THUMB_KEYS["tripod"], c), mcp, pip, abd


def _lateral(rng, k):
    c = _u(rng, k, 0, 1)
    ones = np.ones((1, 4))
    return _thumb_keys(_THUMB_KEYS["lateral"], c), _lerp(45, 65, c) * ones, _lerp(70, 90, c) * ones, np.zeros((k, 4))


def _folded_fingers(rng, k, n_extended: np.ndarray):
    """Thumb holding the folded fingers, MCP and PIP (all ``(k, 4)``, degrees) when the first
    ``n_extended (k,)`` fingers (index first) are extended and the others folded as in a fist."""
    c = _u(rng, k, 0, 1)
    extended = np.arange(4)[None, :] < n_extended[:, None]
    mcp = np.where(extended, _u(rng, k, -5, 10, 4), _lerp(70, 88, c))
    pip = np.where(extended, _u(rng, k, 0, 10, 4), _lerp(90, 105, c))
    held = np.stack([_thumb_keys(keys, c) for keys in _THUMB_HOLD])  # (4, k, 4)
    thumb = held[np.clip(n_extended - 1, 0, 3), np.arange(k)]
    return thumb, mcp, pip, extended


def _thumb_out(rng, k):
    return np.hstack([_u(rng, k, -12, 0), _u(rng, k, -18, -5), _u(rng, k, 0, 10), _u(rng, k, 0, 10)])


def _pointing(rng, k):
    held, mcp, pip, _ = _folded_fingers(rng, k, np.ones(k, dtype=np.int64))
    mcp[:, 0], pip[:, 0] = rng.uniform(0, 20, k), rng.uniform(0, 20, k)
    gun = rng.random((k, 1)) < 0.5  # thumb up ("gun") or over the middle finger
    thumb = np.where(gun, _thumb_out(rng, k), held)
    return thumb, mcp, pip, np.zeros((k, 4)), ~gun & (np.arange(4) > 0)


def _counting(rng, k):
    count = rng.integers(1, 6, k)
    thumb_first = rng.random(k) < 0.4
    # index first extends `count` fingers (the thumb folds for four); thumb first extends count - 1
    n_fingers = np.where(thumb_first, count - 1, np.minimum(count, 4))
    held, mcp, pip, extended = _folded_fingers(rng, k, n_fingers)
    thumb_out = (thumb_first | (count == 5))[:, None]
    thumb = np.where(thumb_out, _thumb_out(rng, k), held)
    abd = extended * _u(rng, k, 0.1, 0.5) * _SPREAD_PATTERN  # extended fingers part a little (V sign)
    return thumb, mcp, pip, abd, ~thumb_out & ~extended
