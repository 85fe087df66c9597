"""The region kernels against plain NumPy/SciPy references on seeded random images."""

import numpy as np
import pytest
import scipy.ndimage as ndi

from handik.preprocess.regions import (
    AREA,
    COUNT,
    FAR,
    NEAR,
    U0,
    U1,
    V0,
    V1,
    distance_beyond,
    distance_beyond_reference,
    groups,
    regions,
)


@pytest.fixture
def pieces():
    rng = np.random.default_rng(3)
    mask = ndi.binary_opening(rng.random((60, 80)) < 0.55)
    labels, n = ndi.label(mask, structure=np.ones((3, 3)))
    depth = np.where(mask, rng.uniform(0.3, 0.9, mask.shape), 0.0)
    return labels, n, depth


def test_region_stats_match_numpy(pieces):
    labels, n, depth = pieces
    fx, fy = 300.0, 310.0
    stats = regions(labels, n, depth, fx, fy)
    assert stats.shape == (n + 1, 8) and stats[0, COUNT] == 0
    for k in (1, n // 2, n):
        v, u = np.nonzero(labels == k)
        z = depth[v, u]
        np.testing.assert_allclose(stats[k, [COUNT, NEAR, FAR]], [len(v), z.min(), z.max()])
        np.testing.assert_allclose(stats[k, AREA], np.sum(z**2) / (fx * fy), rtol=1e-12)
        np.testing.assert_array_equal(stats[k, [V0, V1, U0, U1]], [v.min(), v.max(), u.min(), u.max()])


def _groups_reference(labels, n, depth, eligible, radius, join_m):
    """Join by brute force: every pair of pixels within ``radius`` (both directions)."""
    parent = list(range(n + 1))

    def root(a):
        while parent[a] != a:
            a = parent[a]
        return a

    H, W = labels.shape
    for v in range(H):
        for u in range(W):
            a = labels[v, u]
            if a == 0 or not eligible[a]:
                continue
            for q in range(max(v - radius, 0), min(v + radius + 1, H)):
                for p in range(max(u - radius, 0), min(u + radius + 1, W)):
                    b = labels[q, p]
                    if b and b != a and eligible[b] and abs(depth[q, p] - depth[v, u]) < join_m:
                        ra, rb = root(a), root(b)
                        parent[max(ra, rb)] = min(ra, rb)
    return np.array([root(k) for k in range(n + 1)])


def test_join_pieces_matches_brute_force(pieces):
    labels, n, depth = pieces
    eligible = np.ones(n + 1, dtype=bool)
    eligible[0] = False
    eligible[::5] = False  # (specks join nothing)
    got = groups(labels, n, depth, eligible, 2, 0.05)
    np.testing.assert_array_equal(got, _groups_reference(labels, n, depth, eligible, 2, 0.05))
    assert len(np.unique(got[1:])) < n  # some did join


def test_join_pieces_keeps_apart_what_differs_in_depth():
    labels = np.zeros((5, 9), dtype=np.int64)
    labels[:, :4], labels[:, 5:] = 1, 2  # one pixel apart in the image
    depth = np.where(labels == 1, 0.40, 0.0) + np.where(labels == 2, 0.43, 0.0)
    eligible = np.array([False, True, True])
    np.testing.assert_array_equal(groups(labels, 2, depth, eligible, 2, 0.035), [0, 1, 1])
    np.testing.assert_array_equal(groups(labels, 2, depth, eligible, 2, 0.02), [0, 1, 2])
    np.testing.assert_array_equal(groups(labels, 2, depth, eligible, 1, 0.035), [0, 1, 2])


def test_distance_beyond_balls_matches_numpy():
    rng = np.random.default_rng(4)
    points, centres, radii = rng.normal(size=(50, 3)), rng.normal(size=(7, 3)), rng.uniform(0, 0.5, 7)
    expected = np.min(np.linalg.norm(points[:, None] - centres[None], axis=-1) - radii, axis=1)
    np.testing.assert_allclose(distance_beyond(points, centres, radii), expected, rtol=1e-12)
    assert distance_beyond(points, np.zeros((0, 3)), np.zeros(0))[0] == np.inf


@pytest.mark.parametrize("seed", range(5))
def test_distance_beyond_equals_every_point_against_every_ball(seed):
    """The kernels (points by their least squared distance, balls skipping the square root
    where one cannot be nearer) give the same values, bit for bit, as every point against
    every ball: centres on a grid and repeated too (ties), half of them of radius 0 (the
    segmentation's border points), the rest up to 20 cm (its wide discs); and each kind alone."""
    rng = np.random.default_rng(seed)
    points = rng.uniform(-0.3, 0.3, (2000, 3)) + [0, 0, 0.6]
    centres = np.round(rng.uniform(-0.3, 0.3, (300, 3)), 2) + [0, 0, 0.6]
    centres = np.concatenate([centres, centres[:20]])
    radii = np.where(rng.random(320) < 0.5, 0.0, rng.uniform(0, 0.2, 320))
    for keep in (slice(None), radii == 0, radii > 0):
        c, r = centres[keep], radii[keep]
        np.testing.assert_array_equal(distance_beyond(points, c, r), distance_beyond_reference(points, c, r))
