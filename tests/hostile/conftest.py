"""Helpers of the hostile-input suite (issue 17): every case runs under a time limit, and a
refusal must be one line on stderr with exit status 2, the inputs untouched.

Fixtures:

- ``handik_cli(*args)`` runs the command line in this process (fast) and returns ``(status,
  out, err)``; a traceback fails the test as an uncaught exception, a RuntimeWarning (NumPy's
  overflow or invalid-value warnings: a silently wrong number) as an error.
- ``check``: ``check.process(*args)`` runs the command line in a fresh interpreter, for what
  could crash the process (a segfault); ``check.refused(result, *words)`` asserts the one-line
  refusal; ``check.skipped(result)`` the skipped-frame lines of a run that went on;
  ``check.Inputs(folder)`` snapshots files, ``.unchanged()`` asserts they are byte-identical.
- ``recording``: a fresh copy of an 8-frame 80x60 recording folder.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import warnings
from pathlib import Path
from types import SimpleNamespace
from typing import NamedTuple

import pytest

import handik
from handik.cli.main import main
from handik.sensor.camera import CameraIntrinsics
from handik.synthetic.render import SensorNoise
from handik.synthetic.scenarios import scenario
from handik.synthetic.synth import synthesize

CASE_LIMIT_S = 120  # per test: far above any case (about a second; the first tracking run compiles)
PROCESS_LIMIT_S = 60
FRAMES = 8


class TimedOut(BaseException):
    """A case ran past :data:`CASE_LIMIT_S` (a hang); BaseException so no handler swallows it."""


@pytest.fixture(autouse=True)
def time_limit():
    """Every case under a SIGALRM time limit (the suite does not use pytest-timeout)."""

    def expire(signum, frame):
        raise TimedOut(f"the case ran longer than {CASE_LIMIT_S} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(CASE_LIMIT_S)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


class Result(NamedTuple):
    status: int
    out: str
    err: str


@pytest.fixture
def handik_cli(capsys):
    """``handik_cli(*args)``: the CLI run in this process (see the module docstring)."""

    def run(*args) -> Result:
        capsys.readouterr()
        with warnings.catch_warnings():
            # NumPy's overflow and invalid-value warnings, Pillow's decompression-bomb warning (not
            # numba's own warnings while it compiles, nor third parties' deprecations)
            warnings.simplefilter("error", RuntimeWarning)
            status = main([str(a) for a in args])
        out, err = capsys.readouterr()
        return Result(status, out, err)

    return run


def handik_process(*args, timeout: float = PROCESS_LIMIT_S) -> Result:
    """The CLI in a fresh interpreter (the same package as these tests import)."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(handik.__file__).parents[1]),
                                                       os.environ.get("PYTHONPATH", "")])}  # fmt: skip
    proc = subprocess.run([sys.executable, "-m", "handik.cli.main", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env)  # fmt: skip
    return Result(proc.returncode, proc.stdout, proc.stderr)


def refused(result: Result, *words: str) -> str:
    """Assert a clean refusal: exit status 2, exactly one line on stderr (``handik: error: ...``)
    holding every one of ``words``, no traceback; returns that line."""
    lines = result.err.splitlines()
    assert result.status == 2, result
    assert len(lines) == 1 and lines[0].startswith("handik: error: "), result.err
    assert "Traceback" not in result.err
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


def skipped_lines(result: Result) -> list[str]:
    """The ``skipped frame N: ...`` lines of a run that went on (exit 0, nothing else on stderr
    but the progress bar)."""
    assert result.status == 0, result
    assert "Traceback" not in result.err
    lines = [line for line in result.err.splitlines() if line.strip() and not line.startswith("tracking")]
    assert all(line.startswith(("skipped frame ", "note: ")) for line in lines), lines
    return [line for line in lines if line.startswith("skipped frame ")]


class Inputs:
    """A snapshot of every regular file under ``root``; :meth:`unchanged` asserts they are
    byte-identical (and still there) after a run."""

    def __init__(self, *roots: Path) -> None:
        self.digests = {p: _digest(p) for root in roots for p in _files(root)}

    def unchanged(self) -> None:
        for path, digest in self.digests.items():
            assert _digest(path) == digest, f"{path} changed"


def _files(root: Path):
    if root.is_file() or root.is_symlink():
        yield root
        return
    for p in sorted(root.rglob("*")):
        if p.is_file() and not p.is_symlink():
            yield p


def _digest(path: Path) -> str:
    if path.is_symlink():
        return "link:" + os.readlink(path)
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.fixture(scope="session")
def check():
    """The suite's assertions and the fresh-interpreter runner (see the module docstring)."""
    return SimpleNamespace(process=handik_process, refused=refused, skipped=skipped_lines, Inputs=Inputs)


@pytest.fixture(scope="session")
def small_recording(tmp_path_factory) -> Path:
    """8 frames of the ``spread`` scenario at 80x60 (a recording folder); copy it before changing it."""
    from handik.hand.model import HandModel

    model = HandModel.default()
    out = tmp_path_factory.mktemp("hostile") / "rec"
    camera = CameraIntrinsics.default(80, 60)
    synthesize(scenario("spread", model).theta[:FRAMES], out, camera, model, SensorNoise(), seed=1)
    return out


@pytest.fixture
def recording(small_recording, tmp_path) -> Path:
    """A fresh copy of :func:`small_recording` in the test's own folder."""
    import shutil

    return Path(shutil.copytree(small_recording, tmp_path / "rec"))
