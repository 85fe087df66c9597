import numpy as np
import pytest
import scipy.ndimage as ndi

from handik.preprocess.morphology import dilate, distance_transform, erode, far_side_of_jumps, fill_holes, label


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


def test_label_equals_scipy_numbering_included():
    components = 0
    for mask in random_masks(seed=3):
        labels, n = label(mask)
        expected, m = ndi.label(mask, structure=np.ones((3, 3)))
        assert n == m
        np.testing.assert_array_equal(labels, expected)
        components += n
    assert components > 500
    # a U whose arms meet only at the bottom, and a diagonal touch: one component each, numbered
    # by their first pixels in raster order
    mask = np.array([[1, 0, 1, 0, 0], [1, 0, 1, 0, 1], [1, 1, 1, 0, 0], [0, 0, 0, 1, 0]], dtype=bool)
    labels, n = label(mask)
    assert n == 2
    np.testing.assert_array_equal(labels, [[1, 0, 1, 0, 0], [1, 0, 1, 0, 2], [1, 1, 1, 0, 0], [0, 0, 0, 1, 0]])
    assert label(np.zeros((3, 4), dtype=bool))[1] == 0


def test_bad_masks_are_refused():
    with pytest.raises(ValueError, match="no False pixel"):
        distance_transform(np.ones((4, 4), dtype=bool))
    with pytest.raises(ValueError, match="must be 2-D"):
        distance_transform(np.zeros(4, dtype=bool))
    for function in (fill_holes, label, dilate):
        with pytest.raises(ValueError, match="must be 2-D"):
            function(np.zeros(4, dtype=bool))


def test_erode_equals_scipy():
    for mask in random_masks(seed=2):
        np.testing.assert_array_equal(erode(mask), ndi.binary_erosion(mask, structure=np.ones((3, 3))))


def test_far_side_of_jumps_literal_and_random():
    depth = np.array([[0.50, 0.50, 0.80, 0.0], [0.50, 0.51, 0.80, 0.80], [0.90, 0.50, 0.0, 0.80]])
    expected = np.array([[False, False, True, False], [False, False, True, False], [True, False, False, False]])
    np.testing.assert_array_equal(far_side_of_jumps(depth, 0.02), expected)
    rng = np.random.default_rng(3)
    for _ in range(50):
        d = rng.uniform(0.3, 1.0, size=rng.integers(1, 30, 2)) * (rng.random(2) > 0.1).all()
        d[rng.random(d.shape) < 0.1] = 0.0
        far = np.zeros(d.shape, dtype=bool)
        measured = d > 0
        jump = (np.abs(np.diff(d, axis=1)) > 0.05) & measured[:, 1:] & measured[:, :-1]
        far[:, 1:] |= jump & (d[:, 1:] > d[:, :-1])
        far[:, :-1] |= jump & ~(d[:, 1:] > d[:, :-1])
        jump = (np.abs(np.diff(d, axis=0)) > 0.05) & measured[1:] & measured[:-1]
        far[1:] |= jump & (d[1:] > d[:-1])
        far[:-1] |= jump & ~(d[1:] > d[:-1])
        np.testing.assert_array_equal(far_side_of_jumps(d, 0.05), far)


def test_dilate_equals_scipy():
    for mask in random_masks(seed=4):
        for iterations in (1, 2, 3):
            np.testing.assert_array_equal(
                dilate(mask, iterations), ndi.binary_dilation(mask, structure=np.ones((3, 3)), iterations=iterations)
            )


def test_creases_mark_a_valley_bottom_not_a_bump_nor_a_slope():
    """Two planes meeting in a valley (a ball on a palm, fingers side by side) have a crease
    along its bottom, one pixel wide; a ridge, a cylinder bulging towards the camera and a
    slope have none; the NumPy reference gives the same pixels on a noisy image with dropouts."""
    from handik.preprocess.morphology import creases, creases_reference

    u = np.arange(80, dtype=float)
    x = (u - 40) * 0.002  # 2 mm per pixel at 0.4 m (fx 200)
    ridge = np.tile(0.4 + 0.6 * np.abs(x), (20, 1))  # nearest in the middle: a ridge, no crease
    assert not creases(ridge, 0.008, 0.002, 200.0, 0.02).any()
    valley = np.tile(0.448 - 0.6 * np.abs(x), (20, 1))  # farthest in the middle: a valley
    found = creases(valley, 0.008, 0.002, 200.0, 0.02)
    assert found[:, 40].all() and found.sum() == 20
    bump = np.tile(0.4 - np.sqrt(np.maximum(0.05**2 - x**2, 0)) + 0.05, (20, 1))
    # (where it meets the plane behind it is a crease: the bump itself has none)
    assert not creases(bump, 0.008, 0.002, 200.0, 0.02)[:, np.abs(x) < 0.04].any()
    slope = np.tile(0.4 + 0.5 * x, (20, 1))
    assert not creases(slope, 0.008, 0.002, 200.0, 0.02).any()
    rng = np.random.default_rng(0)
    noisy = valley + rng.normal(0, 0.0005, valley.shape)
    noisy[rng.random(noisy.shape) < 0.05] = 0.0
    expected = creases_reference(noisy, 0.008, 0.002, 200.0, 0.02)
    np.testing.assert_array_equal(creases(noisy, 0.008, 0.002, 200.0, 0.02), expected)
