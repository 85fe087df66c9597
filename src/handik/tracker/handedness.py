"""Which hand is in view: the evidence of the fit monitor on a right and a left hand model.

A right hand model fits a left hand's points closely: turned over, its back explains the palm,
and most of its frames pass the monitor (on the ``single-finger`` scenario rendered with a
left hand, 157 of 269 frames ``ok`` with the right model). What gives it away is the model's
side: the fingers bend the wrong way, the thumb lies where the camera saw nothing, and the
monitor's score (:attr:`handik.tracker.monitor.FitCheck.score`) is higher than the mirrored
model's on the same frame.

So over a *window* of frames the tracker fits each frame with both hands (the other one by a
second tracker, from scratch) and, on every frame where at least one of the two fits passed the
monitor (a frame where both fail says little: the hand is not found), gives a vote to the hand
whose score is lower by more than ``margin``. A window closes after ``evidence_frames`` such
frames, or after ``max_frames`` frames. The hand with more votes is the hand in view (none on a
tie). Votes decided stand until the hand leaves the view (frames without a hand: another hand
may come back, and the votes start again with a new window); undecided ones get a new window
where the search finds the hand again. Votes, not mean scores: a frame where one hand's search
from scratch fails (a score of 0.6 against 0.1) must not outweigh three where it won by 0.1.
How often that picks the right hand: ``docs/recovery.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from handik.tracker.monitor import FitCheck

HANDS = ("right", "left")
HAND_CHOICES = (*HANDS, "auto")


def other_hand(hand: str) -> str:
    """``"left"`` for ``"right"`` and the other way round."""
    return HANDS[1 - HANDS.index(hand)]


@dataclass
class HandEvidence:
    """The votes so far and the open window (see the module docstring).

    Attributes
    ----------
    evidence_frames : int
        Frames with a vote that close a window.
    max_frames : int
        A window closes after this many frames with a hand, with votes or not.
    margin : float
        How much lower (0-1, the monitor's score) one hand's score must be for a vote.
    votes : dict
        ``hand -> votes`` since the hand last came into view.
    judged : int
        Frames that counted as evidence since then (with a vote or a tie).
    window_frames, window_judged : int
        Frames of the open (or last) window, and those of them that counted.
    since_window : int
        Frames with a hand since the last window closed.
    open : bool
        Whether a window is open.
    """

    evidence_frames: int = 3
    max_frames: int = 30
    margin: float = 0.01
    votes: dict = field(default_factory=lambda: dict.fromkeys(HANDS, 0))
    judged: int = 0
    window_frames: int = 0
    window_judged: int = 0
    since_window: int = 0
    open: bool = False

    def reset(self) -> None:
        """Forget the votes (the hand left the view)."""
        self.votes, self.judged = dict.fromkeys(HANDS, 0), 0

    def open_window(self) -> None:
        self.window_frames = self.window_judged = 0
        self.open = True

    def tick(self) -> None:
        """A frame with a hand outside a window."""
        self.since_window += 1

    def add(self, checks: dict[str, FitCheck | None]) -> None:
        """One frame's verdicts in the open window, ``hand -> FitCheck`` (None: not judged; the
        frame does not count); the window closes when it is done."""
        self.window_frames += 1
        self.since_window = 0
        self._vote(checks)
        if self.window_judged >= self.evidence_frames or self.window_frames >= self.max_frames:
            self.open = False

    def _vote(self, checks: dict[str, FitCheck | None]) -> None:
        if any(c is None for c in checks.values()) or not any(c.passed for c in checks.values()):
            return
        self.judged += 1
        self.window_judged += 1
        scores = {hand: check.score for hand, check in checks.items()}
        best = min(HANDS, key=scores.get)
        if scores[best] < scores[other_hand(best)] - self.margin:
            self.votes[best] += 1

    def leader(self) -> str | None:
        """The hand with more votes, or None (a tie, or no votes)."""
        right, left = (self.votes[h] for h in HANDS)
        return None if right == left else HANDS[0] if right > left else HANDS[1]

    def describe(self, hand: str) -> str:
        """Why ``hand`` is preferred, for a frame's reason."""
        return f"lower monitor score on {self.votes[hand]} of {self.judged} frames judged"
