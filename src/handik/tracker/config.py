"""Tracker settings: the method, the synergy model's sizes, the fits' rounds and dampings,
recovery and hand-size calibration (defaults are the paper's where it gives them)."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from handik.hand.layout import N_POSTURE
from handik.hand.model import check_scale
from handik.preprocess.segment import SegmentConfig
from handik.solve.calibrate import ScaleConfig
from handik.solve.ik import IKConfig
from handik.solve.initialise import SearchConfig
from handik.tracker.handedness import HAND_CHOICES
from handik.tracker.monitor import MonitorConfig

METHODS = ("full", "pca", "pca-refine", "adaptive", "adaptive-soft")
ADAPTIVE_METHODS = ("adaptive", "adaptive-soft")  # the methods with an adaptive synergy model
FULL_SPACE_METHODS = ("full", "adaptive-soft")  # the methods fitted in the full space
# the energy terms beyond the paper (issue 16), and their weights where a method uses them
# unless told otherwise: together they make adaptive-soft the most accurate method on every
# condition of docs/evaluation.md (section 5); the other methods keep the paper's energy
TERMS = ("velocity_weight", "silhouette_weight", "free_space_weight", "collision_weight")
TERM_DEFAULTS = {
    "adaptive-soft": {"velocity_weight": 1e-5, "silhouette_weight": 0.3, "free_space_weight": 0.1,
                      "collision_weight": 1.0},
}  # fmt: skip


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker settings; the defaults are the paper's where it gives them.

    Attributes
    ----------
    method : str
        One of :data:`METHODS`.
    n_components : int
        l, principal components of the anchor (the paper: 3 for the adaptive model; its fixed
        PCA baseline uses 6).
    n_correctives : int
        d, corrective directions of the adaptive model (the paper: 3).
    buffer_size : int
        N, residual samples in the adaptive model's ring buffer (the paper: 250).
    s_min_rad, s_max_rad : float
        Validity bounds on the anchor-space residual norm (radians; the paper: 0.1 and 3).
    pca_backend : str
        Corrective-matrix backend (see :mod:`handik.synergy.eigen`).
    centered : bool
        Centred covariance (the paper) or uncentred second moment of the residuals.
    adapt_before_full : bool
        Adapt while the buffer is filling (the paper waits for N valid samples).
    n_points : int
        Target points per frame after subsampling.
    rigid_rounds, rounds, iterations_per_round : int
        Rigid ICP rounds, then non-rigid ICP rounds (correspondences recomputed at each) of
        damped Gauss-Newton iterations.
    damping, subspace_damping : float
        The paper's diagonal damping ``D`` of the frame-to-frame fits in the full space (the
        ``full`` method and every refinement; m^2 per rad^2, the energy being a mean over
        points) and per coefficient of a synergy subspace. A temporal prior on what the data
        constrain least (the distal joints); how the values were chosen: ``docs/evaluation.md``.
        The fits from scratch keep the solver's own negligible damping: they start far away.
    refine_rounds : int
        Rounds of the full-DoF refinement (``pca-refine`` and ``adaptive``).
    use_normals : bool
        Match targets only to model points with a compatible normal, using normals estimated
        from the depth image (off: it made every method worse, ``docs/evaluation.md``).
    reinitialise : bool
        When a frame's fit looks lost (mean point distance above ``lost_distance_m``, more
        than ``lost_unexplained_fraction`` of the points farther than
        ``unexplained_distance_m``, or the wrist moving more than ``max_jump_m`` or turning more
        than ``max_jump_deg`` since the previous frame), fit that frame again by the search and
        keep the better fit (status ``reinitialised``, else ``lost``); in a subspace, only if
        the full-DoF refinement of the fit looks lost too (a posture the subspace cannot express
        is not a lost hand). Off in the paper's experiments. The thresholds are physical
        (metres, degrees per frame), the same for every sensor.
    reacquire : bool
        Fit the first frame with a hand after frames without one by the search (status
        ``reinitialised``): the hand may come back anywhere.
    search : SearchConfig
        The starts of the from-scratch search (:func:`handik.solve.initialise.initialise`).
    monitor : MonitorConfig or None
        The fit monitor (:mod:`handik.tracker.monitor`): a frame whose fit it fails is fitted
        again by the search, and the hypothesis with the lower monitor score is kept; a frame
        still failing is ``suspect``. None: off (then ``reinitialise`` applies).
    search_every : int
        With the monitor: also search every this many frames tracked without a search, and
        keep the search's fit where its score is lower by more than ``search_margin`` (a fit
        that passes the monitor may still be a worse local minimum). 0: only on failed frames.
    search_margin : float
        How much lower (a share, 0-1) the background search's score must be to replace a fit
        that passed the monitor.
    settle_frames : int
        With the monitor and ``reacquire``: this many frames after the first frame back (after
        frames without a hand) count as re-acquisition too: where the monitor doubts one and the
        search runs, it searches the posture finger by finger as on the first frame back
        (``reacquire_finger_rounds``). (Searching on every one of them, and keeping the search's
        fit wherever it scored lower, made two of the 20 cases of docs/recovery.md worse: a
        lower score with a hidden finger further off.)
    reacquire_finger_rounds : int
        With the monitor: rounds of the search's finger-by-finger posture search
        (:func:`handik.solve.initialise.finger_search`, ``SearchConfig.finger_rounds``) on the
        first frame back after frames without a hand and the ``settle_frames`` after it (where
        re-acquisition failed in docs/recovery.md, the search's fit had the pose about right and
        a bend on the wrong finger). 0: off.
    search_finger_rounds : int
        With the monitor: the same finger-by-finger search in the search of a tracked frame
        whose fit failed the monitor (not one it passed close to its threshold, and not the
        first frame with a hand: there the handedness check's other hand is searched too), its
        moves restricted to digits the camera sees (``finger_seen_share``). Frames after a
        large jump (every 20th frame of a motion) and a palm facing the camera with curled
        fingers are fitted from a guessed posture there too, with the bend on the wrong finger
        (docs/recovery.md, "Searching finger by finger on every search": better there, about
        even on ordinary motion, and two more of the 20 re-acquisition cases diverging from
        their reference run later). 0: off (the default).
    finger_seen_share : float
        The share of the frame's target points that every digit a ``search_finger_rounds`` move
        changed must explain where the fit put it (:func:`handik.tracker.visibility.part_point_shares`):
        a digit the camera does not see leaves the monitor's score as it is wherever it lies.
    hand_scale : float or None
        Global size of the hand model (None: the model's own).
    calibrate_frames : int
        Fit the hand's global scale to the first this many frames with a hand, then track with
        the calibrated model (0: off). Those frames are reported as tracked with the model as
        given (without teaching the adaptive model); at the last of them they are tracked again
        with the calibrated model, from where they started, and tracking goes on from there.
    calibration : ScaleConfig
        Search range and refit of the calibration.
    soft_prior_weight : float
        ``adaptive-soft``: weight of the soft prior, ``0.5 w d^2`` for the posture's distance
        ``d`` (rad) from the adaptive subspace (m^2 per rad^2, as ``damping``).
    velocity_weight, silhouette_weight, free_space_weight, collision_weight : float or None
        The energy terms beyond the paper, each in the frame-to-frame fits and refinements
        (None: the method's default, :data:`TERM_DEFAULTS`: on for ``adaptive-soft``, 0 for
        the others; :meth:`term_weights` gives the weights in use; 0: off):

        - ``velocity_weight``: the velocity prior ``0.5 w |phi - phi_prev|^2`` for the
          posture's change since the previous frame (rad; m^2 per rad^2, as ``damping``). The
          damping only slows each step of a fit; this holds what the data leave free (a
          hidden finger) where it was.
        - ``silhouette_weight``: model points the camera would see outside the hand pulled
          back in (:mod:`handik.solve.silhouette`; against the data term's total of one).
        - ``free_space_weight``: model surface in front of the measured depth pushed behind it
          (:mod:`handik.solve.free_space`).
        - ``collision_weight``: overlapping non-adjacent capsules pushed apart
          (:mod:`handik.solve.collisions`).
    segment : SegmentConfig
        Segmentation (its ``n_points`` and ``normals`` are set from ``n_points`` and ``use_normals``).
    held_memory_frames : int
        The tracker looks for an object held in the hand (``segment.held``) in every frame
        while one was found in one of the last this many frames, besides where its fit of two
        frames before did not explain the hand: a held object the test missed in one frame
        (the fit then explains the object as hand) is still held in the next. 0: only after a
        frame with one.
    visibility : bool
        Give every frame with a hand and an image its :class:`handik.tracker.visibility.Visibility`
        (per part of the hand: the share of the points it explains, how much of it the camera
        sees, whether the monitor trusts it; per keypoint: visible and trusted).
    hand : str or None
        Which hand is tracked: ``"right"`` or ``"left"`` (a model of the other hand is
        mirrored), ``"auto"`` (the hand the fit monitor prefers; :mod:`handik.tracker.handedness`),
        or None: the model's own.
    hand_evidence_frames, hand_window_frames, hand_margin : int, int, float
        The handedness check (:mod:`handik.tracker.handedness`, with the monitor): from the
        first frame with a hand on, from every frame back after frames without one, and (while
        the check is undecided, at most every ``hand_window_frames`` frames) from a frame the
        search re-initialised, the frames are also fitted with the other hand until
        ``hand_evidence_frames`` frames where a fit passed the monitor (at most
        ``hand_window_frames`` frames); on each of those the hand whose monitor score is lower
        by more than ``hand_margin`` gets a vote. ``auto`` tracks with the hand with more votes;
        a fixed hand with fewer is ``suspect`` (a wrong-handed fit is never ``ok``) until the
        hand leaves the view. ``hand_evidence_frames`` 0: no check (``auto`` needs it).
    """

    method: str = "adaptive-soft"
    n_components: int = 3
    n_correctives: int = 3
    buffer_size: int = 250
    s_min_rad: float = 0.1
    s_max_rad: float = 3.0
    pca_backend: str = "incremental"
    centered: bool = True
    adapt_before_full: bool = False
    n_points: int = 256
    rigid_rounds: int = 2
    rounds: int = 16
    iterations_per_round: int = 2
    damping: float = 1e-5
    subspace_damping: float = 3e-4
    refine_rounds: int = 4
    use_normals: bool = False
    reinitialise: bool = False
    lost_distance_m: float = 0.008
    unexplained_distance_m: float = 0.015
    lost_unexplained_fraction: float = 0.2
    max_jump_m: float = 0.1
    max_jump_deg: float = 60.0
    reacquire: bool = True
    search: SearchConfig = field(default_factory=SearchConfig)
    monitor: MonitorConfig | None = field(default_factory=MonitorConfig)
    search_every: int = 0
    search_margin: float = 0.05
    settle_frames: int = 5
    reacquire_finger_rounds: int = 3
    search_finger_rounds: int = 0
    finger_seen_share: float = 0.02
    hand_scale: float | None = None
    calibrate_frames: int = 0
    calibration: ScaleConfig = field(default_factory=ScaleConfig)
    soft_prior_weight: float = 3e-5
    velocity_weight: float | None = None
    silhouette_weight: float | None = None
    free_space_weight: float | None = None
    collision_weight: float | None = None
    segment: SegmentConfig = field(default_factory=SegmentConfig)
    held_memory_frames: int = 30
    visibility: bool = True
    hand: str | None = None
    hand_evidence_frames: int = 3
    hand_window_frames: int = 30
    hand_margin: float = 0.01

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.hand is not None and self.hand not in HAND_CHOICES:
            raise ValueError(f"hand must be one of {', '.join(HAND_CHOICES)} or None, got {self.hand!r}")
        if self.held_memory_frames < 0:
            raise ValueError(f"held_memory_frames must be 0 or more, got {self.held_memory_frames}")
        if self.hand_evidence_frames < 0 or self.hand_window_frames < self.hand_evidence_frames:
            raise ValueError(f"hand_evidence_frames must be 0 (no check) or more and hand_window_frames at least as "
                             f"many, got {self.hand_evidence_frames} and {self.hand_window_frames}")  # fmt: skip
        if not (np.isfinite(self.hand_margin) and 0 <= self.hand_margin < 1):
            raise ValueError(f"hand_margin must be in [0, 1), got {self.hand_margin}")
        if self.hand == "auto" and (self.monitor is None or not self.hand_evidence_frames):
            raise ValueError("hand='auto' picks the hand by the fit monitor: it needs the monitor and "
                             "hand_evidence_frames > 0")  # fmt: skip
        lowest = 0 if self.method in ADAPTIVE_METHODS else 1  # an empty anchor: learning from scratch (section 5.3)
        if not lowest <= self.n_components <= N_POSTURE:
            raise ValueError(f"n_components must be in {lowest}..{N_POSTURE}, got {self.n_components}")
        if self.method in ADAPTIVE_METHODS and not 1 <= self.n_correctives <= N_POSTURE - self.n_components:
            raise ValueError(f"n_correctives must be in 1..{N_POSTURE - self.n_components}, got {self.n_correctives}")
        if self.hand_scale is not None:
            check_scale(self.hand_scale, "hand_scale")
        replace(self.segment, n_points=self.n_points)  # the segmentation's own check of n_points
        for name in ("damping", "subspace_damping", "soft_prior_weight", *TERMS):
            value = getattr(self, name)
            if value is None and name in TERMS:
                continue
            if not (isinstance(value, int | float) and np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number, got {value}")
        for name in ("reacquire_finger_rounds", "search_finger_rounds"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be 0 (off) or more, got {getattr(self, name)}")
        if not 0.0 <= self.finger_seen_share <= 1.0:
            raise ValueError(f"finger_seen_share must lie in 0..1, got {self.finger_seen_share}")
        if self.settle_frames < 0:
            raise ValueError(f"settle_frames must be 0 (off) or more, got {self.settle_frames}")
        if self.search_every < 0:
            raise ValueError(f"search_every must be 0 (off) or more, got {self.search_every}")
        if self.calibrate_frames < 0:
            raise ValueError(f"calibrate_frames must be 0 (off) or more, got {self.calibrate_frames}")

    def _per_frame(self, rounds: int, rigid_rounds: int, damping: float) -> IKConfig:
        # frame-to-frame fits start close: looser tolerances, correspondences gated at 5 cm
        return IKConfig(
            max_rounds=rigid_rounds + rounds, iterations_per_round=self.iterations_per_round, damping=damping,
            rigid_rounds=rigid_rounds, base_rounds=0, step_tolerance=1e-6, energy_tolerance=1e-6, max_distance_m=0.05,
            **self.term_weights(),
        )  # fmt: skip

    def term_weights(self) -> dict[str, float]:
        """The weights of :data:`TERMS` in use: each as given, or the method's default."""
        defaults = TERM_DEFAULTS.get(self.method, {})
        return {name: float(defaults.get(name, 0.0) if getattr(self, name) is None else getattr(self, name))
                for name in TERMS}  # fmt: skip

    def ik_config(self) -> IKConfig:
        """The frame-to-frame fit, in the method's space."""
        damping = self.damping if self.method in FULL_SPACE_METHODS else self.subspace_damping
        config = self._per_frame(self.rounds, self.rigid_rounds, damping)
        return replace(config, prior_weight=self.soft_prior_weight) if self.method == "adaptive-soft" else config

    def refine_config(self) -> IKConfig:
        """The full-DoF refinement of a subspace fit."""
        return self._per_frame(self.refine_rounds, 0, self.damping)

    def initialise_config(self) -> IKConfig:
        """The full fits of the from-scratch search."""
        view_cos = self.search.view_cos  # see SearchConfig: the camera saw the side of the hand facing it
        return IKConfig(
            max_rounds=40, iterations_per_round=2, rigid_rounds=6, base_rounds=4, max_distance_m=0.05,
            min_normal_cos=0.0 if view_cos is None else view_cos,
        )  # fmt: skip
