"""Named synthetic motion sequences with ground truth, built to be hard (paper section 6.1).

Each scenario is a list of keyframes (a posture, a view of the hand, the frames it takes to get
there and the frames it is held), interpolated with minimum-jerk timing; postures blend
linearly in angle, views by spherical interpolation, and the wrist drifts slowly so the rigid
alignment always has work. They contain what makes tracking hard:

- heavy self-occlusion: fingers curling behind each other, seen from the side (ulnar and
  radial) and from above (the back of the hand facing the camera, as in the paper's top-down
  set-up);
- fast and slow motion (``fast`` reaches each gesture in a quarter of a second at 30 fps);
- natural postures (``natural``): a held-out draw of the default posture corpus, the paper's
  protocol of animating the hand with database postures, under occluding views;
- articulations that a database of natural postures does not contain, which are what the
  adaptive model exists for: single fingers bending on their own, unusual spreads (index and
  middle together, ring and pinky apart), the thumb touching each fingertip in turn.

``benchmark`` chains them into the default evaluation sequence (1238 frames, so that an
adaptive model with a 250-sample buffer has time to adapt).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.optimize

from handik.geometry.rotations import matrix_to_rotvec, rotvec_to_matrix
from handik.hand.kinematics import capsules
from handik.hand.layout import FINGERS, N_PARAMS, N_POSE, POSTURE_NAMES
from handik.hand.model import HandModel

FPS = 30.0
NATURAL_KEYS = 26
DISTANCE_M = 0.45  # wrist distance from the camera


@dataclass(frozen=True)
class Scenario:
    """A ground-truth motion: ``theta`` (n, 26) at ``fps`` frames per second."""

    name: str
    description: str
    theta: np.ndarray
    fps: float = FPS


# -- postures (degrees, as a person reads them) ---------------------------------------------------


def posture(thumb=(0, 0, 0, 0), index=(0, 0, 0, 0), middle=(0, 0, 0, 0), ring=(0, 0, 0, 0), pinky=(0, 0, 0, 0)):
    """20 posture angles (radians) from per-digit degrees ``(abd, base flex, middle flex, distal flex)``."""
    return np.deg2rad(np.concatenate([thumb, index, middle, ring, pinky]).astype(float))


CURLED = (0, 80, 95, 55)
HALF = (0, 45, 55, 30)
STRAIGHT = (0, 0, 0, 0)
THUMB_TUCKED = (58, 30, 35, 20)  # palmar-abducted over the curled fingers, clear of them

POSTURES = {
    "flat": posture(),
    "relaxed": posture((15, 10, 10, 10), (0, 12, 15, 8), (0, 12, 15, 8), (0, 14, 18, 10), (0, 16, 20, 12)),
    "fist": posture(THUMB_TUCKED, CURLED, CURLED, CURLED, CURLED),
    "half-fist": posture((45, 10, 10, 10), HALF, HALF, HALF, HALF),
    "point": posture(THUMB_TUCKED, STRAIGHT, CURLED, CURLED, CURLED),
    "two": posture(THUMB_TUCKED, (10, 0, 0, 0), (-8, 0, 0, 0), CURLED, CURLED),
    "three": posture(THUMB_TUCKED, (8, 0, 0, 0), STRAIGHT, (-8, 0, 0, 0), CURLED),
    "four": posture(THUMB_TUCKED, (10, 0, 0, 0), (3, 0, 0, 0), (-5, 0, 0, 0), (-15, 0, 0, 0)),
    "spread": posture((45, -10, 0, 0), (20, 0, 0, 0), (2, 0, 0, 0), (-15, 0, 0, 0), (-30, 0, 0, 0)),
    # single fingers bending on their own: real hands couple neighbours (ring with middle and
    # pinky), so a synergy space of natural postures cannot express these
    "index-alone": posture(index=(0, 75, 90, 50)),
    "middle-alone": posture(middle=(0, 70, 90, 50)),
    "ring-alone": posture(ring=(0, 60, 80, 45)),
    "pinky-alone": posture(pinky=(0, 70, 90, 50)),
    "ring-pip-only": posture(ring=(0, 0, 90, 60)),
    # unusual spreads
    "vulcan": posture((30, 0, 0, 0), (10, 0, 0, 0), (10, 0, 0, 0), (-15, 0, 0, 0), (-15, 0, 0, 0)),
    "pinky-out": posture(STRAIGHT, (-5, 0, 0, 0), (-5, 0, 0, 0), (-5, 0, 0, 0), (-33, 0, 0, 0)),
    "hook": posture((10, 0, 0, 0), (0, 0, 95, 70), (0, 0, 95, 70), (0, 0, 95, 70), (0, 0, 95, 70)),
}

# Camera views of the hand: rotations applied to the hand before the front view (palm to the
# camera, fingers up), as (axis in the hand frame, degrees).
VIEWS = {
    "front": (),
    "tilted": (("y", -35.0),),  # fingers leaning towards the camera
    "ulnar": (("x", 80.0),),  # pinky side to the camera: fingers hide behind each other
    "radial": (("x", -80.0),),  # thumb side to the camera
    "top": (("x", 180.0), ("y", -20.0)),  # back of the hand to the camera: curled fingers vanish
}


def _view_rotation(model: HandModel, view: str) -> np.ndarray:
    R = rotvec_to_matrix(model.zero_pose()[3:6])
    for axis, degrees in VIEWS[view]:
        e = np.zeros(3)
        e["xyz".index(axis)] = np.deg2rad(degrees)
        R = R @ rotvec_to_matrix(e)
    return R


@lru_cache(maxsize=16)
def touch_posture(model: HandModel, finger: str) -> np.ndarray:
    """A posture (20,) in which the thumb tip touches ``finger``'s tip, pad to pad.

    Solved for the thumb's four angles and the finger's base and middle flexion (the distal
    joint following at 2/3 of the middle one), staying close to a natural opposition posture.
    """
    if finger not in FINGERS[1:]:
        raise ValueError(f"finger must be one of {FINGERS[1:]}, got {finger!r}")
    f = FINGERS.index(finger)
    base = posture((40, 30, 20, 15), *[(0, 35, 45, 30) if i == f else (0, 10, 10, 5) for i in range(1, 5)])
    thumb_dp = model.segment_names.index("thumb_dp")
    finger_dp = model.segment_names.index(f"{finger}_dp")
    theta = model.zero_pose(0.0)
    theta[3:6] = 0.0
    free = [0, 1, 2, 3, 4 * f + 1, 4 * f + 2]

    def unpack(x):
        q = base.copy()
        q[free] = x
        q[4 * f + 3] = q[4 * f + 2] * 2.0 / 3.0
        return q

    def residual(x):
        theta[N_POSE:] = unpack(x)
        _, ends, radii = capsules(model, theta)
        gap = np.linalg.norm(ends[thumb_dp] - ends[finger_dp]) - (radii[thumb_dp] + radii[finger_dp])
        return np.concatenate([[gap * 100.0], 0.05 * (x - base[free])])

    lower = model.lower[N_POSE:][free]
    upper = model.upper[N_POSE:][free]
    fit = scipy.optimize.least_squares(residual, np.clip(base[free], lower, upper), bounds=(lower, upper))
    return unpack(fit.x)


# -- sequences -----------------------------------------------------------------------------------


def _min_jerk(tau: np.ndarray) -> np.ndarray:
    return tau**3 * (10 - 15 * tau + 6 * tau**2)


def keyframe_sequence(model: HandModel, keyframes, seed: int = 0) -> np.ndarray:
    """``theta`` (n, 26) through ``keyframes``: ``(posture (20,), view name, move frames, hold frames)``.

    The first keyframe is the start (its move frames are ignored). A slow wrist drift of a
    few centimetres and degrees is added, deterministic by ``seed``.
    """
    postures, rotations, steps = [], [], []
    for q, view, move, hold in keyframes:
        postures.append(np.asarray(q, dtype=float))
        rotations.append(_view_rotation(model, view))
        steps.append((int(move), int(hold)))
    frames = []
    for k in range(len(postures)):
        move, hold = steps[k]
        if k > 0:
            q0, q1 = postures[k - 1], postures[k]
            R0, R1 = rotations[k - 1], rotations[k]
            relative = matrix_to_rotvec(R1 @ R0.T)
            for s in _min_jerk((np.arange(1, move + 1)) / move):
                frames.append((q0 + s * (q1 - q0), rotvec_to_matrix(s * relative) @ R0))
        frames.extend([(postures[k], rotations[k])] * max(hold, 1 if k == 0 else 0))
    n = len(frames)
    rng = np.random.default_rng(seed)
    phase = rng.uniform(0, 2 * np.pi, 6)
    t = np.arange(n) / FPS
    theta = np.zeros((n, N_PARAMS))
    for i, (q, R) in enumerate(frames):
        wobble = 0.02 * np.sin(0.5 * t[i] + phase[0:3]) * [1.0, 1.0, 0.5]
        tilt = np.deg2rad(8.0) * np.sin(0.4 * t[i] + phase[3:6])
        theta[i, 0:3] = [0.0, 0.04, DISTANCE_M] + wobble
        theta[i, 3:6] = matrix_to_rotvec(rotvec_to_matrix(tilt) @ R)
        theta[i, N_POSE:] = model.clip_to_limits(np.concatenate([np.zeros(N_POSE), q]))[N_POSE:]
    return theta


def _natural_path(model: HandModel, pool: np.ndarray, start: np.ndarray) -> list[np.ndarray]:
    """``NATURAL_KEYS`` postures of ``pool`` in pool order, each reachable from the previous one
    by a straight blend on which no capsules interpenetrate by more than 1 mm."""
    from handik.hand.collision import self_penetration

    theta = np.tile(model.zero_pose(), (10, 1))
    path, current, used = [], start, np.zeros(len(pool), dtype=bool)
    while len(path) < NATURAL_KEYS:
        for j in np.flatnonzero(~used):
            blend = current + np.linspace(0.0, 1.0, 10)[:, None] * (pool[j] - current)
            theta[:, N_POSE:] = blend
            if self_penetration(model, theta).max() <= 1e-3:
                used[j] = True
                path.append(pool[j])
                current = pool[j]
                break
        else:
            raise RuntimeError("no collision-free continuation in the posture pool")
    return path


def _keys(model: HandModel, name: str):
    P = POSTURES
    if name == "single-finger":
        keys = [(P["flat"], "front", 0, 10)]
        for f in ("index", "middle", "ring", "pinky"):
            keys += [(P[f"{f}-alone"], "front", 20, 6), (P["flat"], "front", 20, 4)]
        keys += [(P["ring-pip-only"], "tilted", 25, 8), (P["flat"], "front", 20, 6)]
        return keys
    if name == "spread":
        return [
            (P["flat"], "front", 0, 8), (P["spread"], "front", 20, 8), (P["vulcan"], "front", 20, 10),
            (P["pinky-out"], "tilted", 20, 8), (P["spread"], "front", 15, 6), (P["hook"], "front", 25, 8),
            (P["flat"], "front", 20, 6),
        ]  # fmt: skip
    if name == "thumb-touch":
        keys = [(P["relaxed"], "front", 0, 8)]
        for f in ("index", "middle", "ring", "pinky"):
            keys += [(touch_posture(model, f), "front", 20, 8), (P["relaxed"], "front", 15, 4)]
        keys += [(touch_posture(model, "index"), "radial", 25, 8), (P["relaxed"], "front", 20, 6)]
        return keys
    if name == "occlusion":
        return [
            (P["flat"], "ulnar", 0, 8), (P["fist"], "ulnar", 35, 8), (P["flat"], "ulnar", 30, 4),
            (P["half-fist"], "top", 40, 8), (P["fist"], "top", 25, 8), (P["point"], "top", 25, 8),
            (P["flat"], "radial", 40, 6), (P["fist"], "radial", 30, 8), (P["flat"], "front", 35, 6),
        ]  # fmt: skip
    if name == "natural":
        # the paper's protocol: postures of a posture database (here a held-out draw of the
        # default corpus, so from the distribution the PCA space was learned on), animated and
        # seen from occluding views
        from handik.synergy.corpus import DEFAULT_SEED, default_postures

        views = ("front", "ulnar", "top", "radial", "tilted")
        keys = [(P["relaxed"], "front", 0, 6)]
        for i, q in enumerate(_natural_path(model, default_postures(n=300, seed=DEFAULT_SEED + 1), P["relaxed"])):
            keys.append((q, views[(i // 4) % len(views)], 18, 6))
        return keys
    if name == "fast":
        gestures = ["point", "two", "three", "four", "flat", "fist", "flat", "spread", "point", "flat"]
        return [(P["flat"], "front", 0, 6)] + [(P[g], "front", 8, 3) for g in gestures]
    raise KeyError(name)


DESCRIPTIONS = {
    "single-finger": "one finger bends at a time (index, middle, ring, pinky), then the ring PIP alone",
    "spread": "unusual spreads: wide, index+middle vs ring+pinky, pinky out, hook grip",
    "thumb-touch": "the thumb touches each fingertip in turn, then seen from the thumb side",
    "occlusion": "fists and pointing seen from the pinky side, from above (back of the hand) and the thumb side",
    "fast": "counting gestures reached in a quarter of a second each",
    "natural": "postures of the posture database's distribution (held out), seen from occluding views",
    "benchmark": "all of the above in one sequence (the default evaluation; 1238 frames at 30 fps)",
}
SCENARIO_NAMES = tuple(DESCRIPTIONS)


BENCHMARK_PARTS = ("single-finger", "spread", "occlusion", "thumb-touch", "fast")


def benchmark_parts(model: HandModel | None = None) -> list[tuple[str, int, int]]:
    """``(part name, first frame, end frame)`` of each part of the ``benchmark`` scenario."""
    model = model or HandModel.default()
    out, start = [], 0
    for i, part in enumerate(BENCHMARK_PARTS):
        keys = _keys(model, part)
        first_move = 25 if i > 0 else 0  # the parts are joined by a 25-frame transition
        length = first_move + max(keys[0][3], 1 if i == 0 else 0) + sum(move + hold for _, _, move, hold in keys[1:])
        out.append((part, start, start + length))
        start += length
    return out


def scenario(name: str, model: HandModel | None = None, seed: int = 0) -> Scenario:
    """The named scenario (see :data:`DESCRIPTIONS`) for ``model`` (default hand)."""
    model = model or HandModel.default()
    if name not in DESCRIPTIONS:
        raise ValueError(f"unknown scenario {name!r}; choose one of {', '.join(SCENARIO_NAMES)}")
    if name == "benchmark":
        keys = []
        for part in BENCHMARK_PARTS:
            part_keys = _keys(model, part)
            if keys:  # join the parts with a transition instead of a jump
                q, view, _, hold = part_keys[0]
                part_keys = [(q, view, 25, hold), *part_keys[1:]]
            keys += part_keys
    else:
        keys = _keys(model, name)
    return Scenario(name, DESCRIPTIONS[name], keyframe_sequence(model, keys, seed))


assert len(POSTURE_NAMES) == 20
