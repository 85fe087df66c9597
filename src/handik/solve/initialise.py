"""Automatic initialisation: a hand pose from a segmented point cloud, with no marked pose.

The points' principal axes give the hand's frame up to two ambiguities: which way the fingers
point along the longest axis, and whether the palm or the back of the hand faces the camera
(:func:`pose_candidates`). Fitted from those four starts alone, synthetic frames mostly end in
one of two local minima: the model 3 cm in front of the points, which its back explains (plain
closest points do not know which side of the hand the camera saw), or the hand upside down.
So :func:`initialise`

- matches each target only to model points whose normal faces the camera (``view_cos``), then
  polishes each fit with the tracker's plain closest points;
- searches around each of the four axis frames: shifts along the long axis, rolls about it and
  pitches across it, for each of a few starting postures; every start is first fitted rigidly
  on a subset of the points (cheap), the best start of each axis frame and the best of the rest
  are fitted in full, and the fit that explains the points best is kept;
- with a score (the tracker's fit monitor) and ``finger_rounds``, searches the posture of the
  fit kept finger by finger (:func:`finger_search`): a fit from a guessed posture often has the
  hand's pose right and a bend on the wrong finger, a minimum no start near it leaves.

How often it finds the pose, and at what cost: ``docs/recovery.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from handik.geometry.rotations import angle_between, matrix_to_rotvec, rotvec_to_matrix
from handik.hand.layout import N_POSE
from handik.hand.model import HandModel
from handik.solve.ik import IKConfig, IKResult, IKSolver
from handik.solve.subspace import Subspace

# the centroid of a hand's visible points lies about this far distal of the wrist (default hand)
CENTROID_FROM_WRIST_M = 0.06


@dataclass(frozen=True)
class SearchConfig:
    """The starts of :func:`initialise` around each principal-axis frame.

    Attributes
    ----------
    shifts_m : tuple of float
        Wrist shifts along the fingers' direction (m, for the default hand; times the model's
        scale).
    rolls_deg, pitches_deg : tuple of float
        Turns about the fingers' direction and about the hand's radial axis (degrees).
    screen_rounds : int
        Rigid rounds of the cheap first fit of every start.
    keep : int
        Starts fitted in full after the screening: the best (by mean point distance) of each
        of the four principal-axis frames, then the best of the rest, skipping near-duplicates.
    screen_points : int
        The screening fits use an evenly spread subset of this many target points (0: all);
        it ranks the starts about as well at a fraction of the cost.
    finger_rounds : int
        With a ``score``: rounds of :func:`finger_search` on the fit kept (0: off).
    view_cos : float or None
        Without target normals, match each target only to model points whose outward normal
        is within ``arccos(view_cos)`` of the direction from the target to the camera (at the
        origin): the camera saw the side of the hand that faces it. Closest points alone let
        the palm's points be explained by the back of a model placed in front of them, a local
        minimum 3 cm towards the camera that a start 1.5 cm off already falls into. The solvers'
        ``min_normal_cos`` must be set to it (:meth:`screen_config` does; so does
        ``TrackerConfig.initialise_config``). None: plain closest points.
    """

    shifts_m: tuple[float, ...] = (-0.03, 0.0, 0.03)
    rolls_deg: tuple[float, ...] = (-25.0, 0.0, 25.0)
    pitches_deg: tuple[float, ...] = (-25.0, 0.0, 25.0)
    screen_rounds: int = 6
    keep: int = 6
    screen_points: int = 64
    view_cos: float | None = -0.5
    finger_rounds: int = 0

    def __post_init__(self) -> None:
        if self.screen_points < 0:
            raise ValueError(f"screen_points must be 0 (all) or more, got {self.screen_points}")
        if self.finger_rounds < 0:
            raise ValueError(f"finger_rounds must be 0 (off) or more, got {self.finger_rounds}")
        if self.keep < 1 or self.screen_rounds < 1:
            raise ValueError(f"keep and screen_rounds must be at least 1, got {self.keep} and {self.screen_rounds}")
        if not (self.shifts_m and self.rolls_deg and self.pitches_deg):
            raise ValueError("shifts_m, rolls_deg and pitches_deg need at least one value each")

    def screen_config(self) -> IKConfig:
        """The rigid fit of every start (pose only; correspondences gated at 5 cm)."""
        n = self.screen_rounds
        return IKConfig(
            max_rounds=n, iterations_per_round=2, rigid_rounds=n, base_rounds=0, max_distance_m=0.05,
            min_normal_cos=0.0 if self.view_cos is None else self.view_cos,
        )  # fmt: skip


# A scored search keeps the best-scoring fit among those within this of the smallest mean point
# distance: (factor, metres), distance <= factor * smallest + metres.
SCORED_DISTANCE_SLACK = (1.5, 0.001)

# The first version: the four principal-axis frames alone, plain closest points.
AXES_ONLY = SearchConfig(shifts_m=(0.0,), rolls_deg=(0.0,), pitches_deg=(0.0,), keep=4, view_cos=None)


@dataclass
class Initialisation:
    """The best fit, the starts fitted in full, each one's mean point distance (m), and their
    fits (in the order of ``candidates``)."""

    fit: IKResult
    candidates: list[np.ndarray]
    distances_m: list[float]
    fits: list[IKResult] = field(default_factory=list)


def pose_candidates(
    points: np.ndarray,
    model: HandModel,
    posture: np.ndarray,
    shifts_m=(0.0,),
    rolls_deg=(0.0,),
    pitches_deg=(0.0,),
) -> list[np.ndarray]:
    """Thetas (26,) with ``posture`` (20,) from the principal axes of ``points`` (k, 3).

    Fingers either way along the cloud's longest axis, palm towards or away from the camera (at
    the origin): four frames; each turned by every roll (about the fingers' direction) and
    pitch (about the radial axis) and moved by every shift along the fingers' direction, so
    ``4 * len(shifts_m) * len(rolls_deg) * len(pitches_deg)`` thetas (4 with the defaults).
    """
    points = np.asarray(points, dtype=np.float64)
    posture = np.asarray(posture, dtype=np.float64)
    centre = points.mean(axis=0)
    _, axes = np.linalg.eigh((points - centre).T @ (points - centre))  # ascending: also for fewer than 3 points
    long_axis, normal = axes[:, 2], axes[:, 0]
    view = centre / np.linalg.norm(centre)
    normal = normal if normal @ view > 0 else -normal  # points away from the camera
    candidates = []
    for distal in (long_axis, -long_axis):
        for dorsal in (normal, -normal):  # back of the hand away from / towards the camera
            x = distal - (distal @ dorsal) * dorsal
            x /= np.linalg.norm(x)
            R = np.column_stack([x, np.cross(dorsal, x), dorsal])
            for shift in shifts_m:
                for roll in rolls_deg:
                    for pitch in pitches_deg:
                        turn = rotvec_to_matrix(R[:, 0] * np.deg2rad(roll)) @ rotvec_to_matrix(
                            R[:, 1] * np.deg2rad(pitch)
                        )
                        camera_from_hand = turn @ R
                        theta = np.zeros(N_POSE + len(posture))
                        theta[3:6] = matrix_to_rotvec(camera_from_hand)
                        offset = (CENTROID_FROM_WRIST_M - shift) * model.scale
                        theta[0:3] = centre - camera_from_hand[:, 0] * offset
                        theta[N_POSE:] = posture
                        candidates.append(theta)
    return candidates


def initialise(
    solver: IKSolver,
    points: np.ndarray,
    posture: np.ndarray,
    normals: np.ndarray | None = None,
    subspace: Subspace | None = None,
    starts=(),
    search: SearchConfig | None = None,
    screen: IKSolver | None = None,
    score=None,
    seen=None,
) -> Initialisation:
    """Fit the hand to ``points`` from scratch and keep the fit that explains them best.

    Parameters
    ----------
    solver : IKSolver
        The full fit; its configuration should start with rigid rounds (a start's posture is a
        guess).
    points : ndarray, shape (k, 3)
    posture : ndarray, shape (20,) or (p, 20)
        Starting postures (for example a posture database's mean, the flat hand, the last
        posture tracked); every one is tried in every start of the search.
    normals : ndarray, shape (k, 3), optional
    subspace : Subspace, optional
        Fit in this subspace (the starts are projected onto it).
    starts : sequence of ndarray (26,)
        Further starts fitted in full without screening (for example the last pose tracked).
    search : SearchConfig, optional
        The starts around the principal-axis frames (default :class:`SearchConfig`;
        :data:`AXES_ONLY` for the four frames alone). With no more starts than ``search.keep``
        every start is fitted in full without screening.
    screen : IKSolver, optional
        The screening fit (default: one with ``search.screen_config()`` on the solver's model).
    score : callable, optional
        ``score(theta (26,)) -> float``, lower is better: evidence besides the data distance
        (the tracker's fit monitor). The fit kept is then the lowest-scoring of those whose mean
        point distance is within ``SCORED_DISTANCE_SLACK`` of the smallest (a wrong minimum can
        explain the points as well as the right one; the score must not pick one that does not).
    seen : callable, optional
        With ``search.finger_rounds``: the finger search's test of the digits a variant moved
        (see :func:`finger_search`).
    """
    search = SearchConfig() if search is None else search
    points = np.asarray(points, dtype=np.float64)
    given = normals
    if normals is None and search.view_cos is not None:
        normals = view_normals(points)
    postures = np.atleast_2d(np.asarray(posture, dtype=np.float64))
    grid = [
        theta
        for q in postures
        for theta in pose_candidates(points, solver.model, q, search.shifts_m, search.rolls_deg, search.pitches_deg)
    ]
    if len(grid) <= search.keep:  # nothing to screen
        chosen = grid
    else:
        if screen is None:
            screen = IKSolver(solver.model, search.screen_config(), solver.loop)
        # rigid: the starting postures as given, not their projections onto the subspace
        subset = slice(None)
        if 0 < search.screen_points < len(points):
            subset = np.linspace(0, len(points) - 1, search.screen_points).astype(np.int64)
        few, few_normals = points[subset], None if normals is None else normals[subset]
        screened = [screen.solve(few, theta, few_normals) for theta in grid]
        order = np.argsort([f.mean_distance_m for f in screened])
        # the best of each principal-axis frame first (the flips are where a wrong fit looks
        # deceptively good), then the best of the rest
        per_frame = len(search.shifts_m) * len(search.rolls_deg) * len(search.pitches_deg)
        frame_of = (np.arange(len(grid)) // per_frame) % 4
        firsts = [order[frame_of[order] == f][0] for f in range(4)]
        firsts = sorted(firsts, key=lambda i: screened[i].mean_distance_m)[: search.keep]
        chosen = _distinct([screened[i].theta for i in firsts], search.keep)
        chosen = _distinct([screened[i].theta for i in order], search.keep, chosen)
    chosen = chosen + [np.asarray(theta, dtype=np.float64) for theta in starts]
    fits = []
    for theta in chosen:
        fit = solver.solve(points, theta, normals, subspace)
        if normals is not given:  # into the basin with the view rule, then the tracker's own energy
            fit = solver.solve(points, fit.theta, given, subspace)
        fits.append(fit)
    distances = [f.mean_distance_m for f in fits]
    best = fits[int(np.argmin(distances))]
    if score is not None:
        factor, extra_m = SCORED_DISTANCE_SLACK
        limit_m = factor * best.mean_distance_m + extra_m
        eligible = [f for f in fits if f.mean_distance_m <= limit_m]
        best = min(eligible, key=lambda f: score(f.theta))
        if search.finger_rounds:
            best = finger_search(
                solver, points, best, given, score, search.finger_rounds, limit_m, normals, subspace, seen
            )
    return Initialisation(best, chosen, distances, fits)


def finger_variants(theta: np.ndarray) -> list[np.ndarray]:
    """The starts :func:`finger_search` tries from ``theta`` (26,), the pose kept: adjacent
    fingers (index-middle, middle-ring, ring-pinky) swapped, all four angles and the three
    flexions alone (a bend fitted to the neighbour of the finger that made it), and each digit's
    flexions set to zero (a finger bent where the points are explained by another one);
    11 thetas (26,). The digits each one changes: :data:`FINGER_VARIANT_DIGITS`."""
    theta = np.asarray(theta, dtype=np.float64)
    whole = [slice(N_POSE + 4 * d, N_POSE + 4 * d + 4) for d in range(5)]
    flexion = [slice(N_POSE + 4 * d + 1, N_POSE + 4 * d + 4) for d in range(5)]  # (the thumb's cmc_flex, mcp, ip)
    variants = []
    for parts in (whole, flexion):
        for d in range(1, 4):
            v = theta.copy()
            v[parts[d]], v[parts[d + 1]] = theta[parts[d + 1]], theta[parts[d]]
            variants.append(v)
    for d in range(5):
        v = theta.copy()
        v[flexion[d]] = 0.0
        variants.append(v)
    return variants


FINGER_VARIANT_DIGITS = tuple((d, d + 1) for d in range(1, 4)) * 2 + tuple((d,) for d in range(5))
"""The digits (0 thumb .. 4 pinky) each start of :func:`finger_variants` changes, in its order."""


def finger_search(
    solver: IKSolver,
    points: np.ndarray,
    fit: IKResult,
    normals: np.ndarray | None,
    score,
    rounds: int,
    max_distance_m: float,
    first_normals: np.ndarray | None = None,
    subspace: Subspace | None = None,
    seen=None,
) -> IKResult:
    """A greedy search of the posture of ``fit`` finger by finger: each round fits every
    :func:`finger_variants` start as :func:`initialise` fits its starts (with ``first_normals``
    (k, 3), the view rule's, first where given, then with ``normals``) and moves to the one
    ``score(theta) -> float`` rates lowest if it is lower than the current fit's and its mean
    point distance is at most ``max_distance_m`` (m); stops after ``rounds`` rounds or when no
    variant is better. Returns the fit reached (``fit`` itself if none was better).

    ``seen(theta (26,), digits) -> bool``, where given, must also hold for a variant's fit and
    the digits the variant changed (:data:`FINGER_VARIANT_DIGITS`): the tracker's test that
    the camera sees those digits where the fit put them. A digit the camera does not see
    leaves the score as it is wherever it lies, so the lowest score may put it anywhere (on
    the `natural` scenario such moves of hidden fingers cost 1.2 degrees of mean error)."""
    best, best_score = fit, score(fit.theta)
    for _ in range(rounds):
        tried = []
        for theta, digits in zip(finger_variants(best.theta), FINGER_VARIANT_DIGITS, strict=True):
            candidate = solver.solve(points, theta, first_normals if first_normals is not None else normals, subspace)
            if first_normals is not None and first_normals is not normals:
                candidate = solver.solve(points, candidate.theta, normals, subspace)
            if candidate.mean_distance_m <= max_distance_m and (seen is None or seen(candidate.theta, digits)):
                tried.append((score(candidate.theta), candidate))
        if not tried:
            break
        value, candidate = min(tried, key=lambda t: t[0])
        if value >= best_score:
            break
        best, best_score = candidate, value
    return best


def view_normals(points: np.ndarray) -> np.ndarray:
    """Unit vectors (k, 3) from ``points`` (k, 3) towards the camera at the origin."""
    return -points / np.linalg.norm(points, axis=-1, keepdims=True)


def _distinct(thetas, keep: int, taken=None, position_m: float = 0.02, angle_deg: float = 15.0) -> list:
    """``taken`` and then ``thetas`` (best first) up to ``keep`` in all, skipping poses within
    ``position_m`` and ``angle_deg`` of one already taken (screened starts often converge to
    the same pose)."""
    taken = list(taken or [])
    if len(taken) >= keep:
        return taken[:keep]
    limit = np.deg2rad(angle_deg)
    for theta in thetas:
        duplicate = False
        for other in taken:
            close = np.linalg.norm(theta[0:3] - other[0:3]) < position_m
            if close and angle_between(other[3:6], theta[3:6]) < limit:
                duplicate = True
                break
        if not duplicate:
            taken.append(theta)
            if len(taken) == keep:
                break
    return taken
