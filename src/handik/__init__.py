"""handik: real-time articulated hand tracking from depth, with online adaptive synergies.

The implementation follows Schröder & Botsch, "Online Adaptive PCA for Inverse Kinematics Hand
Tracking" (2014). Public entry points:

- :class:`handik.hand.HandModel` the 26-parameter capsule hand;
- :func:`handik.hand.forward_kinematics`, :func:`handik.hand.point_jacobian`;
- :func:`handik.geometry.closest_points` on the union of capsules;
- :class:`handik.solve.IKSolver` full-DoF inverse kinematics.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("handik")
except PackageNotFoundError:  # running from a source tree that is not installed
    __version__ = "0.0.0+unknown"

__all__ = ["__version__"]
