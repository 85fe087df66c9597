import numpy as np
import pytest

from handik.evaluate.recovery import frames_to_reacquire, leave_and_return
from handik.geometry.rotations import matrix_to_rotvec, rotvec_to_matrix


def test_leave_and_return_moves_the_hand_during_the_gap(rng):
    truth = np.zeros((20, 26))
    truth[:, 0:3] = [0.0, 0.0, 0.5]
    truth[:, 3:6] = matrix_to_rotvec(rotvec_to_matrix(rng.normal(size=3) * 0.5))
    truth[:, 6:] = rng.normal(size=20)
    theta, visible = leave_and_return(truth, 5, 10, offset_m=(0.1, 0.0, 0.0), rotation_rad=(0.0, 0.0, 0.5))
    np.testing.assert_array_equal(visible, [True] * 5 + [False] * 10 + [True] * 5)
    np.testing.assert_array_equal(theta[:5], truth[:5])
    np.testing.assert_array_equal(theta[:, 6:], truth[:, 6:])  # postures untouched
    np.testing.assert_allclose(theta[15:, 0:3], truth[15:, 0:3] + [0.1, 0.0, 0.0], atol=1e-15)
    turned = rotvec_to_matrix([0.0, 0.0, 0.5]) @ rotvec_to_matrix(truth[15, 3:6])
    np.testing.assert_allclose(rotvec_to_matrix(theta[15, 3:6]), turned, atol=1e-12)
    x = theta[5:15, 0]  # blended in while out of view, monotonically
    assert np.all(np.diff(x) > 0) and 0.0 < x[0] < x[-1] < 0.1
    with pytest.raises(ValueError, match="must lie inside the 20 frames"):
        leave_and_return(truth, 15, 10)


def test_frames_to_reacquire():
    reference = np.full(10, 10.0)
    error = np.array([0, 0, 0, 30.0, 20.0, 11.5, 10.9, 10.0, 9.0, 11.0])
    assert frames_to_reacquire(error, reference, 3) == 3  # 11.5 is outside max(1, 10% of 10) = 1
    assert frames_to_reacquire(error, reference, 3, relative=0.2) == 2
    assert frames_to_reacquire(error, reference, 3, tolerance=25.0) == 0
    assert frames_to_reacquire(error, reference, 6) == 0
    assert frames_to_reacquire(np.append(error, 12.0), np.append(reference, 10.0), 3) is None
