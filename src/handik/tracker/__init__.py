"""The tracker: the per-frame pipeline of the paper, its settings, results and backends.

:class:`Tracker` (:mod:`handik.tracker.pipeline`) fits the hand to each frame and learns the
adaptive synergies; :meth:`Tracker.track` is the one per-frame loop every tracking run of the
package goes through.
"""

from handik.tracker.backend import BACKENDS, FAST, REFERENCE, Backend
from handik.tracker.config import METHODS, TrackerConfig
from handik.tracker.pipeline import Tracker
from handik.tracker.result import FrameResult, Status

__all__ = ["BACKENDS", "FAST", "METHODS", "REFERENCE", "Backend", "FrameResult", "Status", "Tracker", "TrackerConfig"]
