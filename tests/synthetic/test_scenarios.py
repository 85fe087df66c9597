import numpy as np
import pytest

from handik.hand.collision import self_penetration
from handik.hand.kinematics import capsules
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import render_hand
from handik.synthetic.scenarios import SCENARIO_NAMES, scenario, touch_posture


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_scenarios_are_valid_motions(model, name):
    s = scenario(name, model)
    theta = s.theta
    assert theta.shape[1] == 26 and len(theta) > 100
    assert np.all(theta[:, 6:] >= model.lower[6:] - 1e-12) and np.all(theta[:, 6:] <= model.upper[6:] + 1e-12)
    assert np.all(self_penetration(model, theta) <= 1e-3)
    # smooth: no angle moves more than 25 degrees in a frame (the fast scenario's top speed is
    # 1.875 x 95 degrees / 8 frames, at the middle of a minimum-jerk transition)
    assert np.max(np.abs(np.diff(theta[:, 6:], axis=0))) < np.deg2rad(25)
    np.testing.assert_array_equal(scenario(name, model).theta, theta)  # deterministic


def test_benchmark_is_long_enough_for_a_250_sample_buffer(model):
    assert len(scenario("benchmark", model).theta) >= 600


def test_thumb_touches_each_fingertip(model):
    for finger in ("index", "middle", "ring", "pinky"):
        theta = model.zero_pose()
        theta[6:] = touch_posture(model, finger)
        _, ends, radii = capsules(model, theta)
        t, f = model.segment_names.index("thumb_dp"), model.segment_names.index(f"{finger}_dp")
        gap = np.linalg.norm(ends[t] - ends[f]) - radii[t] - radii[f]
        assert abs(gap) < 1e-3, (finger, gap)


def test_hand_stays_in_view(model):
    camera = CameraIntrinsics.default()
    theta = scenario("benchmark", model).theta
    for pose in theta[::25]:
        frame = render_hand(model, pose, camera)
        assert (frame.depth_m > 0).sum() > 1000
        rows, cols = np.nonzero(frame.depth_m)
        assert rows.min() > 0 and cols.min() > 0 and cols.max() < camera.width - 1


def test_unknown_scenario(model):
    with pytest.raises(ValueError, match="unknown scenario 'walk'; choose one of single-finger"):
        scenario("walk", model)


def test_a_frame_count_in_a_description_is_the_scenario_s(model):
    """``synth --list`` said "over 600 frames" of the 1238-frame benchmark."""
    import re

    from handik.synthetic.scenarios import DESCRIPTIONS, scenario

    counted = {name: int(m[1]) for name, text in DESCRIPTIONS.items() if (m := re.search(r"(\d+) frames", text))}
    assert counted == {"benchmark": 1238}
    for name, frames in counted.items():
        assert len(scenario(name, model).theta) == frames
