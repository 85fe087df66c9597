import numpy as np
import pytest
from scipy.spatial import cKDTree
from scipy.spatial.distance import cdist

from handik.geometry.capsules import (
    capsule_areas,
    closest_points,
    closest_points_reference,
    sample_capsule_surface,
    segment_distances,
    signed_distances,
)
from handik.hand.kinematics import capsules


@pytest.fixture
def hand_capsules(model):
    theta = model.zero_pose()
    theta[6:] = np.random.default_rng(3).uniform(model.lower[6:], model.upper[6:])
    return capsules(model, theta)


def test_kernel_equals_numpy_reference_on_10000_points(hand_capsules):
    starts, ends, radii = hand_capsules
    rng = np.random.default_rng(11)
    centre = starts.mean(axis=0)
    queries = centre + rng.normal(size=(10_000, 3)) * 0.06
    s1, p1, d1, n1 = closest_points(queries, starts, ends, radii)
    s2, p2, d2, n2 = closest_points_reference(queries, starts, ends, radii)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_allclose(p1, p2, atol=1e-9)
    np.testing.assert_allclose(d1, d2, atol=1e-9)
    np.testing.assert_allclose(n1, n2, atol=1e-9)
    np.testing.assert_allclose(signed_distances(queries, starts, ends, radii), d2, atol=1e-12)


@pytest.mark.slow
def test_reference_agrees_with_brute_force_surface_sampling(hand_capsules):
    """Outside the union, the distance is that to the nearest of many union-surface samples."""
    starts, ends, radii = hand_capsules
    rng = np.random.default_rng(5)
    samples, _, _ = sample_capsule_surface(starts, ends, radii, 400_000, rng)
    queries = starts.mean(axis=0) + rng.normal(size=(300, 3)) * 0.06
    _, points, dist, normals = closest_points_reference(queries, starts, ends, radii)
    outside = dist > 0.002
    assert outside.sum() > 100
    tree = cKDTree(samples)
    brute = tree.query(queries[outside])[0]
    # the sampling spacing (about 0.4 mm at this density) bounds how far brute force can be above
    assert np.all(brute >= dist[outside] - 1e-9)
    assert np.all(brute - dist[outside] < 6e-4)
    # the reported point is on the reported capsule's surface, along the normal from the query
    np.testing.assert_allclose(queries - points, dist[:, None] * normals, atol=1e-12)


def test_single_capsule_literal_values():
    starts = np.array([[0.0, 0.0, 0.0]])
    ends = np.array([[1.0, 0.0, 0.0]])
    radii = np.array([0.25])
    queries = np.array([[0.5, 1.0, 0.0], [2.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.5, 0.1, 0.0]])
    seg, points, dist, normals = closest_points(queries, starts, ends, radii)
    np.testing.assert_allclose(dist, [0.75, 0.75, 0.75, -0.15])
    np.testing.assert_allclose(points, [[0.5, 0.25, 0], [1.25, 0, 0], [-0.25, 0, 0], [0.5, 0.25, 0]])
    np.testing.assert_allclose(normals, [[0, 1, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0]])
    assert np.all(seg == 0)


def test_query_on_the_axis_gets_a_perpendicular_normal():
    starts = np.array([[0.0, 0.0, 0.0]])
    ends = np.array([[0.0, 0.0, 2.0]])
    radii = np.array([0.5])
    for fn in (closest_points, closest_points_reference):
        _, points, dist, normals = fn(np.array([[0.0, 0.0, 1.0]]), starts, ends, radii)
        assert dist[0] == -0.5
        assert np.linalg.norm(normals[0]) == pytest.approx(1.0)
        assert normals[0] @ [0, 0, 1] == 0.0
        np.testing.assert_allclose(np.linalg.norm(points[0] - [0, 0, 1.0]), 0.5)


