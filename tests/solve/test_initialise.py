import numpy as np

from handik.sensor.camera import CameraIntrinsics
from handik.sensor.recording import Recording
from handik.sensor.render import SensorNoise, render_hand
from handik.sensor.segment import SegmentConfig, segment_hand
from handik.solve.initialise import initialise, pose_candidates
from handik.tracker import Tracker, TrackerConfig, default_synergy


def test_candidates_cover_both_ambiguities(model):
    rng = np.random.default_rng(0)
    points = rng.normal(size=(300, 3)) * [0.06, 0.02, 0.005] + [0.0, 0.0, 0.5]
    candidates = pose_candidates(points, model, np.zeros(20))
    assert len(candidates) == 4
    from handik.geometry.rotations import rotvec_to_matrix

    R = rotvec_to_matrix(np.array([c[3:6] for c in candidates]))
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-12)
    distal = R[:, :, 0]
    dorsal = R[:, :, 2]
    assert {round(d[0]) for d in distal} == {-1, 1}  # fingers along +x and -x
    assert {round(d[2]) for d in dorsal} == {-1, 1}  # palm towards and away from the camera


def test_tracker_starts_by_itself(model):
    """Without a given pose the first frame is fitted from scratch (status "initialised")."""
    camera = CameraIntrinsics.default()
    truth = model.zero_pose(0.45)
    truth[6:] = default_synergy().mean
    depth = SensorNoise().apply(render_hand(model, truth, camera), camera, np.random.default_rng(1))
    tracker = Tracker(model, camera, config=TrackerConfig(method="full"))
    first = tracker.process(depth)
    assert first.status == "initialised" and np.all(np.isfinite(first.theta))
    assert first.constraint_error_mm < 5.0
    assert tracker.process(depth).status == "ok"


def test_real_frames_fit_from_scratch(model, shared_data):
    """Each real RealSense frame on its own: the fit starts automatically, within 5 mm."""
    solver = Tracker(model, CameraIntrinsics.default(), config=TrackerConfig(method="full")).initialiser
    distances = []
    for name in ("sr305-open-hand", "sr305-spread-fingers"):
        rec = Recording(shared_data / "depth" / name)
        for i in range(len(rec)):
            seg = segment_hand(rec.depth(i), rec.camera, SegmentConfig(n_points=512))
            distances.append(initialise(solver, seg.points, default_synergy().mean).fit.mean_distance_m * 1e3)
    print("mean point-to-surface distance per frame (mm):", np.round(distances, 2))
    assert max(distances) <= 5.0
