"""Solvers: inverse kinematics on point correspondences (one Levenberg-Marquardt loop), linear
subspaces, the from-scratch search and the hand-size calibration."""
