"""Geometry kernels: rotations, and closest points on (and samples of) unions of capsules."""
