"""Hostile recordings (issue 17): intrinsics, depth and side images, ground truth, .npz stacks.

A bad header (intrinsics, ground truth) refuses the run in one line; a bad frame is skipped and
the run goes on, saying what it skipped.
"""

import json
import os
import struct
import zlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from handik.sensor.recording import read_depth_png
from handik.sensor.sources import write_npz

TRACK = ("--method", "full", "--points", "64", "--no-monitor")  # the quickest settings that track
GOOD = {"width": 80, "height": 60, "fx": 59.5, "fy": 59.5, "cx": 39.5, "cy": 29.5, "depth_unit_m": 0.000125}


def png_declaring(width: int, height: int) -> bytes:
    """A 100-byte 16-bit PNG whose header declares ``width x height`` pixels."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", width, height, 16, 0, 0, 0, 0)
    return (
        b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(b"\0" * 10)) + chunk(b"IEND", b"")
    )


# -- intrinsics.json ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("text", "words"),
    [
        (
            '{"width": 1' + "0" * 400 + ', "height": 60}',
            ["the number 100000000000... is too large"],
        ),  # was OverflowError
        ("[" * 100_000 + "]" * 100_000, ["nested too deeply"]),  # was RecursionError
        (json.dumps({**GOOD, "cx": 1e308}), ["cx = 1e+308 px lies far outside the image"]),  # was tracked
        (json.dumps({**GOOD, "cy": -500}), ["cy = -500 px lies far outside"]),
        (json.dumps({**GOOD, "fx": 1}), ["fx = 1 px is implausible", "expected 8 to 800 px"]),
        (json.dumps({**GOOD, "fy": 1e300}), ["fy = 1e+300 px is implausible"]),
        (json.dumps({**GOOD, "depth_unit_m": 1e10}), ["depth_unit_m = 10000000000.0 is implausible"]),
        (json.dumps({**GOOD, "depth_unit_m": 1e-300}), ["depth_unit_m = 1e-300 is implausible"]),
        (json.dumps({**GOOD, "width": 100_000}), ["width must be a whole number of pixels in 1..4096"]),
        ('{"width": NaN}', ["NaN is not a JSON number"]),
    ],
    ids=["10**400", "nested", "cx", "cy", "fx", "fy", "unit-big", "unit-small", "huge", "nan"],
)
def test_intrinsics_refused_naming_the_value(check, handik_cli, recording, tmp_path, text, words):
    (recording / "intrinsics.json").write_text(text)
    inputs = check.Inputs(recording)
    check.refused(handik_cli("track", recording, "--out", tmp_path / "o.csv", *TRACK), "intrinsics.json", *words)
    inputs.unchanged()


def test_intrinsics_linked_to_dev_zero_is_not_read(check, handik_cli, recording, tmp_path):
    # was: read until memory ran out
    (recording / "intrinsics.json").unlink()
    os.symlink("/dev/zero", recording / "intrinsics.json")
    check.refused(handik_cli("track", recording, "--out", tmp_path / "o.csv"), "a character device, not a regular file")


def test_intrinsics_larger_than_the_cap_is_not_read(check, handik_cli, recording, tmp_path):
    (recording / "intrinsics.json").write_text(json.dumps(GOOD) + " " * (17 * 2**20))
    check.refused(handik_cli("track", recording, "--out", tmp_path / "o.csv"), "larger than 16 MiB")


@pytest.mark.parametrize("name", ["intrinsics.json", "ground_truth.csv"])
def test_fifo_headers_refused_without_blocking(check, handik_cli, recording, tmp_path, name):
    # was: blocked for ever opening the FIFO
    (recording / name).unlink()
    os.mkfifo(recording / name)
    check.refused(
        handik_cli("track", recording, "--out", tmp_path / "o.csv", *TRACK), name, "a FIFO, not a regular file"
    )


def test_fifo_given_as_ground_truth_refused(check, handik_cli, recording, tmp_path):
    os.mkfifo(tmp_path / "gt.csv")
    check.refused(handik_cli("track", recording, "--out", tmp_path / "o.csv", "--ground-truth", tmp_path / "gt.csv"),
            "gt.csv: cannot read pose CSV (a FIFO")  # fmt: skip


# -- frames ------------------------------------------------------------------------------------


def test_decompression_bomb_frame_is_skipped_and_the_run_goes_on(check, handik_cli, recording, tmp_path):
    # was: DecompressionBombError ended the run (no later frames, no summary)
    (recording / "000003.png").write_bytes(png_declaring(30000, 30000))
    inputs = check.Inputs(recording)
    result = handik_cli("track", recording, "--out", tmp_path / "o.csv", "--summary", tmp_path / "s.json", *TRACK)
    assert check.skipped(result) == [f"skipped frame 3: {recording / '000003.png'}: image is 30000x30000, "
                                     "intrinsics say 80x60"]  # fmt: skip
    summary = json.loads((tmp_path / "s.json").read_text())
    assert summary["frames"] == 8 and summary["frames_by_status"]["skipped"] == 1
    assert len((tmp_path / "o.csv").read_text().splitlines()) == 9
    inputs.unchanged()


def test_bomb_without_intrinsics_is_a_clear_error(tmp_path):
    (tmp_path / "bomb.png").write_bytes(png_declaring(30000, 30000))
    with pytest.raises(ValueError, match=r"bomb\.png: cannot read PNG \(it declares 30000x30000 pixels\)"):
        read_depth_png(tmp_path / "bomb.png")


@pytest.mark.parametrize("folder", ["mask", "color"])
def test_fifo_side_image_skips_its_frame(check, handik_cli, recording, tmp_path, folder):
    # was: blocked for ever
    (recording / folder).mkdir()
    os.mkfifo(recording / folder / "000002.png")
    result = handik_cli("track", recording, "--out", tmp_path / "o.csv", *TRACK)
    [line] = check.skipped(result)
    assert line.startswith(f"skipped frame 2: {recording / folder / '000002.png'}: ") and "a FIFO" in line


@pytest.mark.parametrize("folder", ["mask", "color"])
def test_side_image_of_another_size_is_skipped_before_decoding(check, handik_cli, recording, tmp_path, folder):
    (recording / folder).mkdir()
    (recording / folder / "000001.png").write_bytes(png_declaring(30000, 30000))
    [line] = check.skipped(handik_cli("track", recording, "--out", tmp_path / "o.csv", *TRACK))
    assert "is 30000x30000, intrinsics say 80x60" in line


def test_8_bit_depth_refused_naming_the_file(check, handik_cli, recording, tmp_path):
    # was: read as depth counts without a word
    for path in sorted(recording.glob("*.png")):
        Image.fromarray((read_depth_png(path) // 256).astype(np.uint8)).save(path)
    check.refused(handik_cli("track", recording, "--out", tmp_path / "o.csv", *TRACK),
            f"{recording / '000000.png'}: 8 bits per sample; depth frames must be 16-bit counts")  # fmt: skip


def test_8_bit_frame_among_16_bit_ones_is_skipped(check, handik_cli, recording, tmp_path):
    Image.fromarray(np.zeros((60, 80), np.uint8)).save(recording / "000005.png")
    [line] = check.skipped(handik_cli("track", recording, "--out", tmp_path / "o.csv", *TRACK))
    path = recording / "000005.png"
    assert line == f"skipped frame 5: {path}: not a 16-bit greyscale image (mode L); depth frames must be 16-bit counts"


def test_summary_of_a_run_without_timings_is_valid_json(check, handik_cli, recording, tmp_path):
    # was: "fps": NaN (not JSON) when no frame was tracked
    for path in sorted(recording.glob("*.png"))[1:]:
        path.write_bytes(path.read_bytes()[:60])  # a readable header, a truncated image
    (recording / "000000.png").write_bytes((recording / "000001.png").read_bytes())
    result = handik_cli("track", recording, "--out", tmp_path / "o.csv", "--summary", tmp_path / "s.json", *TRACK)
    assert len(check.skipped(result)) == 8
    text = (tmp_path / "s.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text)["fps"] is None


# -- ground truth ------------------------------------------------------------------------------


def _edit_ground_truth(recording, line: int, column: int, value: str) -> None:
    lines = (recording / "ground_truth.csv").read_text().splitlines()
    fields = lines[line - 1].split(",")
    fields[column] = value
    lines[line - 1] = ",".join(fields)
    (recording / "ground_truth.csv").write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize(
    ("line", "column", "value", "words"),
    [
        (2, 0, "1e30", ["line 2, column frame: 1e+30 is not a frame number"]),  # was a RuntimeWarning, garbage
        (3, 10, "1e300", ["line 3, column thumb_ip_flex: 1e+300 is more than pi"]),  # was a 300-digit error
        (4, 1, "5000", ["line 4, column tx: 5000 is more than 100 m from the camera"]),
        (5, 6, "40", ["line 5, column rz: 40 is more than 2 pi"]),
        (3, 2, "x" * 200_000, ["line 3: field larger than field limit (131072)"]),  # was _csv.Error
    ],
    ids=["frame", "angle", "position", "rotation", "field"],
)
def test_ground_truth_range_checked(check, handik_cli, recording, tmp_path, line, column, value, words):
    _edit_ground_truth(recording, line, column, value)
    inputs = check.Inputs(recording)
    check.refused(handik_cli("track", recording, "--out", tmp_path / "o.csv", *TRACK), "ground_truth.csv", *words)
    inputs.unchanged()


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 9), st.integers(0, 26), st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8))
def test_ground_truth_cell_fuzzed(small_recording, tmp_path_factory, line, column, value):
    """Any value in any cell: read (a plausible pose) or refused naming the file and line."""
    from handik.io.pose_csv import read_theta_csv

    path = tmp_path_factory.mktemp("gt") / "ground_truth.csv"
    lines = (small_recording / "ground_truth.csv").read_text().splitlines()
    fields = lines[line - 1].split(",")
    fields[column] = str(value).replace(",", ";").replace("\n", " ").replace("\r", " ").replace('"', "'")
    lines[line - 1] = ",".join(fields)
    path.write_text("\n".join(lines) + "\n")
    try:
        frames, theta = read_theta_csv(path)
    except ValueError as exc:
        assert str(exc).startswith(f"{path}: ")
    else:
        assert np.all(np.isfinite(theta)) and np.all(np.abs(theta[:, 6:]) <= np.pi) and frames.dtype == np.int64


# -- .npz stacks -------------------------------------------------------------------------------


@pytest.fixture
def depth_stack(small_recording):
    return np.stack([read_depth_png(p) for p in sorted(small_recording.glob("*.png"))])


@pytest.mark.parametrize(
    ("keys", "words"),
    [
        ({"width": np.inf}, ["width must be a finite number, got inf"]),  # was OverflowError
        ({"width": 1e300}, ["width must be a whole number of pixels in 1..4096, got 1e+300"]),  # was a 300-digit size
        ({"cx": 1e308}, ["cx = 1e+308 px lies far outside"]),
        ({"intrinsics": np.array("[" * 100_000)}, ["cannot read 'intrinsics' as JSON (nested too deeply)"]),
        ({"ground_truth": np.full((8, 26), 1e300)}, ["ground truth row 0, tx: 1e+300 is more than 100 m"]),
    ],
    ids=["width-inf", "width-huge", "cx", "nested-json", "ground-truth"],
)
def test_npz_headers_refused(check, handik_cli, depth_stack, tmp_path, keys, words):
    arrays = {"depth": depth_stack, "fx": 59.5, "fy": 59.5, "cx": 39.5, "cy": 29.5, "depth_unit_m": 0.000125, **keys}
    np.savez(tmp_path / "s.npz", **arrays)
    inputs = check.Inputs(tmp_path / "s.npz")
    check.refused(handik_cli("track", tmp_path / "s.npz", "--out", tmp_path / "o.csv", *TRACK), "s.npz", *words)
    inputs.unchanged()


def test_npz_written_by_the_package_still_tracks(check, handik_cli, depth_stack, small_recording, tmp_path):
    from handik.sensor.recording import Recording

    rec = Recording(small_recording)
    write_npz(tmp_path / "s.npz", depth_stack, rec.camera, rec.ground_truth)
    result = handik_cli("track", tmp_path / "s.npz", "--out", tmp_path / "o.csv", *TRACK)
    assert check.skipped(result) == []


def test_fifo_npz_refused_without_blocking(check, handik_cli, tmp_path):
    os.mkfifo(tmp_path / "s.npz")
    check.refused(handik_cli("track", tmp_path / "s.npz", "--out", tmp_path / "o.csv"), "a FIFO, not a regular file")
