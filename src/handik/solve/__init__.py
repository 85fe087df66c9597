"""Solvers: inverse kinematics on point correspondences."""

from handik.solve.ik import IKConfig, IKResult, IKSolver, apply_step, solve_ik
from handik.solve.subspace import Subspace

__all__ = ["IKConfig", "IKResult", "IKSolver", "Subspace", "apply_step", "solve_ik"]
