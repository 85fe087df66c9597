"""Geometry kernels: rotations, capsules (closest points, surface samples)."""

from handik.geometry.capsules import closest_points, closest_points_reference, sample_capsule_surface
from handik.geometry.rotations import compose_rotvec, matrix_to_rotvec, rotvec_to_matrix

__all__ = [
    "closest_points", "closest_points_reference", "compose_rotvec", "matrix_to_rotvec",
    "rotvec_to_matrix", "sample_capsule_surface",
]  # fmt: skip
