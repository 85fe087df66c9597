"""The output policy (handik.outputs) and the atomic summary writer, on their own."""

import fcntl
import os
import stat

import pytest

from handik.files import write_json_atomic
from handik.outputs import OutputError, claim, output_file, output_folder, replaced_folder, staged_folder


@pytest.fixture
def recording(tmp_path):
    """A folder standing in for an input recording: two frames and intrinsics."""
    folder = tmp_path / "rec"
    folder.mkdir()
    for name in ("0.png", "1.png", "intrinsics.json"):
        (folder / name).write_bytes(name.encode())
    return folder


def refused(outputs, inputs=(), match=None):
    with pytest.raises(OutputError, match=match) as info:
        claim(outputs, inputs)
    assert "\n" not in str(info.value)
    return str(info.value)


def test_outputs_over_or_into_an_input_are_refused(tmp_path, recording):
    inputs = [recording, tmp_path / "gt.csv", "realsense://"]  # a spec that is no path is no input
    (tmp_path / "gt.csv").write_text("frame\n")
    refused([output_file("--out", recording / "0.png")], inputs, "rec/0.png \\(--out\\) is inside the input folder")
    refused([output_file("--out", recording / "new.csv")], inputs, "inside the input folder")
    refused([output_file("--summary", tmp_path / "gt.csv")], inputs, "gt.csv \\(--summary\\) is an input of this run")
    os.link(recording / "1.png", tmp_path / "hard.csv")
    refused([output_file("--out", tmp_path / "hard.csv")], inputs, "is the same file as .*rec/1.png")
    (tmp_path / "soft.csv").symlink_to(recording / "1.png")
    refused([output_file("--out", tmp_path / "soft.csv")], inputs, "inside the input folder")
    refused([output_folder("--out", recording / "overlays")], inputs, "inside the input folder")
    refused([replaced_folder("--out", tmp_path, overwrite=True)], inputs, "holds .*, an input of this run")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["gt.csv", "hard.csv", "rec", "soft.csv"]  # nothing made


def test_non_regular_files_and_shared_paths_are_refused(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    refused([output_file("--summary", tmp_path / "fifo")], match="fifo \\(--summary\\) is a FIFO")
    refused([output_file("--out", "/dev/null")], match="/dev/null \\(--out\\) is a device")
    refused([output_file("--out", tmp_path)], match="is a folder")
    refused([output_file("--out", tmp_path / "nowhere" / "r.csv")], match="no such folder to write it in")
    refused([output_folder("--out", tmp_path / "fifo")], match="is not a folder")
    overlays = [
        output_folder("--out", tmp_path / "ov", ["a.png"]),
        output_file("--keypoints", tmp_path / "ov" / "a.png"),
    ]
    refused(overlays, match="--out and --keypoints would both write it")
    x = tmp_path / "x.csv"
    refused([output_file("--out", x), output_file("--keypoints", x)], match="--out and --keypoints would both write it")
    (tmp_path / "y.csv").write_text("")
    os.link(tmp_path / "y.csv", tmp_path / "z.csv")
    refused([output_file("--out", tmp_path / "y.csv"), output_file("--summary", tmp_path / "z.csv")], match="both")
    assert not x.exists()


def test_a_claim_creates_locks_and_cleans_up(tmp_path):
    out, summary, folder = tmp_path / "r.csv", tmp_path / "s.json", tmp_path / "ov"
    old_umask = os.umask(0o027)
    try:
        held = claim([output_file("--out", out), output_file("--summary", summary), output_folder("--x", folder)])
    finally:
        os.umask(old_umask)
    assert stat.S_IMODE(out.stat().st_mode) == 0o640  # 0666 less the umask, as open() gives
    with open(out, "rb") as f, pytest.raises(BlockingIOError):
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)  # held by the claim
    refused([output_file("--out", out)], match="r.csv \\(--out\\): another process is writing it")
    refused([output_folder("--out", folder)], match="another process is writing it")
    out.write_text("frame\n")  # written; the summary and the folder never were
    held.release()
    assert out.read_text() == "frame\n" and not summary.exists() and not folder.exists()
    with claim([output_file("--out", out)]):  # free again; an existing file is kept as it is
        assert out.read_text() == "frame\n"


def test_a_replaced_folder_needs_overwrite_and_never_mixes_frames(tmp_path):
    out = tmp_path / "rec"
    out.mkdir()
    for i in range(3):
        (out / f"{i}.png").write_text("old")
    refused([replaced_folder("--out", out)], match="rec \\(--out\\) exists and is not empty; --overwrite replaces it")
    with claim([replaced_folder("--out", out, overwrite=True)]), staged_folder(out) as staging:
        assert staging.parent == tmp_path and staging.name.startswith(".rec.partial-")
        (staging / "0.png").write_text("new")
    assert [(p.name, p.read_text()) for p in out.iterdir()] == [("0.png", "new")]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec"]  # neither the staging nor the old folder left
    with pytest.raises(RuntimeError), staged_folder(out) as staging:
        (staging / "0.png").write_text("half")
        raise RuntimeError("the run failed")
    assert [(p.name, p.read_text()) for p in out.iterdir()] == [("0.png", "new")]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec"]


def test_the_summary_replaces_only_regular_files_and_keeps_modes(tmp_path):
    path = tmp_path / "s.json"
    old_umask = os.umask(0o022)
    try:
        write_json_atomic(path, {"a": 1})
    finally:
        os.umask(old_umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644 and path.read_text() == '{\n  "a": 1\n}\n'
    path.chmod(0o600)
    write_json_atomic(path, {"a": 2})
    assert stat.S_IMODE(path.stat().st_mode) == 0o600 and '"a": 2' in path.read_text()
    (tmp_path / "link.json").symlink_to(path)
    write_json_atomic(tmp_path / "link.json", {"a": 3})
    assert (tmp_path / "link.json").is_symlink() and '"a": 3' in path.read_text()
    os.mkfifo(tmp_path / "fifo")
    with pytest.raises(ValueError, match="fifo: not a regular file"):
        write_json_atomic(tmp_path / "fifo", {})
    assert stat.S_ISFIFO((tmp_path / "fifo").stat().st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fifo", "link.json", "s.json"]  # no temporary files
