"""Palms facing the camera with fingers curled towards it, every frame a jump: the finger search.

Run: ``python benchmarks/curled_jumps.py [--seeds 0,1,2] [--frames 30] [--rounds 0,3]`` (prints;
no asserts; about a minute per seed and setting on 2 cores).

The scene the real SR305 spread-fingers frames are (every 20th frame of a recording: each
frame far from the one before), made with ground truth: the default hand at 45-60 cm from an
SR305-like 640x480 camera, its palm towards the camera, turned in the image plane by up to
±40° and tilted by up to ±25°, each finger curled towards the camera by a random share
(2 in 5 nearly straight) and the thumb anywhere in its range, each frame drawn anew; rendered
with the default sensor noise and tracked by ``Tracker.track`` with the default method and
monitor, ``TrackerConfig.search_finger_rounds`` set to each value of ``--rounds``.

Per setting: the share of the tracked keypoints consistent with free space (the test of
``tests/test_real_frames.py``, :func:`handik.tracker.monitor.inconsistent_keypoints`; the true
keypoints' share beside it, which the test should pass), the keypoints' error against the
truth (mm, median and mean over frames of the per-frame mean), the frames ``suspect`` and
the milliseconds per frame.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from handik.geometry.rotations import matrix_to_rotvec, rotvec_to_matrix
from handik.hand.collision import random_posture
from handik.hand.keypoints import keypoints
from handik.hand.layout import KEYPOINT_NAMES, N_POSE
from handik.hand.model import HandModel
from handik.synthetic.render import SensorNoise, render_hand
from handik.synthetic.scenes import camera as scene_camera
from handik.tracker import Tracker, TrackerConfig
from handik.tracker.monitor import inconsistent_keypoints


def palm_to_camera(model: HandModel) -> np.ndarray:
    """The hand's global rotation (3, 3) that makes its palm face the camera (the palm's
    normal along -z) and its fingers point up the image (-y), its posture the zero pose's."""
    kp = keypoints(model, model.zero_pose())
    wrist, index, pinky = (kp[KEYPOINT_NAMES.index(n)] for n in ("wrist", "index_mcp", "pinky_mcp"))
    up = (index + pinky) / 2 - wrist
    up /= np.linalg.norm(up)
    normal = np.cross(index - wrist, pinky - wrist)  # (the palm's side for a right hand; checked below)
    normal -= normal.dot(up) * up
    normal /= np.linalg.norm(normal)
    flexed = model.zero_pose()
    flexed[N_POSE + 4 * 2 + 1 : N_POSE + 4 * 2 + 4] = 0.8  # the middle finger curled: it moves to the palm's side
    tip = keypoints(model, flexed)[KEYPOINT_NAMES.index("middle_tip")] - kp[KEYPOINT_NAMES.index("middle_mcp")]
    if tip.dot(normal) < 0:
        normal = -normal
    side = np.cross(up, normal)
    source = np.stack([up, normal, side], axis=1)
    target_up, target_normal = np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, -1.0])
    target = np.stack([target_up, target_normal, np.cross(target_up, target_normal)], axis=1)
    return target @ source.T @ rotvec_to_matrix(model.zero_pose()[3:6])  # (the turn after the zero pose's own)


def frames_of(model: HandModel, n: int, seed: int) -> np.ndarray:
    """``n`` poses (n, 26) of the scene described in the module docstring."""
    rng = np.random.default_rng(seed)
    base = palm_to_camera(model)
    out = []
    for _ in range(n):
        turn = rotvec_to_matrix(np.array([*np.deg2rad(rng.uniform(-25, 25, 2)), np.deg2rad(rng.uniform(-40, 40))]))
        theta = random_posture(model, rng)
        for d in range(1, 5):  # (abduction kept; the three flexions scaled)
            theta[N_POSE + 4 * d + 1 : N_POSE + 4 * d + 4] *= 0.15 if rng.random() < 0.4 else 0.6
        theta[3:6] = matrix_to_rotvec(turn @ base)
        theta[:3] = 0.0
        wrist = keypoints(model, theta)[0]
        theta[:3] = np.array([rng.uniform(-0.05, 0.05), rng.uniform(0.02, 0.08), rng.uniform(0.45, 0.6)]) - wrist
        out.append(model.clip_to_limits(theta))
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0,1,2")
    parser.add_argument("--frames", type=int, default=30)
    parser.add_argument("--rounds", default="0,3", help="Values of TrackerConfig.search_finger_rounds.")
    args = parser.parse_args()
    model, cam = HandModel.default(), scene_camera("sr305-640")
    print(f"{'seed':>4} {'rounds':>6} {'consistent':>10} {'truth':>6} {'kp median mm':>12} {'mean':>6} "
          f"{'suspect':>7} {'ms/frame':>8}")  # fmt: skip
    for seed in (int(s) for s in args.seeds.split(",")):
        truth = frames_of(model, args.frames, seed)
        rng = np.random.default_rng(1000 + seed)
        depth = [SensorNoise().apply(render_hand(model, theta, cam), cam, rng) for theta in truth]
        for rounds in (int(r) for r in args.rounds.split(",")):
            tracker = Tracker(model, cam, config=TrackerConfig(search_finger_rounds=rounds))
            t0 = time.perf_counter()
            results = list(tracker.track(depth, threads=1))
            ms = (time.perf_counter() - t0) * 1e3 / len(depth)
            bad, bad_truth, error, suspect = [], [], [], 0
            for result, theta, d in zip(results, truth, depth, strict=True):
                kp, kt = keypoints(model, result.theta), keypoints(model, theta)
                bad.extend(inconsistent_keypoints(kp, d, cam))
                bad_truth.extend(inconsistent_keypoints(kt, d, cam))
                error.append(np.linalg.norm(kp - kt, axis=1).mean() * 1e3)
                suspect += result.status.value == "suspect"
            print(f"{seed:>4} {rounds:>6} {1 - np.mean(bad):>10.1%} {1 - np.mean(bad_truth):>6.1%} "
                  f"{np.median(error):>12.1f} {np.mean(error):>6.1f} {suspect:>7} {ms:>8.0f}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
