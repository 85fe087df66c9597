import numpy as np
import pytest

from handik.hand.kinematics import (
    capsules,
    forward_kinematics,
    joint_positions,
    kinematics,
    kinematics_reference,
)


@pytest.mark.parametrize("batch", [(), (4,), (2, 3, 2)])
def test_batched_fk_equals_a_loop_of_single_calls(model, random_thetas, batch):
    n = int(np.prod(batch)) if batch else 1
    thetas = random_thetas(n).reshape(batch + (26,))
    frames = forward_kinematics(model, thetas)
    assert frames.shape == batch + (16, 4, 4)
    flat = thetas.reshape(-1, 26)
    singles = np.stack([forward_kinematics(model, t) for t in flat]).reshape(batch + (16, 4, 4))
    np.testing.assert_array_equal(frames, singles)


def test_kernel_equals_the_numpy_reference(model, random_thetas):
    thetas = random_thetas(50)
    np.testing.assert_allclose(
        forward_kinematics(model, thetas), kinematics_reference(model, thetas).frames, atol=1e-14
    )
    np.testing.assert_allclose(
        forward_kinematics(model, thetas[0]), kinematics_reference(model, thetas[0]).frames, atol=1e-14
    )


def test_frames_are_rigid(model, random_thetas):
    frames = forward_kinematics(model, random_thetas(20))
    R = frames[..., :3, :3]
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-13)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-13)
    np.testing.assert_array_equal(frames[..., 3, :], np.broadcast_to([0, 0, 0, 1.0], frames[..., 3, :].shape))


def test_pose_moves_the_whole_hand_rigidly(model, rng):
    theta = np.zeros(26)
    theta[6:] = rng.uniform(model.lower[6:], model.upper[6:])
    local = joint_positions(model, theta)
    posed = theta.copy()
    posed[0:3] = [0.1, -0.2, 0.6]
    posed[3:6] = [0.4, -1.0, 2.0]
    from scipy.spatial.transform import Rotation

    expected = local @ Rotation.from_rotvec(posed[3:6]).as_matrix().T + posed[0:3]
    np.testing.assert_allclose(joint_positions(model, posed), expected, atol=1e-14)


def test_dof_axes_are_unit_and_pass_through_their_joints(model, random_thetas):
    state = kinematics(model, random_thetas(1)[0])
    a = model.arrays
    for j in range(1, 16):
        for d in a.joint_dofs[j]:
            if d >= 0:
                assert np.linalg.norm(state.dof_axes[d]) == pytest.approx(1.0)
                np.testing.assert_allclose(state.dof_origins[d], state.frames[j, :3, 3], atol=1e-15)


def test_capsules_follow_their_joints(model, random_thetas):
    theta = random_thetas(1)[0]
    frames = forward_kinematics(model, theta)
    starts, ends, radii = capsules(model, theta)
    s = model.segment_names.index("ring_mp")
    j = model.segment_joints[s]
    np.testing.assert_allclose(starts[s], frames[j, :3, 3], atol=1e-15)
    assert radii.shape == (model.n_segments,)
    batched = capsules(model, np.stack([theta, theta]))
    np.testing.assert_array_equal(batched[1][1], ends)


def test_bad_theta_shape_is_rejected(model):
    with pytest.raises(ValueError, match=r"theta must have shape \(\.\.\., 26\)"):
        forward_kinematics(model, np.zeros(25))
