"""Solvers: inverse kinematics on point correspondences."""

from handik.solve.ik import IKConfig, IKResult, IKSolver, apply_step, solve_ik

__all__ = ["IKConfig", "IKResult", "IKSolver", "apply_step", "solve_ik"]
