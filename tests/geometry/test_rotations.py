import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from handik.geometry.rotations import (
    SMALL_ANGLE,
    compose_rotvec,
    matrix_to_rotvec,
    rotvec_to_matrix,
    skew,
)


def test_rotvec_to_matrix_matches_scipy(rng):
    rotvecs = rng.normal(size=(200, 3)) * 1.5
    np.testing.assert_allclose(rotvec_to_matrix(rotvecs), Rotation.from_rotvec(rotvecs).as_matrix(), atol=1e-14)


@pytest.mark.parametrize("angle", [0.0, 1e-12, 1e-8, SMALL_ANGLE * 0.999, SMALL_ANGLE * 1.001, 1e-2])
def test_small_angles_are_exact(angle):
    axis = np.array([0.3, -0.5, 0.81])
    axis /= np.linalg.norm(axis)
    rotvec = axis * angle
    expected = Rotation.from_rotvec(rotvec).as_matrix()
    np.testing.assert_allclose(rotvec_to_matrix(rotvec), expected, atol=1e-16)
    np.testing.assert_allclose(matrix_to_rotvec(expected), rotvec, atol=1e-16)


def test_zero_rotation_is_identity():
    np.testing.assert_array_equal(rotvec_to_matrix(np.zeros(3)), np.eye(3))
    np.testing.assert_array_equal(matrix_to_rotvec(np.eye(3)), np.zeros(3))


def test_matrix_to_rotvec_round_trip_including_near_pi(rng):
    axes = rng.normal(size=(100, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate([rng.uniform(0, np.pi, 80), np.pi - np.logspace(-10, -2, 20)])
    rotvecs = axes * angles[:, None]
    back = matrix_to_rotvec(rotvec_to_matrix(rotvecs))
    np.testing.assert_allclose(rotvec_to_matrix(back), rotvec_to_matrix(rotvecs), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(back, axis=1), angles, atol=1e-9)


def test_batched_shapes():
    rotvecs = np.zeros((2, 3, 4, 3))
    assert rotvec_to_matrix(rotvecs).shape == (2, 3, 4, 3, 3)
    assert matrix_to_rotvec(rotvec_to_matrix(rotvecs)).shape == (2, 3, 4, 3)


def test_compose_applies_the_increment_on_the_left(rng):
    a, b = rng.normal(size=3), rng.normal(size=3)
    expected = Rotation.from_rotvec(a) * Rotation.from_rotvec(b)
    np.testing.assert_allclose(rotvec_to_matrix(compose_rotvec(a, b)), expected.as_matrix(), atol=1e-13)


def test_skew_is_the_cross_product(rng):
    v, w = rng.normal(size=(2, 5, 3))
    np.testing.assert_allclose(np.einsum("kij,kj->ki", skew(v), w), np.cross(v, w), atol=1e-15)
