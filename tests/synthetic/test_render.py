import numpy as np
import pytest

from handik.geometry.capsules import signed_distances
from handik.hand.collision import random_posture
from handik.hand.kinematics import capsules
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise, capsule_boxes, render_capsules, render_hand


@pytest.fixture
def camera():
    return CameraIntrinsics(320, 240, 238.0, 238.0, 159.5, 119.5, 0.000125)


def test_single_capsule_facing_the_camera_renders_to_analytic_depth(camera):
    z0, r, x0, x1 = 0.5, 0.02, -0.05, 0.04
    frame = render_capsules(camera, np.array([[x0, 0.0, z0]]), np.array([[x1, 0.0, z0]]), np.array([r]))
    u, v = np.meshgrid(np.arange(320), np.arange(240))
    a = (u - camera.cx) / camera.fx
    b = (v - camera.cy) / camera.fy
    # ray (a t, b t, t) meets the cylinder (b t)^2 + (t - z0)^2 = r^2 at its nearer root
    disc = z0**2 - (b**2 + 1) * (z0**2 - r**2)
    with np.errstate(invalid="ignore"):
        t = (z0 - np.sqrt(disc)) / (b**2 + 1)
    body = (disc >= 0) & (a * t > x0 + 1e-3) & (a * t < x1 - 1e-3)
    assert body.sum() > 500
    np.testing.assert_allclose(frame.depth_m[body], t[body], atol=1e-6)
    assert np.all(frame.segment[body] == 0)
    assert np.all(frame.depth_m[frame.segment < 0] == 0)
    # normals point back towards the camera
    assert np.all(frame.normals[body][:, 2] < 0)


def test_nearest_hit_wins(camera):
    starts = np.array([[-0.05, 0.0, 0.6], [0.0, -0.05, 0.5]])
    ends = np.array([[0.05, 0.0, 0.6], [0.0, 0.05, 0.5]])
    frame = render_capsules(camera, starts, ends, np.array([0.01, 0.01]))
    assert frame.segment[120, 160] == 1 and frame.depth_m[120, 160] == pytest.approx(0.49, abs=1e-4)
    assert frame.segment[120, 140] == 0 and frame.depth_m[120, 140] == pytest.approx(0.59, abs=2e-4)
    assert frame.segment[120, 100] == -1


def test_capsules_behind_the_camera_are_not_drawn(camera):
    boxes = capsule_boxes(camera, np.array([[0.0, 0.0, -1.0]]), np.array([[0.1, 0.0, -1.0]]), np.array([0.05]))
    assert boxes[0, 0] > boxes[0, 1]
    frame = render_capsules(camera, np.array([[0.0, 0.0, -1.0]]), np.array([[0.1, 0.0, -1.0]]), np.array([0.05]))
    assert not frame.depth_m.any()


def test_noiseless_backprojection_lies_on_the_model_surface(model, camera):
    rng = np.random.default_rng(1)
    for _ in range(5):
        theta = random_posture(model, rng)
        frame = render_hand(model, theta, camera)
        depth = SensorNoise.none().apply(frame, camera, rng)
        points = camera.backproject(depth)[depth > 0]
        assert len(points) > 1000
        distance = np.abs(signed_distances(points, *capsules(model, theta)))
        assert distance.max() < 5e-4
        # and quantised to 0.125 mm counts, still within half a count along the ray
        raw = camera.to_metres(camera.to_raw(depth))
        points = camera.backproject(raw)[raw > 0]
        assert np.abs(signed_distances(points, *capsules(model, theta))).max() < 5e-4


def test_noise_model_statistics(camera):
    starts = np.array([[-0.2, 0.0, 0.8]])
    ends = np.array([[0.2, 0.0, 0.8]])
    frame = render_capsules(camera, starts, ends, np.array([0.1]))
    clean = frame.depth_m
    noise = SensorNoise(axial_sigma_m_at_1m=0.002, edge_dropout=0.0, dropout=0.0, grazing_deg=90.0, quantise=False)
    noisy = noise.apply(frame, camera, np.random.default_rng(2))
    inside = clean > 0
    error = (noisy - clean)[inside]
    expected = 0.002 * clean[inside] ** 2
    assert np.std(error / expected) == pytest.approx(1.0, abs=0.03)
    assert abs(np.mean(error)) < 1e-4
    quantised = SensorNoise(0.0, 0.0, 0.0, 0.01, 90.0, 0.0, True).apply(frame, camera, np.random.default_rng(2))
    np.testing.assert_allclose(
        quantised[inside] / camera.depth_unit_m, np.rint(quantised[inside] / camera.depth_unit_m)
    )


def test_dropouts_at_edges_and_grazing_angles(camera):
    frame = render_capsules(camera, np.array([[-0.2, 0.0, 0.8]]), np.array([[0.2, 0.0, 0.8]]), np.array([0.1]))
    grazing = SensorNoise(0.0, 0.0, 0.0, 0.01, 60.0, 0.0, False).apply(frame, camera, np.random.default_rng(3))
    lost = (frame.depth_m > 0) & (grazing == 0)
    # lost pixels are where the surface turns away (the rims); none in the middle of the body
    assert lost.sum() > 100
    assert not lost[110:130, 150:170].any()
    edges = SensorNoise(0.0, 0.0, 1.0, 0.01, 90.0, 0.0, False).apply(frame, camera, np.random.default_rng(3))
    assert ((frame.depth_m > 0) & (edges == 0)).sum() > 0
    interior = frame.depth_m[100:140, 100:220] > 0
    assert np.all(edges[100:140, 100:220][interior] > 0)


def test_the_coarse_render_that_stops_each_row_early_draws_what_the_full_one_does(model, camera):
    """render_depth_into stops a row's scan at the first miss after a hit (a capsule wholly in
    front of the camera has a convex image): the same depth and capsule ids as render_into,
    which scans every pixel of each box, on random postures and poses (near, far, off-centre,
    one capsule reaching behind the camera)."""
    from handik.synthetic.render import render_depth_into, render_into

    rng = np.random.default_rng(7)
    hits = 0
    for k in range(40):
        theta = random_posture(model, rng)
        theta[:3] = rng.uniform([-0.15, -0.1, 0.15], [0.15, 0.1, 0.8])
        theta[3:6] = rng.normal(size=3)
        starts, ends, radii = (np.ascontiguousarray(x, dtype=np.float64) for x in capsules(model, theta))
        if k == 0:  # (a capsule through the camera plane: its box is the whole image, scanned in full)
            starts[5, 2] = -0.05
        boxes = capsule_boxes(camera, starts, ends, radii)
        depth, segment = np.empty((camera.height, camera.width)), np.empty((camera.height, camera.width), np.int64)
        full, ids, normals = np.empty_like(depth), np.empty(depth.shape, np.int16), np.zeros(depth.shape + (3,))
        c = camera
        render_depth_into(starts, ends, radii, boxes, c.fx, c.fy, c.cx, c.cy, depth, segment)
        render_into(starts, ends, radii, boxes, c.fx, c.fy, c.cx, c.cy, full, ids, normals)
        assert np.array_equal(depth, full) and np.array_equal(segment, ids)
        hits += int((segment >= 0).sum())
    assert hits > 40 * 500
