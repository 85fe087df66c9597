"""Shared fixtures: the default model and seeded generators."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from handik.hand.model import HandModel

# hypothesis draws the same examples on every run (CI reproducible; a failure found once is
# found again), as every other random draw of the tests is seeded
settings.register_profile("handik", derandomize=True)
settings.load_profile("handik")


@pytest.fixture(scope="session")
def model() -> HandModel:
    return HandModel.default()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture
def random_thetas(model, rng):
    """``random_thetas(n)``: n poses (n, 26), angles uniform within the limits, random pose."""

    def make(n: int) -> np.ndarray:
        theta = np.empty((n, 26))
        theta[:, 0:3] = rng.normal(size=(n, 3)) * 0.1 + [0.0, 0.0, 0.5]
        theta[:, 3:6] = rng.normal(size=(n, 3))
        theta[:, 6:] = rng.uniform(model.lower[6:], model.upper[6:], size=(n, 20))
        return theta

    return make


SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """``../shared/data`` beside the repository (real recordings); skips the test if absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data not found at {SHARED_DATA}")
    return SHARED_DATA
