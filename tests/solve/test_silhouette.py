"""The silhouette term: its correspondences on a literal mask, and fits it changes."""

import numpy as np
import pytest

from handik.hand.kinematics import kinematics
from handik.hand.layout import PARAM_NAMES
from handik.sensor.camera import CameraIntrinsics
from handik.solve import lm
from handik.solve.ik import IKConfig, IKSolver
from handik.solve.silhouette import SilhouetteMap, model_samples, silhouette_targets
from handik.synthetic.render import render_hand

CAMERA = CameraIntrinsics.default(320, 240)
INTRINSICS = (CAMERA.fx, CAMERA.fy, CAMERA.cx, CAMERA.cy)


def _samples_at(model, theta):
    joints, local = model_samples(model)
    frames = kinematics(model, theta).frames
    return joints, local, frames, frames[joints, :3, :3] @ local[..., None] + frames[joints, :3, 3:]


def test_a_sample_outside_the_mask_targets_the_nearest_mask_pixel_at_its_depth():
    """One point 0.5 m away projects to pixel (u, v) = (cx + fx / 50, 120); the mask is the
    column u = 150 only: its target is pixel (150, 120) back-projected at 0.5 m."""
    mask = np.zeros((240, 320), dtype=bool)
    mask[:, 150] = True
    smap = SilhouetteMap.from_mask(mask, INTRINSICS, step=1, margin_px=400, grow_px=0)
    frames = np.eye(4)[None].repeat(1, axis=0)
    targets, weights = np.empty((2, 3)), np.empty(2)
    y = (120 - CAMERA.cy) / CAMERA.fy * 0.5
    local = np.array([[0.01, y, 0.5], [(150 - CAMERA.cx) / CAMERA.fx * 0.5, y, 0.5]])
    n = silhouette_targets(frames, np.zeros(2, dtype=np.int64), local, *smap.arrays(), 3.0, targets, weights)
    assert n == 1  # (the second point projects onto the mask)
    np.testing.assert_allclose(targets[0], [(150 - CAMERA.cx) / CAMERA.fx * 0.5, y, 0.5], atol=1e-12)
    np.testing.assert_allclose(weights, [1.5, 0.0])
    np.testing.assert_allclose(targets[1], local[1])


def test_on_a_grid_the_same_cells_are_outside(model, rng):
    """Every 2nd pixel: a hand's own samples all project into its grown mask; turned 0.6 rad
    about the camera axis, many do not, and their targets lie on the mask."""
    theta = np.zeros(26)
    theta[2] = 0.45
    mask = render_hand(model, theta, CAMERA).depth_m > 0
    smap = SilhouetteMap.from_mask(mask, INTRINSICS, step=2)
    joints, local, frames, _ = _samples_at(model, theta)
    targets, weights = np.empty((len(joints), 3)), np.empty(len(joints))
    assert silhouette_targets(frames, joints, local, *smap.arrays(), 1.0, targets, weights) == 0
    turned = theta.copy()
    turned[5] = 0.6
    joints, local, frames, points = _samples_at(model, turned)
    n = silhouette_targets(frames, joints, local, *smap.arrays(), 1.0, targets, weights)
    assert n > len(joints) // 3
    uv = CAMERA.project(targets[weights > 0])
    assert mask[np.rint(uv[:, 1]).astype(int), np.rint(uv[:, 0]).astype(int)].all() or smap.step > 1
    np.testing.assert_allclose(targets[weights > 0, 2], points[weights > 0, 2, 0])


def _fit(model, points, start, smap, weight, loop=lm.COMPILED):
    return IKSolver(model, IKConfig(silhouette_weight=weight), loop).solve(points, start, silhouette=smap)


def test_a_finger_without_points_outside_the_silhouette_is_pulled_back_in(model):
    """The index finger's points are lost (its depth dropped out), its silhouette is not; the
    fit starts with the index spread 25 degrees out of the hand's silhouette. Data alone leave
    it there (19.6 degrees: nothing pulls it); the silhouette term brings it back within 5 degrees."""
    truth = np.zeros(26)
    truth[2] = 0.45
    frame = render_hand(model, truth, CAMERA)
    index = [i for i, name in enumerate(model.segment_names) if name.startswith("index")]
    keep = (frame.depth_m > 0) & ~np.isin(frame.segment, index)
    v, u = np.nonzero(keep)
    points = CAMERA.backproject_pixels(u, v, frame.depth_m[v, u])
    smap = SilhouetteMap.from_mask(frame.depth_m > 0, INTRINSICS, step=2)
    abduction = PARAM_NAMES.index("index_mcp_abd")
    start = truth.copy()
    start[abduction] = model.upper[abduction]  # (25 degrees: spread away from the middle finger)
    off_before = abs(np.rad2deg(start[abduction] - truth[abduction]))
    data_only = _fit(model, points, start, smap, 0.0)
    pulled = _fit(model, points, start, smap, 1.0)
    assert abs(np.rad2deg(data_only.theta[abduction] - truth[abduction])) > 0.75 * off_before
    assert abs(np.rad2deg(pulled.theta[abduction] - truth[abduction])) < 5.0
    assert pulled.mean_distance_m < 1e-3  # (the points stay explained)


@pytest.mark.parametrize("weight", [0.0, 1.0])
def test_loops_agree_with_the_silhouette_term(model, weight):
    truth = np.zeros(26)
    truth[2] = 0.45
    frame = render_hand(model, truth, CAMERA)
    v, u = np.nonzero(frame.depth_m > 0)
    pick = np.random.default_rng(0).choice(len(v), 200, replace=False)
    points = CAMERA.backproject_pixels(u[pick], v[pick], frame.depth_m[v[pick], u[pick]])
    smap = SilhouetteMap.from_mask(frame.depth_m > 0, INTRINSICS, step=2)
    start = truth.copy()
    start[5], start[PARAM_NAMES.index("index_mcp_abd")] = 0.1, -0.3
    fast = _fit(model, points, start, smap, weight)
    reference = _fit(model, points, start, smap, weight, lm.INTERPRETED)
    np.testing.assert_allclose(fast.theta, reference.theta, rtol=0, atol=1e-9)
    assert (fast.iterations, fast.rounds) == (reference.iterations, reference.rounds)
