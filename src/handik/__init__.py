"""handik: real-time articulated hand tracking from depth, with online adaptive synergies.

The implementation follows Schröder & Botsch, "Online Adaptive PCA for Inverse Kinematics
Hand Tracking" (2014). The public API, importable from here (each name loads its module on
first use, so ``import handik`` stays quick):

- :class:`Tracker`, :class:`TrackerConfig`, :class:`FrameResult`, :class:`Status`: the tracker;
- :class:`HandModel`: the 26-parameter capsule hand; :func:`keypoints` and
  :data:`KEYPOINT_NAMES`: its 21 standard keypoints;
- :class:`CameraIntrinsics`, :func:`open_source`: cameras, recordings and their frames;
- :func:`segment_hand`: from a depth image to target points;
- :class:`SynergyModel`, :class:`AdaptiveSynergy`: the PCA anchor and the online adaptive model.

Everything else is in the subpackages, one idea each (``handik.solve``, ``handik.synergy``,
``handik.sensor``, ...).
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version
from typing import TYPE_CHECKING

try:
    __version__ = version("handik")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

_PUBLIC = {
    "Tracker": "handik.tracker",
    "TrackerConfig": "handik.tracker",
    "FrameResult": "handik.tracker",
    "Status": "handik.tracker",
    "HandModel": "handik.hand.model",
    "keypoints": "handik.hand.keypoints",
    "KEYPOINT_NAMES": "handik.hand.layout",
    "CameraIntrinsics": "handik.sensor.camera",
    "open_source": "handik.sensor.sources",
    "segment_hand": "handik.preprocess.segment",
    "SynergyModel": "handik.synergy.pca",
    "AdaptiveSynergy": "handik.synergy.adaptive",
}

__all__ = [
    "KEYPOINT_NAMES", "AdaptiveSynergy", "CameraIntrinsics", "FrameResult", "HandModel", "Status", "SynergyModel",
    "Tracker", "TrackerConfig", "__version__", "keypoints", "open_source", "segment_hand",
]  # fmt: skip

if TYPE_CHECKING:
    from handik.hand.keypoints import keypoints
    from handik.hand.layout import KEYPOINT_NAMES
    from handik.hand.model import HandModel
    from handik.preprocess.segment import segment_hand
    from handik.sensor.camera import CameraIntrinsics
    from handik.sensor.sources import open_source
    from handik.synergy.adaptive import AdaptiveSynergy
    from handik.synergy.pca import SynergyModel
    from handik.tracker import FrameResult, Status, Tracker, TrackerConfig


def __getattr__(name: str):
    if name not in _PUBLIC:
        raise AttributeError(f"module 'handik' has no attribute {name!r}")
    value = getattr(importlib.import_module(_PUBLIC[name]), name)
    globals()[name] = value  # once loaded, a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
