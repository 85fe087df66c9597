"""The fit monitor: the true pose passes, a wrong pose that explains the points is flagged."""

import numpy as np

from handik.geometry.rotations import matrix_to_rotvec, rotvec_to_matrix
from handik.preprocess.segment import SegmentConfig, segment_hand
from handik.sensor.camera import CameraIntrinsics
from handik.solve.ik import IKSolver
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenarios import scenario
from handik.tracker import TrackerConfig
from handik.tracker.monitor import FitMonitor, MonitorConfig


def _frame(model, camera, theta):
    depth = SensorNoise().apply(render_hand(model, theta, camera), camera, np.random.default_rng(0))
    return depth, segment_hand(depth, camera, SegmentConfig(n_points=256))


def test_the_truth_passes_and_a_hand_turned_over_is_flagged(model):
    camera = CameraIntrinsics.default()
    theta = scenario("benchmark", model).theta[40]
    depth, seg = _frame(model, camera, theta)
    monitor = FitMonitor(camera)
    truth = monitor.check(model, theta, depth, seg.mask)
    assert truth.passed and truth.free_space < 0.05 and truth.unexplained < 0.05 and truth.overlap > 0.5
    # turned 180 degrees about the hand's long axis and fitted to the points: the data
    # distance stays small (the back explains the palm's points), the model's side does not
    R = rotvec_to_matrix(theta[3:6])
    start = theta.copy()
    start[3:6] = matrix_to_rotvec(rotvec_to_matrix(R[:, 0] * np.pi) @ R)
    fitted = IKSolver(model, TrackerConfig(method="full").ik_config()).solve(seg.points, start).theta
    wrong = monitor.check(model, fitted, depth, seg.mask)
    assert not wrong.passed and wrong.score > truth.score and "free space" in wrong.reason
    moved = theta.copy()
    moved[0] += 0.1  # 10 cm beside the hand: nothing of the hand explained, the model over nothing
    away = monitor.check(model, moved, depth, seg.mask)
    assert not away.passed and away.unexplained > 0.9 and away.free_space > 0.5


def test_the_grid_samples_the_camera_exactly(model):
    """Cell (i, j) of the grid is pixel (i * step + step // 2, j * step + step // 2): the
    coarse render equals the full render at those pixels."""
    camera = CameraIntrinsics.default(640, 480)
    theta = scenario("benchmark", model).theta[0]
    monitor = FitMonitor(camera, MonitorConfig())
    assert monitor.step == 4 and (monitor.grid.width, monitor.grid.height) == (160, 120)
    coarse = monitor.render(model, theta)
    full = render_hand(model, theta, camera).depth_m
    np.testing.assert_allclose(coarse, monitor.on_grid(full), atol=1e-9)


def test_a_missing_pixel_beside_measured_surface_is_no_free_space(model):
    """``natural`` frame 144 (320x240, 30 fps frames, seeded noise): a curled hand seen from the
    side, whose fingers lose pixels at grazing angles and edges. The true pose: judged by each
    cell's own pixel, 10 % or more of the model lies "in free space", every one of those cells a
    dropout; by the nearest depth measured within a cell (``seen_cells = 1``), none of it."""
    from handik.tracker.monitor import nearest_measured

    camera = CameraIntrinsics.default(320, 240)
    theta = scenario("natural", model).theta[144]
    depth, seg = _frame(model, camera, theta)
    own_pixel = FitMonitor(camera).check(model, theta, depth, seg.mask)
    nearest = FitMonitor(camera, MonitorConfig.nearest_measured_defaults()).check(model, theta, depth, seg.mask)
    assert own_pixel.free_space >= 0.1 and nearest.free_space <= 0.01 and nearest.passed
    noiseless = render_hand(model, theta, camera).depth_m
    assert FitMonitor(camera, MonitorConfig(seen_cells=0)).check(model, theta, noiseless, seg.mask).free_space < 0.01
    grid = np.array([[0.0, 0.5, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.7, 0.0, 0.0, 0.9]])
    near = [[nearest_measured(grid, v, u, 1) for u in range(4)] for v in range(3)]
    np.testing.assert_array_equal(near, [[0.5, 0.5, 0.5, 0.0], [0.5, 0.5, 0.5, 0.9], [0.7, 0.7, 0.9, 0.9]])
    assert nearest_measured(grid, 1, 3, 0) == 0.0 and nearest_measured(grid, 2, 3, 0) == 0.9


def test_a_hand_through_the_object_it_holds_is_flagged(model):
    """scene-cylinder frame 20 (SR305 320x240, the palm to the camera): the hand closed on the
    cylinder (:func:`~handik.synthetic.scenes.holding`) passes, its capsules on the object's
    fitted surface; the fingers curled 0.3 rad further at each joint, through the object,
    fail on the held object alone (behind it, they leave no trace in the image)."""
    from handik.hand.layout import N_POSE, POSTURE_NAMES
    from handik.synthetic.scenes import render_scene, scene
    from handik.tracker.monitor import inside_held

    sc = scene("scene-cylinder", model)
    theta = sc.theta[20]
    frame = render_scene(sc.camera, model, theta, sc.objects(20, theta), np.random.default_rng(0))
    seg = segment_hand(frame.depth_m, sc.camera, SegmentConfig(n_points=256))
    assert seg.held_object is not None and seg.held_object.kind == "cylinder"
    monitor = FitMonitor(sc.camera)
    right = monitor.check(model, theta, frame.depth_m, seg.mask, seg.held_object)
    assert right.passed and right.inside_m < 0.005, right
    through = theta.copy()
    flex = [N_POSE + k for k, name in enumerate(POSTURE_NAMES) if "flex" in name and not name.startswith("thumb")]
    through[flex] = np.minimum(theta[flex] + 0.3, model.upper[flex])
    wrong = monitor.check(model, through, frame.depth_m, seg.mask, seg.held_object)
    assert not wrong.passed and wrong.inside_m > 0.015 and "inside the held cylinder" in wrong.reason, wrong
    assert wrong.score > right.score
    blind = monitor.check(model, through, frame.depth_m, seg.mask)  # (without the object: no evidence)
    assert blind.passed and blind.inside_m == 0.0, blind
    assert inside_held(model, through, seg.held_object) == wrong.inside_m
    off = FitMonitor(sc.camera, MonitorConfig(max_inside_m=0.0)).check(model, through, frame.depth_m, seg.mask,
                                                                       seg.held_object)  # fmt: skip
    assert off.passed and off.inside_m == 0.0


def test_the_flag_rates_count_a_fit_inside_the_held_object():
    """:func:`~handik.evaluate.monitor.flag_rates` on four literal fits: two wrong (40 mm), one
    in free space, one inside the held object; two right (5 mm), one inside it."""
    from handik.evaluate.monitor import flag_rates

    worst, free, unexplained = [40.0, 40.0, 5.0, 5.0], [0.2, 0.0, 0.0, 0.0], [0.0] * 4
    inside = [0.0, 0.02, 0.0, 0.02]
    without = flag_rates(worst, free, unexplained, 0.12, 0.2)
    assert (without.recall, without.false_alarms, without.precision) == (0.5, 0.0, 1.0)
    assert flag_rates(worst, free, unexplained, 0.12, 0.2, inside, 0.0) == without  # (0: not judged)
    held = flag_rates(worst, free, unexplained, 0.12, 0.2, inside, 0.015)
    assert (held.recall, held.false_alarms, held.n_flagged) == (1.0, 0.5, 3)
    assert held.precision == 2 / 3
