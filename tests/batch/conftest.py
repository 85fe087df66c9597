"""Small recordings for the batch tests, and what serial ``handik track`` makes of each."""

import json

import numpy as np
import pytest

from handik.cli.main import main
from handik.sensor.camera import CameraIntrinsics
from handik.sensor.recording import Recording
from handik.sensor.sources import write_npz
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.synthetic.synth import synthesize

FRAMES = 4
TRACK = ["--method", "full", "--points", "64", "--no-reinitialise"]  # quick settings, as tests/cli uses


@pytest.fixture(scope="session")
def takes(tmp_path_factory, model):
    """A folder of three recordings: ``rec-a`` and ``rec-b`` (folders), ``rec-c.npz``."""
    root = tmp_path_factory.mktemp("batch") / "takes"
    theta = scenario("fast", model).theta
    for i, name in enumerate(("rec-a", "rec-b", "rec-c")):
        synthesize(theta[8 * i : 8 * i + FRAMES], root / name, CameraIntrinsics.default(), model, SensorNoise(), seed=i)
    rec = Recording(root / "rec-c")  # the third one as a .npz depth stack
    write_npz(root / "rec-c.npz", np.stack([rec.raw(i) for i in range(FRAMES)]), rec.camera, rec.ground_truth)
    for path in sorted((root / "rec-c").iterdir()):
        path.unlink()
    (root / "rec-c").rmdir()
    return root


@pytest.fixture(scope="session")
def serial(takes, tmp_path_factory):
    """``{name: (per-frame CSV bytes, summary)}`` of ``handik track`` on each of ``takes``."""
    out = tmp_path_factory.mktemp("serial")
    results = {}
    for source in ("rec-a", "rec-b", "rec-c.npz"):
        name = source.removesuffix(".npz")
        csv, summary = out / f"{name}.csv", out / f"{name}.json"
        assert main(["track", str(takes / source), "--out", str(csv), "--summary", str(summary), *TRACK]) == 0
        results[name] = (csv.read_bytes(), json.loads(summary.read_text()))
    return results


@pytest.fixture
def broken(tmp_path):
    """A recording folder whose intrinsics.json is not JSON."""
    root = tmp_path / "broken"
    root.mkdir()
    (root / "intrinsics.json").write_text("{width: 320")
    return root


@pytest.fixture(scope="session")
def track_args():
    """The tracker options of every batch test (and of its serial ``handik track`` runs)."""
    return list(TRACK)
