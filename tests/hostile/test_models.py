"""Hostile hand models and synergy models (issue 17): every field validated, one message naming it."""

import json
import os
import zipfile

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from handik.hand.model import HandModel
from handik.synergy.pca import SynergyModel

TRACK = ("--method", "full", "--points", "64", "--no-monitor")


def _with(model_dict: dict, edit) -> dict:
    data = json.loads(json.dumps(model_dict))
    edit(data)
    return data


def test_no_segments_is_refused_not_a_segfault(check, recording, tmp_path, model):
    # was: passed validation, then the compiled kernel segfaulted (exit 139); a fresh process
    path = tmp_path / "m.json"
    path.write_text(json.dumps(_with(model.to_dict(), lambda d: d.__setitem__("segments", []))))
    inputs = check.Inputs(recording, path)
    result = check.process("track", recording, "--out", tmp_path / "o.csv", *TRACK, "--hand-model", path)
    check.refused(result, f"{path}: segments: the fingertip capsules", "missing thumb_dp, index_dp")
    assert not (tmp_path / "o.csv").exists()
    inputs.unchanged()


def _segment(name):
    return lambda d: next(s for s in d["segments"] if s["name"] == name)


EDITS = {
    "radius 1e6": (lambda d: _segment("index_pp")(d).__setitem__("radius", 1e6), "index_pp has radius 1e+06 m"),
    "radius 0": (lambda d: _segment("forearm")(d).__setitem__("radius", 0.0), "forearm has radius 0 m"),
    "length 0": (lambda d: _segment("ring_mp")(d).__setitem__("end", [0.0, 0.0, 0.0]), "ring_mp is 0 m long"),
    "end 5 m": (lambda d: _segment("ring_mp")(d).__setitem__("end", [5.0, 0.0, 0.0]), "ring_mp's end is [5.0"),
    "offset 2 m": (lambda d: d["joints"][4].__setitem__("offset", [2.0, 0, 0]), "offsets: index_mcp is [2.0"),
    "offset text": (lambda d: d["joints"][4].__setitem__("offset", "abc"), "every 'offset' must be three numbers"),
    "limits swapped": (
        lambda d: d["limits_rad"].__setitem__("index_mcp_flex", [1.0, -1.0]),
        "limits_rad: index_mcp_flex is [1, -1]",
    ),
    "limit 10 rad": (lambda d: d["limits_rad"].__setitem__("index_mcp_flex", [0.0, 10.0]), "within [-pi, pi]"),
    "scale 1e300": (lambda d: d.__setitem__("scale", 1e300), "scale must be a number from 0.5 to 2"),
    "tip on the wrong joint": (
        lambda d: _segment("index_dp")(d).__setitem__("joint", "index_pip"),
        "index_dp must be attached to index_dip, not index_pip",
    ),
    "radius inf": (lambda d: _segment("index_pp")(d).__setitem__("radius", float("inf")), "Infinity is not a JSON"),
    "offset nan": (lambda d: d["joints"][1].__setitem__("offset", [float("nan")] * 3), "NaN is not a JSON number"),
}


@pytest.mark.parametrize("case", sorted(EDITS))
def test_hand_model_field_refused_naming_it(check, handik_cli, recording, tmp_path, model, case):
    # radius 1e6 / inf and a NaN offset were tracked as "ok" (OFFSET nan nan nan in the BVH)
    edit, words = EDITS[case]
    path = tmp_path / "m.json"
    path.write_text(json.dumps(_with(model.to_dict(), edit)))
    result = handik_cli("track", recording, "--out", tmp_path / "o.csv", *TRACK, "--hand-model", path,
                        "--bvh", tmp_path / "o.bvh")  # fmt: skip
    check.refused(result, str(path), words)
    assert not (tmp_path / "o.bvh").exists()


def test_library_model_with_nan_offset_refused(model):
    fields = model._fields()
    offsets = np.array(model.offsets)
    offsets[4] = np.nan
    with pytest.raises(ValueError, match=r"offsets: index_mcp is \[nan, nan, nan\] m; coordinates must be finite"):
        HandModel(**{**fields, "offsets": offsets})
    radii = np.array(model.segment_radii)
    radii[0] = np.inf
    with pytest.raises(ValueError, match="palm_index has radius inf m"):
        HandModel(**{**fields, "segment_radii": radii})


@settings(max_examples=60, deadline=None)
@given(
    st.sampled_from(["offset", "start", "end", "radius", "limit", "scale"]),
    st.integers(0, 20),
    st.floats(allow_nan=False, allow_infinity=False, width=64) | st.integers(-(10**30), 10**30),
)
def test_hand_model_fuzzed(model, tmp_path_factory, field, index, value):
    """Any number in any field: a model whose every size is plausible, or one ValueError naming the file."""
    data = model.to_dict()
    if field == "offset":
        data["joints"][index % 16]["offset"][index % 3] = value
    elif field in ("start", "end"):
        data["segments"][index][field][index % 3] = value
    elif field == "radius":
        data["segments"][index]["radius"] = value
    elif field == "limit":
        data["limits_rad"][list(data["limits_rad"])[index % 20]][index % 2] = value
    else:
        data["scale"] = value
    path = tmp_path_factory.mktemp("model") / "m.json"
    path.write_text(json.dumps(data))
    try:
        loaded = HandModel.load_json(path)
    except ValueError as exc:
        assert str(exc).startswith(f"{path}: ") and "\n" not in str(exc)
    else:
        a = loaded.arrays
        assert np.all(np.abs(a.offsets) <= 0.6) and np.all((a.segment_radii > 0) & (a.segment_radii <= 0.1))
        assert np.all(loaded.lower[6:] <= loaded.upper[6:])


# -- synergy models ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def synergy_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("synergy") / "model.npz"
    SynergyModel.default().save(path)
    return path


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda data: data[: len(data) // 2], "cannot load synergy model"),  # was zipfile.BadZipFile
        (lambda data: os.urandom(500).replace(b"\x80", b"\x00"), "not a synergy model"),  # was "refusing pickled"
        (lambda data: b"", "not a synergy model"),
        (lambda data: data[:30], "cannot load synergy model"),
    ],
    ids=["truncated", "random", "empty", "header-only"],
)
def test_synergy_model_load_damaged(synergy_file, tmp_path, make, message):
    path = tmp_path / "bad.npz"
    path.write_bytes(make(synergy_file.read_bytes()))
    with pytest.raises(ValueError, match=rf"^{path}: {message}"):
        SynergyModel.load(path)


def test_synergy_model_load_fifo(tmp_path):
    os.mkfifo(tmp_path / "fifo.npz")
    with pytest.raises(ValueError, match=r"fifo\.npz: cannot read synergy model \(a FIFO"):
        SynergyModel.load(tmp_path / "fifo.npz")


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.binary(min_size=1, max_size=64))
@example(6758, b"\x00@")  # (a central directory claiming zip version 6.4: NotImplementedError escaped)
def test_synergy_model_load_fuzzed(synergy_file, tmp_path_factory, at, junk):
    """Bytes overwritten anywhere in the archive: loaded, or one ValueError naming the file."""
    data = bytearray(synergy_file.read_bytes())
    at %= len(data)
    data[at : at + len(junk)] = junk
    path = tmp_path_factory.mktemp("fuzz") / "m.npz"
    path.write_bytes(bytes(data))
    try:
        SynergyModel.load(path)
    except ValueError as exc:
        assert str(exc).startswith(f"{path}: ")
    except zipfile.BadZipFile:  # pragma: no cover - the bug this guards against
        pytest.fail("BadZipFile escaped")
