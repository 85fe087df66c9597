import numpy as np

from handik.synergy.demonstration import learn_from_postures
from handik.synergy.pca import principal_angles


def movement(direction, n=120, amplitude=1.0, seed=0):
    """Back and forth along ``direction`` (20,) from the flat hand, with small noise."""
    rng = np.random.default_rng(seed)
    t = amplitude * 0.5 * (1 - np.cos(np.linspace(0, 4 * np.pi, n)))
    return t[:, None] * direction[None, :] + 0.005 * rng.normal(size=(n, 20))


def test_learns_the_demonstrated_directions():
    index_curl = np.zeros(20)
    index_curl[5:8] = [0.6, 0.7, 0.4]  # index MCP, PIP, DIP flexing together
    thumb_opposition = np.zeros(20)
    thumb_opposition[0:4] = [0.7, 0.5, 0.3, 0.2]
    directions = [d / np.linalg.norm(d) for d in (index_curl, thumb_opposition)]
    model = learn_from_postures([movement(directions[0]), movement(directions[1], seed=1)], np.zeros(20))
    assert model.n_components_ == 2
    angles = np.rad2deg(principal_angles(model.components_.T, np.column_stack(directions)))
    print("angles between learned and demonstrated synergies (deg):", np.round(angles, 2))
    assert np.all(angles < 2.0)
    # one synergy per demonstration, each close to its movement
    for d in directions:
        assert np.max(np.abs(model.components_ @ d)) > 0.999
    # ordered by the demonstrated postures' variance along them, a share of their total
    assert np.all(np.diff(model.explained_variance_) <= 0)
    assert 0.9 < model.explained_variance_ratio_.sum() <= 1.0
