import numpy as np

from handik.preprocess.surfaces import find_surface


def _grid(n_u, n_v, spacing):
    u, v = np.meshgrid(np.arange(n_u) * spacing, np.arange(n_v) * spacing)
    return u.ravel(), v.ravel()


def test_a_tilted_table_top_is_a_surface():
    rng = np.random.default_rng(0)
    u, v = _grid(60, 20, 0.01)  # 60 x 20 cm
    axis_u, axis_v = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.6, 0.8])
    points = np.outer(u, axis_u) + np.outer(v, axis_v) + [0.0, 0.1, 0.5]
    points += rng.normal(scale=0.0015, size=points.shape)
    found = find_surface(points)
    assert found is not None
    normal, offset = found
    np.testing.assert_allclose(abs(normal @ np.cross(axis_u, axis_v)), 1.0, atol=1e-3)
    assert np.median(np.abs(points @ normal - offset)) < 0.002


def test_a_hand_sized_plane_and_a_torso_are_not():
    u, v = _grid(19, 9, 0.01)  # a flat hand: 19 x 9 cm
    hand = np.stack([u, v, np.full_like(u, 0.4)], axis=1)
    assert find_surface(hand) is None
    # a torso: a cylinder of radius 17 cm, 60 cm tall, its camera-facing half
    angle, height = np.meshgrid(np.linspace(-1.4, 1.4, 60), np.linspace(0.0, 0.6, 60))
    torso = np.stack([0.17 * np.sin(angle), height, 0.8 - 0.17 * np.cos(angle)], axis=-1).reshape(-1, 3)
    assert find_surface(torso) is None
    assert find_surface(torso[:2]) is None


def test_a_plane_through_a_hand_and_bands_far_from_it_is_no_surface():
    """A flat hand (19 x 9 cm) and two strips (3 x 40 cm) 30 cm away in the same plane (where it crosses a
    body): together they spread like a table, but on the image's grid they are three patches,
    and the largest, the hand, is no surface."""
    u, v = _grid(19, 9, 0.01)
    hand = np.stack([u, v, np.full_like(u, 0.4)], axis=1)
    su, sv = _grid(3, 40, 0.01)  # strips 3 x 40 cm
    strips = [np.stack([su + x, sv - 0.15, np.full_like(su, 0.4)], axis=1) for x in (-0.3, 0.5)]
    points = np.concatenate([hand, *strips])
    cells = np.rint(points[:, :2] / 0.01).astype(int)  # (a 1 cm grid: the strips 30 cm away)
    assert find_surface(points) is not None  # (without the grid: the spread of a surface)
    assert find_surface(points, cells=cells) is None
    # a table's grid cells are one patch: still a surface
    table_u, table_v = _grid(60, 20, 0.01)
    table = np.stack([table_u, table_v, np.full_like(table_u, 0.6)], axis=1)
    assert find_surface(table, cells=np.rint(table[:, :2] / 0.01).astype(int)) is not None
