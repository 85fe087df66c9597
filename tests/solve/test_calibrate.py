import numpy as np
import pytest

from handik.evaluate.experiments import prepare_synthetic
from handik.sensor.camera import CameraIntrinsics
from handik.solve.calibrate import ScaleConfig, calibrate_scale
from handik.synthetic.scenarios import scenario


@pytest.fixture(scope="module")
def frames(model):
    """Five frames of the thumb-touch scenario (128 points) rendered at two hand sizes."""
    truth = scenario("thumb-touch", model).theta[0:50:10]
    camera = CameraIntrinsics.default()
    return truth, {s: prepare_synthetic(truth, model.with_scale(s), camera, n_points=128).points for s in (1.0, 1.15)}


@pytest.mark.parametrize("scale", [1.0, 1.15])
def test_calibration_recovers_the_hand_scale(model, frames, scale):
    """From the true poses, five frames give the scale to 0.5%; the model's angles and
    everything but its scale are kept."""
    truth, points = frames
    found = calibrate_scale(model, points[scale], truth)
    assert abs(found.scale - scale) < 0.005 * scale, found.scale
    assert found.distance_m == found.distances_m.min() < 0.5e-3
    assert found.thetas.shape == truth.shape and np.all(np.isfinite(found.thetas))
    # the grid then golden-section search: the grid's points first, then ever closer to the best
    config = ScaleConfig()
    np.testing.assert_allclose(found.scales[: config.grid], np.linspace(config.low, config.high, config.grid))
    assert np.abs(found.scales[config.grid :] - found.scale).max() < (config.high - config.low) / (config.grid - 1)


def test_calibration_checks(model, frames):
    truth, points = frames
    with pytest.raises(ValueError, match=r"thetas must have shape \(5, 26\)"):
        calibrate_scale(model, points[1.0], truth[:4])
    with pytest.raises(ValueError, match="at least one frame"):
        calibrate_scale(model, [], np.zeros((0, 26)))
    with pytest.raises(ValueError, match="0 < low < high"):
        ScaleConfig(low=1.2, high=1.1)
    with pytest.raises(ValueError, match="grid must be at least 3"):
        ScaleConfig(grid=2)
    with pytest.raises(ValueError, match="tolerance must be positive"):
        ScaleConfig(tolerance=0.0)