def test_degenerate_capsule_is_a_sphere():
    starts = ends = np.array([[0.0, 0.0, 1.0]])
    _, points, dist, _ = closest_points(np.array([[0.0, 3.0, 1.0]]), starts, ends, np.array([1.0]))
    assert dist[0] == pytest.approx(2.0)
    np.testing.assert_allclose(points[0], [0.0, 1.0, 1.0])


def test_normal_compatibility_skips_the_back_of_a_neighbour():
    # two parallel capsules; a query just above the lower one, whose normal faces down (it
    # lies on the underside of the upper one), must be matched to the upper capsule
    starts = np.array([[0.0, 0.0, 0.0], [0.0, 0.03, 0.0]])
    ends = starts + [0.05, 0.0, 0.0]
    radii = np.array([0.01, 0.01])
    query = np.array([[0.02, 0.0125, 0.0]])
    down = np.array([[0.0, -1.0, 0.0]])
    out = np.empty((1, 3))
    from handik.geometry.capsules import closest_points_into

    seg = np.empty(1, dtype=np.int64)
    dist = np.empty(1)
    normals = np.empty((1, 3))
    closest_points_into(query, starts, ends, radii, seg, out, dist, normals, down, 0.0)
    assert seg[0] == 1 and dist[0] == pytest.approx(0.0075)
    closest_points_into(query, starts, ends, radii, seg, out, dist, normals, down, -2.0)
    assert seg[0] == 0 and dist[0] == pytest.approx(0.0025)


def test_surface_samples_lie_on_the_union(hand_capsules):
    starts, ends, radii = hand_capsules
    rng = np.random.default_rng(1)
    points, seg, normals = sample_capsule_surface(starts, ends, radii, 5000, rng)
    assert points.shape == (5000, 3) and seg.shape == (5000,)
    np.testing.assert_allclose(signed_distances(points, starts, ends, radii), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0)
    # each sample is on the surface of the capsule it was drawn from, with that capsule's normal
    a, b, r = starts[seg], ends[seg], radii[seg]
    t = np.clip(np.einsum("ki,ki->k", points - a, b - a) / np.einsum("ki,ki->k", b - a, b - a), 0, 1)
    offset = points - (a + t[:, None] * (b - a))
    np.testing.assert_allclose(np.linalg.norm(offset, axis=1), r, atol=1e-12)
    np.testing.assert_allclose(offset / r[:, None], normals, atol=1e-9)


def test_surface_samples_are_area_uniform():
    starts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    ends = np.array([[0.0, 0.0, 2.0], [1.0, 0.0, 0.5]])
    radii = np.array([0.1, 0.2])
    _, seg, _ = sample_capsule_surface(starts, ends, radii, 40_000, np.random.default_rng(0), union=False)
    share = capsule_areas(starts, ends, radii) / capsule_areas(starts, ends, radii).sum()
    np.testing.assert_allclose(np.bincount(seg) / 40_000, share, atol=0.01)


def test_segment_distances_against_brute_force():
    rng = np.random.default_rng(8)
    p0, p1, q0, q1 = rng.normal(size=(4, 200, 3))
    p1[:5] = p0[:5]  # degenerate first segments
    q1[5:10] = q0[5:10]
    t = np.linspace(0, 1, 401)
    a = p0[:, None] + t[None, :, None] * (p1 - p0)[:, None]
    b = q0[:, None] + t[None, :, None] * (q1 - q0)[:, None]
    brute = np.array([cdist(x, y).min() for x, y in zip(a, b, strict=True)])  # all 401 x 401 pairs
    exact = segment_distances(p0, p1, q0, q1)
    assert np.all(exact <= brute + 1e-12)
    assert np.all(brute - exact < 2e-4)


def test_bad_capsule_shapes_are_rejected():
    with pytest.raises(ValueError, match=r"starts and ends must have shape \(S, 3\)"):
        closest_points(np.zeros((1, 3)), np.zeros((2, 2)), np.zeros((2, 2)), np.ones(2))
    with pytest.raises(ValueError, match="radii must have shape"):
        closest_points(np.zeros((1, 3)), np.zeros((2, 3)), np.zeros((2, 3)), np.ones(3))
