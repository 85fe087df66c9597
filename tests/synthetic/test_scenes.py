"""The real-like scenes: a held object is held, not passed through."""

import numpy as np
import pytest

from handik.geometry.rotations import rotvec_to_matrix
from handik.hand.layout import N_POSE, POSTURE_NAMES
from handik.hand.model import HandModel
from handik.synthetic.scenarios import POSTURES
from handik.synthetic.scenes import OTHER, held_cylinder, holding, penetration, scene

HELD = ("scene-cylinder", "scene-mug", "grasp-cylinder", "grasp-mug", "grasp-sphere")


@pytest.fixture(scope="module")
def model():
    return HandModel.default()


def _not_the_arm(objects):
    """The objects' capsules other than the arm's (label OTHER: the held object, and in
    scene-mug the body far behind it)."""
    keep = objects.labels == OTHER
    return objects.starts[keep], objects.ends[keep], objects.radii[keep]


@pytest.mark.parametrize("name", HELD)
def test_no_scene_has_the_hand_inside_its_object(model, name):
    """In every frame the hand's capsules stay out of the held object's (the truth a tracker
    is scored against is a hand that could hold it: before, the fingers and the thumb's base
    reached 22-35 mm into it, hidden inside). The arm, which the forearm stub lies in, is not
    judged."""
    sc = scene(name, model)
    deep = []
    for i in range(sc.frames):
        deep.append(penetration(model, sc.theta[i], _not_the_arm(sc.objects(i, sc.theta[i]))))
    assert max(deep) <= 1e-6, max(deep)


def test_a_fist_closes_on_a_cylinder_and_stops_at_its_surface(model):
    """A fist scripted around a cylinder: each finger's flexion is scaled back to where it
    touches the object (within 0.5 mm), the fingers' abductions and the pose as scripted; a
    flat hand's fingers, clear of it, are left as they were (its thumb is laid back); the
    object is moved only along the palm's normal, and stays near the palm (the thumb laid back
    makes room: within 6 mm)."""
    theta = np.zeros((2, 26))
    theta[:, 2] = 0.5
    theta[:, 3:6] = [0.3, -0.2, 0.1]
    theta[0, N_POSE:] = POSTURES["fist"]
    theta[1, N_POSE:] = POSTURES["flat"]
    closed, objects = holding(model, theta, held_cylinder)
    np.testing.assert_array_equal(closed[:, :N_POSE], theta[:, :N_POSE])
    abduction = [N_POSE + k for k, name in enumerate(POSTURE_NAMES) if "flex" not in name and "thumb" not in name]
    np.testing.assert_array_equal(closed[:, abduction], theta[:, abduction])
    fingers = [N_POSE + k for k, name in enumerate(POSTURE_NAMES) if not name.startswith("thumb")]
    np.testing.assert_allclose(closed[1, fingers], theta[1, fingers])
    segment_digit = np.array([name.split("_")[0] for name in model.segment_names])
    for digit in ("index", "middle", "ring", "pinky"):
        dofs = [N_POSE + k for k, name in enumerate(POSTURE_NAMES) if name.startswith(digit) and "flex" in name]
        assert np.all(closed[0, dofs] < theta[0, dofs])  # (scaled back: the fist went through the object)
        assert np.all(closed[0, dofs] > 0.3 * theta[0, dofs])  # (but still closed around it)
        touch = penetration(model, closed[0], objects(0, closed[0]), segment_digit == digit)
        assert -5e-4 <= touch <= 0.0, (digit, touch)
    normal = -rotvec_to_matrix(theta[0, 3:6])[:, 2]
    moved = objects(0, closed[0]).starts - held_cylinder(closed[0]).starts
    np.testing.assert_allclose(moved, np.outer(np.full(len(moved), moved[0] @ normal), normal), atol=1e-12)
    assert moved[0] @ normal >= 0.0
    palm = np.array([name.startswith("palm") for name in model.segment_names])
    assert -penetration(model, closed[0], objects(0, closed[0]), palm) < 0.006
