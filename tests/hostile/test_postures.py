"""Hostile posture databases (issue 17): BVH, glove matrices (.mat and text), pose CSVs."""

import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handik.synergy.postures import load_postures

HIERARCHY = """HIERARCHY
ROOT hand
{
 OFFSET 0 0 0
 CHANNELS 3 Xrotation Yrotation Zrotation
 JOINT INDEX_MCP
 {
  OFFSET 1 0 0
  CHANNELS 3 Xrotation Yrotation %s
  End Site
  {
   OFFSET 1 0 0
  }
 }
}
MOTION
"""


@pytest.mark.parametrize(
    ("name", "text", "words"),
    [
        (
            "w.bvh",
            HIERARCHY % "Wrotation" + "Frames: 1\nFrame Time: 0.033\n0 0 0 0 0 0\n",
            "unknown channel 'Wrotation' (expected Xposition .. Zrotation)",
        ),  # was KeyError
        ("z.bvh", HIERARCHY % "Zrotation" + "Frames: 0\nFrame Time: 0.033\n", "'Frames: 0': the file holds no motion"),
        ("n.bvh", HIERARCHY % "Zrotation" + "Frames: -3\nFrame Time: 0.033\n", "'Frames: -3'"),
        ("g.csv", "a,b,c\n", "a header and no data rows"),  # was IndexError
        ("h.csv", "# only a comment\n", "no data in the file"),
        ("one.csv", "a,b\n0.1,0.2\n", "1 posture; PCA needs at least 2"),
    ],
    ids=["bvh-channel", "bvh-no-frames", "bvh-negative-frames", "glove-header-only", "glove-empty", "glove-one-row"],
)
def test_posture_files_refused(check, handik_cli, tmp_path, name, text, words):
    path = tmp_path / name
    path.write_text(text)
    options = [] if name.endswith(".bvh") else ["--column-map", "index_mcp_flex=0"]
    inputs = check.Inputs(path)
    check.refused(handik_cli("postures", "info", path, *options), str(path), words)
    inputs.unchanged()


@pytest.fixture(scope="module")
def mat_bytes(tmp_path_factory) -> bytes:
    from scipy.io import savemat

    path = tmp_path_factory.mktemp("mat") / "glove.mat"
    savemat(path, {"glove": np.full((50, 4), 0.1)})
    return path.read_bytes()


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda data: b"", "Mat file appears to be truncated"),  # was MatReadError
        (lambda data: data[: len(data) // 2], "cannot read the .mat file"),  # was "could not read bytes", no file
        (lambda data: data[:128] + os.urandom(200), "cannot read the .mat file"),
    ],
    ids=["empty", "truncated", "corrupt"],
)
def test_damaged_mat_files_refused(check, handik_cli, mat_bytes, tmp_path, make, words):
    path = tmp_path / "glove.mat"
    path.write_bytes(make(mat_bytes))
    check.refused(handik_cli("postures", "info", path, "--column-map", "index_mcp_flex=0"), str(path), words)


@pytest.mark.parametrize("name", ["fifo.txt", "fifo.bvh", "fifo.csv", "fifo.mat"])
def test_fifo_posture_files_refused(check, handik_cli, tmp_path, name):
    os.mkfifo(tmp_path / name)
    options = ["--column-map", "index_mcp_flex=0"] if name.endswith(".mat") else []
    check.refused(handik_cli("postures", "info", tmp_path / name, *options), "a FIFO, not a regular file")


def test_csv_field_over_the_csv_limit(check, handik_cli, tmp_path):
    from handik.hand.layout import POSTURE_NAMES

    path = tmp_path / "p.csv"
    path.write_text(",".join(POSTURE_NAMES) + "\n" + ",".join(["0.1"] * 19 + ["1" * 200_000]) + "\n")
    check.refused(handik_cli("postures", "info", path), f"{path}: line 2: field larger than field limit (131072)")


@settings(max_examples=60, deadline=None)
@given(st.text(alphabet=st.sampled_from(list("HIERARCHYROOTJOINTEndSiteOFFSETCHANNELSMOTIONFrames:Time{}0123.-xyz \n")),
               max_size=300))  # fmt: skip
def test_bvh_reader_on_random_text(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("bvh") / "x.bvh"
    path.write_text("HIERARCHY\n" + text)
    try:
        load_postures(path)
    except ValueError as exc:
        assert str(exc).startswith(f"{path}: ")


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 400), st.binary(min_size=1, max_size=16))
def test_bvh_reader_on_damaged_files(tmp_path_factory, at, junk):
    good = HIERARCHY % "Zrotation" + "Frames: 2\nFrame Time: 0.033\n0 0 0 0 0 0\n0 0 0 10 0 0\n"
    data = bytearray(good.encode())
    data[at % len(data) : at % len(data) + len(junk)] = junk
    path = tmp_path_factory.mktemp("bvh") / "x.bvh"
    path.write_bytes(bytes(data))
    try:
        load_postures(path)
    except ValueError as exc:
        assert str(exc).startswith(f"{path}: ")
