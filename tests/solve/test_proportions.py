"""The user's own hand: proportions of the model, and their calibration on synthetic hands."""

import json

import numpy as np
import pytest

from handik.cli.main import main
from handik.hand.model import HandModel
from handik.hand.proportions import N_PROPORTIONS, PROPORTION_NAMES, lengths_m, proportions_of, with_proportions
from handik.preprocess.segment import SegmentConfig, segment_hand
from handik.run.calibrate import CHAIN_WEIGHT
from handik.sensor.camera import CameraIntrinsics
from handik.solve.calibrate import calibrate_scale
from handik.solve.proportions import ProportionConfig, calibrate_proportions
from handik.solve.silhouette import SilhouetteMap
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import scenario
from handik.synthetic.synth import synthesize


def test_a_phalanx_factor_lengthens_its_capsule_and_moves_the_next_joint(model):
    factors = np.ones(N_PROPORTIONS)
    factors[PROPORTION_NAMES.index("index_pp")] = 2.0
    factors[PROPORTION_NAMES.index("palm_width")] = 0.5
    hand = with_proportions(model, factors)
    s, pip = model.segment_names.index("index_pp"), model.joint_names.index("index_pip")
    np.testing.assert_allclose(hand.segment_ends[s], 2.0 * model.segment_ends[s])  # (0.049 m -> 0.098 m)
    np.testing.assert_allclose(hand.offsets[pip], 2.0 * model.offsets[pip])
    mcp = model.joint_names.index("index_mcp")
    np.testing.assert_allclose(hand.offsets[mcp], model.offsets[mcp] * [1.0, 0.5, 1.0])  # (the palm's width)
    np.testing.assert_allclose(hand.segment_radii, model.segment_radii)
    np.testing.assert_allclose(proportions_of(hand, model), factors)
    with pytest.raises(ValueError, match="positive and finite"):
        with_proportions(model, -factors)


def _frames(user, camera, n_points, rng, n_frames=8):
    seq = scenario("spread", user).theta
    poses = seq[np.linspace(0, len(seq) - 1, n_frames).astype(int)]
    clouds = []
    for pose in poses:
        depth = SensorNoise().apply(render_hand(user, pose, camera), camera, rng)
        clouds.append(segment_hand(depth, camera, SegmentConfig(n_points=n_points)).points)
    return poses, clouds


def test_proportions_15_percent_off_are_recovered(model):
    """A hand whose 17 lengths are each up to 15 % off the default's (seeded), 8 frames of the
    open hand turning, 1000 points each, fitted from the true poses: the factors' mean error
    goes from 6.8 % to about 1 % (2 % asserted)."""
    rng = np.random.default_rng(1)
    camera = CameraIntrinsics.default()
    truth = rng.uniform(0.85, 1.15, N_PROPORTIONS)
    user = with_proportions(model, truth)
    poses, clouds = _frames(user, camera, 1000, rng)
    found = calibrate_proportions(model, clouds, poses)
    assert np.mean(np.abs(truth - 1)) > 0.06
    assert np.mean(np.abs(found.factors - truth)) < 0.02
    assert found.distance_m < found.distance_before_m


@pytest.mark.slow
def test_every_length_within_3_mm_with_the_poses_following_and_the_silhouettes(model):
    """A hand whose 17 lengths are each up to 15 % off the default's (seed 2), 10 frames of the
    open hand turning (``benchmarks/calibration.py``'s) with their silhouettes (the tracker's
    map), the scale fitted first, ``handik calibrate``'s settings, from the true poses: every
    length within 3 mm of the truth. With the poses held in each step, no silhouette term and no
    prior along the digits (the fit before), the thumb's proximal phalanx came out more than 10 mm long."""
    rng = np.random.default_rng(2)
    camera = CameraIntrinsics.default()
    user = with_proportions(model, rng.uniform(0.85, 1.15, N_PROPORTIONS))
    seq = scenario("spread", user).theta[::3]
    poses = seq[np.linspace(0, len(seq) - 1, 10).round().astype(int)]
    clouds, maps = [], []
    for pose in poses:
        depth = SensorNoise().apply(render_hand(user, pose, camera), camera, rng)
        seg = segment_hand(depth, camera, SegmentConfig(n_points=1000))
        clouds.append(seg.points)
        intrinsics = (camera.fx, camera.fy, camera.cx, camera.cy)
        maps.append(SilhouetteMap.around_hand(seg.depth_m, seg.mask, intrinsics, max(camera.width // 160, 1)))
    truth = lengths_m(user)
    scaled = calibrate_scale(model, clouds, poses)
    start = model.with_scale(scaled.scale)
    found = calibrate_proportions(
        start, clouds, scaled.thetas, ProportionConfig(chain_weight=CHAIN_WEIGHT), silhouettes=maps
    )
    error_mm = 1e3 * np.abs(lengths_m(found.model) - truth)
    assert error_mm.max() < 3.0, dict(zip(PROPORTION_NAMES, np.round(error_mm, 1), strict=True))
    held = calibrate_proportions(start, clouds, scaled.thetas, ProportionConfig(coupled=False, chain_weight=0.0))
    held_mm = 1e3 * np.abs(lengths_m(held.model) - truth)
    assert held_mm.max() > 3.0, dict(zip(PROPORTION_NAMES, np.round(held_mm, 1), strict=True))


def test_proportion_config_checks():
    with pytest.raises(ValueError, match="difference steps must be positive"):
        ProportionConfig(pose_step=0.0)
    with pytest.raises(ValueError, match="0 < low < 1 < high"):
        ProportionConfig(low=1.1)
    with pytest.raises(ValueError, match="huber_m"):
        ProportionConfig(huber_m=-0.001)


def test_handik_calibrate_writes_a_hand_model_to_track_with(tmp_path, capsys):
    """A recording of a hand 10 % larger with a short thumb: the model written is a hand model
    JSON, larger than the default, with a shorter thumb than its other phalanges."""
    model = HandModel.default()
    factors = np.ones(N_PROPORTIONS)
    factors[PROPORTION_NAMES.index("thumb_pp")] = 0.85
    user = with_proportions(model.with_scale(1.1), factors)
    seq = scenario("spread", user).theta
    synthesize(seq[:: len(seq) // 12][:12], tmp_path / "rec", CameraIntrinsics.default(), user, SensorNoise(), seed=3)
    out = tmp_path / "my-hand.json"
    assert main(["calibrate", str(tmp_path / "rec"), "--out", str(out), "--frames", "6"]) == 0
    fitted = HandModel.load_json(out)
    assert json.loads(out.read_text())["format"] == "handik-hand-model"
    assert 1.05 < fitted.scale < 1.15
    f = proportions_of(fitted.with_scale(1.0), model)
    assert f[PROPORTION_NAMES.index("thumb_pp")] < np.median(f[:15]) - 0.05
    assert "saved to" in capsys.readouterr().out
