"""How well the fit monitor tells wrong fits from right ones, on scenes with ground truth.

:func:`monitor_examples` fits frames of a real-like scene (:mod:`handik.synthetic.scenes`,
segmented as the tracker does) several ways, so that both right and wrong fits occur as they
do when tracking: from the true pose (a right fit), by the from-scratch search (right about
half the time on hard views), and from the true pose turned about the hand's long axis, turned
over, moved along the palm's normal or given another posture (the local minima a tracker falls
into). Each fit is judged by the monitor and scored by its worst keypoint's distance to the
truth. :func:`flag_rates` gives, for thresholds, the share of wrong fits flagged (recall) and
of right fits flagged (false alarms).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from handik.evaluate.metrics import keypoint_errors_mm
from handik.geometry.rotations import matrix_to_rotvec, rotvec_to_matrix
from handik.hand.keypoints import keypoints
from handik.hand.model import HandModel
from handik.preprocess.segment import SegmentConfig, segment_hand
from handik.solve.initialise import initialise
from handik.solve.subspace import Subspace
from handik.synergy.pca import SynergyModel
from handik.synthetic.scenes import Scene, render_scene
from handik.tracker.config import TrackerConfig
from handik.tracker.monitor import FitMonitor, MonitorConfig
from handik.tracker.pipeline import Tracker

WRONG_MM = 30.0  # a fit whose worst keypoint is farther off than this is wrong
RIGHT_MM = 10.0  # ... and one within this is right

# starts besides the truth: (turn about the long axis (deg), about the palm normal, shift along
# the palm normal (m), other posture)
PERTURBATIONS = (
    (40.0, 0.0, 0.0, False),
    (-70.0, 0.0, 0.0, False),
    (180.0, 0.0, 0.0, False),
    (0.0, 35.0, 0.0, False),
    (0.0, 0.0, 0.03, False),
    (0.0, 0.0, 0.0, True),
)


@dataclass
class MonitorExamples:
    """Per fit: the scene and frame, how it was made (``"truth"``, ``"search"`` or a
    perturbation's index as text), the worst keypoint error (mm), the monitor's two shares,
    how deep the model reaches into the held object (m; 0 without one) and whether the worst
    keypoint's true position lies in the image (outside it, no evidence of the camera's shows
    where it is)."""

    scene: list[str]
    frame: list[int]
    how: list[str]
    worst_mm: list[float]
    free_space: list[float]
    unexplained: list[float]
    inside_m: list[float]
    worst_in_view: list[bool]

    @classmethod
    def empty(cls) -> MonitorExamples:
        return cls([], [], [], [], [], [], [], [])

    def extend(self, other: MonitorExamples) -> None:
        for name in self.__dataclass_fields__:
            getattr(self, name).extend(getattr(other, name))

    def arrays(self):
        """``(worst_mm, free_space, unexplained)`` as arrays (n,)."""
        return np.array(self.worst_mm), np.array(self.free_space), np.array(self.unexplained)


def monitor_examples(
    scene: Scene,
    model: HandModel,
    step: int = 10,
    n_points: int = 256,
    search: bool = True,
    seed: int = 0,
    fit_model: HandModel | None = None,
    config: MonitorConfig | None = None,
) -> MonitorExamples:
    """Fit every ``step``-th frame of ``scene`` (one with a hand) the ways described above:
    the scene rendered with ``model``'s hand, fitted with ``fit_model`` (default the same;
    another size is a user whose hand the model does not match)."""
    truth_model, model = model, fit_model or model
    tracker = Tracker(model, scene.camera, config=TrackerConfig(method="full", n_points=n_points))
    monitor = FitMonitor(scene.camera, config or MonitorConfig())
    postures = np.stack([SynergyModel.default().mean_, np.zeros(20)])
    rng = np.random.default_rng(seed)
    out = MonitorExamples.empty()
    for i in range(0, scene.frames, step):
        theta = scene.theta[i]
        frame = render_scene(scene.camera, truth_model, theta, scene.objects(i, theta), rng, None, scene.specks,
                             scene.flying)  # fmt: skip
        seg = segment_hand(frame.depth_m, scene.camera, SegmentConfig(n_points=n_points, seed=seed))
        if not seg.found:
            continue
        u, v = scene.camera.project(keypoints(truth_model, theta)).T
        in_view = (u >= 0) & (u < scene.camera.width) & (v >= 0) & (v < scene.camera.height)
        fits = [("truth", tracker.solver.solve(seg.points, theta, seg.normals).theta)]
        for k, start in enumerate(_perturbed(theta, rng)):
            fits.append((str(k), tracker.solver.solve(seg.points, start, seg.normals).theta))
        if search:
            found = initialise(tracker.initialiser, seg.points, postures, seg.normals, Subspace.full(), (),
                               tracker.config.search, tracker.screener)  # fmt: skip
            fits.append(("search", found.fit.theta))
        for how, fitted in fits:
            check = monitor.check(model, fitted, frame.depth_m, seg.mask, seg.held_object)
            out.scene.append(scene.name)
            out.frame.append(i)
            out.how.append(how)
            errors = keypoint_errors_mm(model, fitted, theta, truth_model)
            out.worst_mm.append(float(errors.max()))
            out.worst_in_view.append(bool(in_view[np.argmax(errors)]))
            out.free_space.append(check.free_space)
            out.unexplained.append(check.unexplained)
            out.inside_m.append(check.inside_m)
    return out


def _perturbed(theta: np.ndarray, rng: np.random.Generator) -> list[np.ndarray]:
    """Starts near local minima: :data:`PERTURBATIONS` applied to ``theta`` (26,)."""
    R = rotvec_to_matrix(theta[3:6])
    out = []
    for long_deg, normal_deg, shift_m, other_posture in PERTURBATIONS:
        turn = rotvec_to_matrix(R[:, 0] * np.deg2rad(long_deg)) @ rotvec_to_matrix(R[:, 2] * np.deg2rad(normal_deg))
        start = theta.copy()
        start[3:6] = matrix_to_rotvec(turn @ R)
        start[0:3] = theta[0:3] + R[:, 2] * shift_m
        if other_posture:
            start[6:] = rng.permutation(theta[6:])
        out.append(start)
    return out


@dataclass(frozen=True)
class FlagRates:
    """How thresholds sort fits: ``recall`` (the share of wrong fits, worse than
    :data:`WRONG_MM`, flagged), ``false_alarms`` (the share of right fits, within
    :data:`RIGHT_MM`, flagged), ``precision`` (the share of flagged fits that are wrong) and the
    counts they are shares of."""

    recall: float
    false_alarms: float
    precision: float
    n_wrong: int
    n_right: int
    n_flagged: int


def flag_rates(
    worst_mm, free_space, unexplained, max_free_space: float, max_unexplained: float, inside_m=None,
    max_inside_m: float = 0.0,
) -> FlagRates:  # fmt: skip
    """The :class:`FlagRates` of thresholds on fits with worst keypoint errors ``worst_mm`` (n,)
    and monitor shares ``free_space`` and ``unexplained`` (n,); with ``inside_m`` (n,) and
    ``max_inside_m`` > 0 a fit reaching deeper than that into the held object is flagged too."""
    worst_mm, free_space, unexplained = (np.asarray(x) for x in (worst_mm, free_space, unexplained))
    flagged = (free_space > max_free_space) | (unexplained > max_unexplained)
    if inside_m is not None and max_inside_m > 0:
        flagged |= np.asarray(inside_m) > max_inside_m
    wrong, right = worst_mm > WRONG_MM, worst_mm <= RIGHT_MM
    recall = float(flagged[wrong].mean()) if wrong.any() else float("nan")
    false = float(flagged[right].mean()) if right.any() else float("nan")
    precision = float(wrong[flagged].mean()) if flagged.any() else float("nan")
    return FlagRates(recall, false, precision, int(wrong.sum()), int(right.sum()), int(flagged.sum()))
