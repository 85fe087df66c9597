"""The model-to-data evidence as residuals (the calibrations' objectives), and the scale fit with it."""

import numpy as np

from handik.hand.layout import PARAM_NAMES
from handik.sensor.camera import CameraIntrinsics
from handik.solve.calibrate import calibrate_scale
from handik.solve.model_residuals import SampleResiduals
from handik.solve.silhouette import SilhouetteMap
from handik.synthetic.render import render_hand

CAMERA = CameraIntrinsics.default(320, 240)
INTRINSICS = (CAMERA.fx, CAMERA.fy, CAMERA.cx, CAMERA.cy)


def _flat_hand() -> np.ndarray:
    theta = np.zeros(26)
    theta[2] = 0.45
    return theta


def _view(model, theta):
    """The rendered points (every 3rd pixel) and the map of the measured depth, with its depth."""
    frame = render_hand(model, theta, CAMERA)
    v, u = np.nonzero(frame.depth_m > 0)
    points = CAMERA.backproject_pixels(u, v, frame.depth_m[v, u])[::3]
    return points, SilhouetteMap.around_hand(frame.depth_m, frame.depth_m > 0, INTRINSICS, 2)


def test_the_true_pose_has_no_evidence_against_it_and_a_lifted_finger_has(model):
    """At the rendered pose no sample lies outside or in front (beyond the grid's cell); the
    index finger's PIP bent 57 degrees lifts its middle and distal phalanges in front of the
    measured surface (in front, by centimetres), and the hand moved 3 cm sideways puts samples
    outside the silhouette."""
    truth = _flat_hand()
    _, smap = _view(model, truth)
    samples = SampleResiduals(model)
    outside, in_front = samples.of(truth, smap)
    assert outside.shape == in_front.shape == (len(samples),)
    assert outside.max() < 2e-3 and in_front.max() == 0.0
    bent = truth.copy()
    bent[PARAM_NAMES.index("index_pip_flex")] = 1.0
    _, in_front = samples.of(bent, smap)
    assert np.sum(in_front > 0) >= 5 and in_front.max() > 0.01
    moved = truth.copy()
    moved[0] += 0.03
    outside, _ = samples.of(moved, smap)
    assert np.sum(outside > 5e-3) >= 5
    no_depth = SilhouetteMap(smap.inside, smap.nearest_v, smap.nearest_u, smap.v0, smap.u0, smap.step, smap.intrinsics)
    assert not samples.of(bent, no_depth)[1].any()


def test_the_scale_fit_with_the_silhouettes_finds_the_true_size(model):
    """From the true poses of three views of a hand 10 % larger than the model, with their maps:
    the scale within 1 %, and the objective lowest there (the model-to-data terms added)."""
    truth = np.array([_flat_hand(), _flat_hand(), _flat_hand()])
    truth[1, 3:6] = [0.0, 0.5, 0.0]
    truth[2, PARAM_NAMES.index("index_mcp_flex")] = 0.8
    user = model.with_scale(1.1)
    views = [_view(user, t) for t in truth]
    found = calibrate_scale(model, [p for p, _ in views], truth, silhouettes=[m for _, m in views])
    assert abs(found.scale - 1.1) < 0.011, found.scale
    assert found.distance_m == found.distances_m.min()
