"""The hand: parameter layout, capsule model, forward kinematics and Jacobians."""

from handik.hand.jacobian import normal_equations, point_jacobian
from handik.hand.kinematics import capsules, forward_kinematics, joint_positions, kinematics
from handik.hand.layout import JOINT_NAMES, N_PARAMS, N_POSE, N_POSTURE, PARAM_NAMES, POSTURE_NAMES
from handik.hand.model import HandModel

__all__ = [
    "JOINT_NAMES", "N_PARAMS", "N_POSE", "N_POSTURE", "PARAM_NAMES", "POSTURE_NAMES", "HandModel",
    "capsules", "forward_kinematics", "joint_positions", "kinematics", "normal_equations",
    "point_jacobian",
]  # fmt: skip
