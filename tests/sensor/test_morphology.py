import numpy as np
import pytest
import scipy.ndimage as ndi

from handik.sensor.morphology import distance_transform, fill_holes


def random_masks(n=200, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        h, w = rng.integers(1, 50, 2)
        mask = rng.random((h, w)) < rng.uniform(0.3, 0.97)
        if rng.random() < 0.5:
            mask = ndi.binary_opening(mask)
        yield np.pad(mask, int(rng.integers(0, 2)))


def test_distance_transform_equals_scipy_bit_for_bit():
    checked = 0
    for mask in random_masks():
        if mask.all():
            continue
        np.testing.assert_array_equal(distance_transform(mask), ndi.distance_transform_edt(mask))
        checked += 1
    assert checked > 150


def test_distance_transform_literal_values():
    mask = np.zeros((5, 7), dtype=bool)
    mask[1:4, 1:6] = True
    expected = np.zeros((5, 7))
    expected[1:4, 1:6] = 1.0
    expected[2, 2:5] = 2.0
    np.testing.assert_array_equal(distance_transform(mask), expected)
    one = np.ones((3, 3), dtype=bool)
    one[0, 0] = False
    assert distance_transform(one)[2, 2] == pytest.approx(np.sqrt(8))


def test_fill_holes_equals_scipy():
    for mask in random_masks(seed=1):
        np.testing.assert_array_equal(fill_holes(mask), ndi.binary_fill_holes(mask))


def test_bad_masks_are_refused():
    with pytest.raises(ValueError, match="no False pixel"):
        distance_transform(np.ones((4, 4), dtype=bool))
    with pytest.raises(ValueError, match="must be 2-D"):
        distance_transform(np.zeros(4, dtype=bool))
