from pathlib import Path

import numpy as np
import pytest
from scipy.io import savemat
from scipy.spatial.transform import Rotation

from handik.hand.collision import self_penetration
from handik.hand.kinematics import forward_kinematics
from handik.hand.layout import FINGERS, POSTURE_NAMES
from handik.hand.model import HandModel
from handik.io.pose_csv import write_pose_csv
from handik.synergy.bvh import read_bvh
from handik.synergy.corpus import default_postures
from handik.synergy.postures import (
    load_postures,
    read_csv,
    read_glove,
    read_text26,
    resolve_format,
)

FINGERFIST = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "postures" / "fingerfist.txt"
ABD = [i for i, name in enumerate(POSTURE_NAMES) if name.endswith("_abd")]
FLEX = [i for i, name in enumerate(POSTURE_NAMES) if not name.endswith("_abd")]


def _column(name):
    return POSTURE_NAMES.index(name)


# -- text26 -------------------------------------------------------------------------------------


def _write_text26(path, rows):
    path.write_text("\n".join(" ".join(repr(float(v)) for v in row) for row in rows) + "\n")


def test_text26_flips_flexion_keeps_abduction_and_pose(tmp_path, rng):
    file = np.hstack([rng.normal(size=(4, 6)) * 5, rng.uniform(-1.0, 1.0, (4, 20))])
    path = tmp_path / "p.txt"
    _write_text26(path, file)
    data = read_text26(path)
    np.testing.assert_array_equal(data.postures[:, FLEX], -file[:, 6:][:, FLEX])
    np.testing.assert_array_equal(data.postures[:, ABD], file[:, 6:][:, ABD])
    np.testing.assert_array_equal(data.pose, file[:, :6])
    assert data.format == "text26" and data.notes == ("flexion sign -1, abduction sign +1",)
    flipped = read_text26(path, abduction_sign=-1.0)
    np.testing.assert_array_equal(flipped.postures[:, ABD], -file[:, 6:][:, ABD])
    assert load_postures(path).postures.tolist() == data.postures.tolist()  # .txt -> text26


def test_text26_reports_values_outside_the_limits_and_clips_only_when_asked(tmp_path, model):
    rows = np.zeros((3, 26))
    rows[1, 6 + _column("ring_pip_flex")] = -2.15  # 123 degrees of flexion, beyond the 110 degree limit
    rows[2, 6 + _column("index_mcp_abd")] = 0.6
    path = tmp_path / "p.txt"
    _write_text26(path, rows)
    data = read_text26(path)
    assert data.n_outside == 2 and data.outside_limits[_column("ring_pip_flex")] == 1 and not data.clipped
    assert data.postures[1, _column("ring_pip_flex")] == 2.15
    clipped = read_text26(path, clip=True)
    assert clipped.clipped and clipped.n_outside == 2
    assert clipped.postures[1, _column("ring_pip_flex")] == model.upper[6 + _column("ring_pip_flex")]
    assert clipped.postures[2, _column("index_mcp_abd")] == model.upper[6 + _column("index_mcp_abd")]


def test_text26_errors_name_the_file_row_and_column(tmp_path):
    path = tmp_path / "bad.txt"
    path.write_text("# a comment\n" + " ".join(["0"] * 26) + "\n" + " ".join(["0"] * 25) + "\n")
    with pytest.raises(ValueError, match=r"bad\.txt: row 3 has 25 columns, expected 26"):
        read_text26(path)
    path.write_text(" ".join(["0"] * 26) + "\n" + " ".join(["0"] * 10 + ["nan"] + ["0"] * 15) + "\n")
    with pytest.raises(ValueError, match=r"bad\.txt: row 2, column 11 \(index_mcp_abd\): nan is not a number"):
        read_text26(path)
    path.write_text(" ".join(["0"] * 9 + ["x1"] + ["0"] * 16) + "\n")
    with pytest.raises(ValueError, match=r"bad\.txt: row 1, column 10 \(thumb_ip_flex\): 'x1' is not a number"):
        read_text26(path)
    path.write_text(" ".join(["0"] * 12 + ["-75.0"] + ["0"] * 13) + "\n")
    with pytest.raises(
        ValueError, match=r"row 1, column 13 \(index_pip_flex\): 75 is more than pi; .*look like degrees"
    ):
        read_text26(path)
    np.testing.assert_allclose(read_text26(path, units="deg").postures[0, _column("index_pip_flex")], np.radians(75))
    path.write_text("\n# nothing\n")
    with pytest.raises(ValueError, match=r"bad\.txt: no postures"):
        read_text26(path)


@pytest.mark.skipif(not FINGERFIST.exists(), reason="../shared/data is not present")
def test_fingerfist_reads_with_its_documented_properties():
    data = load_postures(FINGERFIST)
    assert data.postures.shape == (6000, 20) and data.pose.shape == (6000, 6)
    np.testing.assert_allclose(data.postures[:, _column("ring_pip_flex")].max(), 2.146, rtol=0, atol=5e-4)
    assert data.n_outside == 22275  # of 120000 values, beyond the conservative default limits
    assert data.outside_limits[_column("thumb_mcp_flex")] == 4058


@pytest.mark.skipif(not FINGERFIST.exists(), reason="../shared/data is not present")
def test_fingerfist_abduction_sign_matches_the_model(model):
    """Evidence for abduction_sign=+1: in the flat-hand frames the fingers fan apart as read,
    and the capsules do not interpenetrate; flipped, the ring finger crosses the middle one."""
    data = load_postures(FINGERFIST)
    flexion = data.postures[:, [_column(f"{f}_{j}_flex") for f in FINGERS[1:] for j in ("mcp", "pip")]]
    flat = data.postures[flexion.max(axis=1) < 0.25]
    assert len(flat) == 2504
    fan = flat[:, _column("middle_mcp_abd")] - flat[:, _column("ring_mcp_abd")]
    assert np.all(fan > 0)
    theta = np.zeros((len(flat), 26))
    theta[:, 6:] = flat
    as_read = np.mean(self_penetration(model, theta) > 1e-3)
    theta[:, 6 + np.array(ABD)] *= -1.0
    flipped = np.mean(self_penetration(model, theta) > 1e-3)
    assert as_read == 0.0 and flipped > 0.15


# -- the project's CSV --------------------------------------------------------------------------


def test_csv_round_trip_is_exact(tmp_path, rng):
    postures = rng.uniform(-1.0, 1.0, (5, 20))
    pose = rng.normal(size=(5, 6))
    first = tmp_path / "a.csv"
    write_pose_csv(first, np.hstack([pose, postures]), frames=np.array([3, 4, 5, 9, 10]))
    data = read_csv(first)
    np.testing.assert_array_equal(data.postures, postures)
    np.testing.assert_array_equal(data.pose, pose)
    assert data.frames.tolist() == [3, 4, 5, 9, 10]
    second = tmp_path / "b.csv"
    write_pose_csv(second, data.theta(), data.frames)
    assert second.read_bytes() == first.read_bytes()
    assert first.read_text().splitlines()[0].startswith("frame,tx,ty,tz,rx,ry,rz,thumb_cmc_abd,")


def test_csv_with_only_posture_columns_and_extra_columns(tmp_path):
    path = tmp_path / "p.csv"
    values = np.arange(20) * 0.01
    path.write_text("status," + ",".join(reversed(POSTURE_NAMES)) + "\nok," + ",".join(map(str, values[::-1])) + "\n")
    data = load_postures(path)
    np.testing.assert_array_equal(data.postures[0], values)
    assert data.pose is None and data.frames is None
    np.testing.assert_array_equal(data.theta()[0], np.concatenate([np.zeros(6), values]))


def test_csv_errors(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("frame," + ",".join(POSTURE_NAMES[:-1]) + "\n")
    with pytest.raises(ValueError, match=r"bad\.csv: missing columns pinky_dip_flex"):
        read_csv(path)
    header = "frame," + ",".join(POSTURE_NAMES)
    path.write_text(header + "\n0," + ",".join(["0"] * 20) + "\n1," + ",".join(["0"] * 19) + "\n")
    with pytest.raises(ValueError, match=r"bad\.csv: line 3 has 20 fields, the header has 21"):
        read_csv(path)
    path.write_text(header + "\n0," + ",".join(["0"] * 5 + ["oops"] + ["0"] * 14) + "\n")
    with pytest.raises(ValueError, match=r"line 2, column index_mcp_flex: not a number"):
        read_csv(path)
    path.write_text(header + "\n0," + ",".join(["0"] * 5 + ["4.0"] + ["0"] * 14) + "\n")
    with pytest.raises(ValueError, match=r"row 2, column index_mcp_flex: 4 is more than pi"):
        read_csv(path)
    with pytest.raises(ValueError, match=r"theta must have shape \(n, 26\)"):
        write_pose_csv(path, np.zeros((3, 20)))


# -- BVH ----------------------------------------------------------------------------------------


def _write_bvh(path, model, postures, root_rotvecs=None, prefix="", split_middle=False, little=False):
    """BVH of ``model`` in ``postures (n, 20)``: world-aligned joints at rest (the flat hand),
    each joint's ZXY Euler channels its rotation relative to its parent; optionally the middle
    MCP as two joints ``_AA`` (Zrotation) and ``_FE`` (Yrotation)."""
    n = len(postures)
    theta = np.zeros((n, 26))
    theta[:, 6:] = postures
    F0 = forward_kinematics(model, np.zeros(26))
    G = forward_kinematics(model, theta)[..., :3, :3] @ np.swapaxes(F0[:, :3, :3], -1, -2)
    root = np.zeros((n, 3)) if root_rotvecs is None else root_rotvecs
    lines = ["HIERARCHY", "ROOT Hand", "{", "OFFSET 0 0 0", "CHANNELS 6 Xposition Yposition Zposition "
             "Zrotation Xrotation Yrotation"]  # fmt: skip
    columns = [np.zeros((n, 3)), Rotation.from_rotvec(root).as_euler("ZXY", degrees=True)]
    a = model.arrays
    for f, finger in enumerate(FINGERS):
        for k, joint in enumerate(("cmc", "mcp", "ip") if finger == "thumb" else ("mcp", "pip", "dip")):
            j, parent = 1 + 3 * f + k, 0 if k == 0 else 3 * f + k
            L = np.swapaxes(G[:, parent], -1, -2) @ G[:, j]
            name = f"{prefix}{'LITTLE' if little and finger == 'pinky' else finger.upper()}_{joint.upper()}"
            offset = " ".join(repr(float(v)) for v in F0[j, :3, 3] - F0[parent, :3, 3])
            if split_middle and (finger, k) == ("middle", 0):
                # L = Rz(abd) Ry(flex) here: L e_y = Rz(abd) e_y, and L's last row is Ry(flex)'s
                abd = np.arctan2(-L[:, 0, 1], L[:, 1, 1])
                flex = np.arctan2(-L[:, 2, 0], L[:, 2, 2])
                lines += [f"JOINT {name}_AA", "{", f"OFFSET {offset}", "CHANNELS 1 Zrotation"]
                lines += [f"JOINT {name}_FE", "{", "OFFSET 0 0 0", "CHANNELS 1 Yrotation"]
                columns += [np.degrees(abd)[:, None], np.degrees(flex)[:, None]]
            else:
                lines += [f"JOINT {name}", "{", f"OFFSET {offset}", "CHANNELS 3 Zrotation Xrotation Yrotation"]
                columns.append(Rotation.from_matrix(L).as_euler("ZXY", degrees=True))
        segment = list(a.segment_joints).index(j)
        tip = F0[j, :3, :3] @ a.segment_ends[segment]
        lines += ["End Site", "{", "OFFSET " + " ".join(repr(float(v)) for v in tip), "}"]
        lines += ["}"] * (4 if split_middle and finger == "middle" else 3)
    lines += ["}", "MOTION", f"Frames: {n}", "Frame Time: 0.04"]
    lines += [" ".join(repr(float(v)) for v in row) for row in np.hstack(columns)]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def known_postures():
    model = HandModel.default()
    rng = np.random.default_rng(3)
    return np.vstack([default_postures()[::150], rng.uniform(model.lower[6:], model.upper[6:], (20, 20))])


def test_bvh_written_from_known_angles_reads_back(tmp_path, model, known_postures):
    path = tmp_path / "hand.bvh"
    root = np.random.default_rng(4).normal(size=(len(known_postures), 3))  # the whole hand turning
    _write_bvh(path, model, known_postures, root_rotvecs=root)
    data = load_postures(path)
    assert data.format == "bvh" and data.notes == ()
    np.testing.assert_allclose(data.postures, known_postures, rtol=0, atol=1e-6)
    assert data.frames.tolist() == list(range(len(known_postures)))
    # the first frame as the rest pose, when it is the flat hand
    _write_bvh(path, model, np.vstack([np.zeros(20), known_postures[:5]]))
    np.testing.assert_allclose(read_bvh(path, rest_frame=0).postures[1:], known_postures[:5], rtol=0, atol=1e-6)


def test_bvh_names_split_joints_and_left_hands(tmp_path, known_postures):
    path = tmp_path / "hand.bvh"
    _write_bvh(path, HandModel.default(), known_postures, prefix="R_", split_middle=True, little=True)
    np.testing.assert_allclose(read_bvh(path).postures, known_postures, rtol=0, atol=1e-6)
    _write_bvh(path, HandModel.default("left"), known_postures)
    np.testing.assert_allclose(read_bvh(path, handedness="left").postures, known_postures, rtol=0, atol=1e-6)


def test_bvh_channel_convention_literal(tmp_path, model):
    """Zrotation about the dorsal axis is abduction towards the thumb; Yrotation about the radial
    axis is flexion (the middle finger's MCP frame is the hand frame)."""
    path = tmp_path / "hand.bvh"
    _write_bvh(path, model, np.zeros((1, 20)), split_middle=True)
    text = path.read_text().splitlines()
    values = np.array(text[-1].split(), dtype=float)
    hierarchy = "\n".join(text[: text.index("MOTION")])
    first = sum(int(line.split()[1]) for line in hierarchy.split("MIDDLE_MCP_AA")[0].splitlines() if "CHANNELS" in line)
    values[first], values[first + 1] = 12.0, 40.0  # MIDDLE_MCP_AA Zrotation, MIDDLE_MCP_FE Yrotation (degrees)
    path.write_text("\n".join(text[:-1] + [" ".join(map(repr, values.tolist()))]) + "\n")
    posture = read_bvh(path).postures[0]
    np.testing.assert_allclose(posture[[_column("middle_mcp_abd"), _column("middle_mcp_flex")]], np.radians([12, 40]))
    assert np.count_nonzero(np.abs(posture) > 1e-12) == 2


def test_bvh_errors(tmp_path, model):
    path = tmp_path / "bad.bvh"
    path.write_text("not a bvh\n")
    with pytest.raises(ValueError, match=r"bad\.bvh: not a BVH file"):
        read_bvh(path)
    _write_bvh(path, model, np.zeros((2, 20)))
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:-1] + [" ".join(lines[-1].split()[:-1])]) + "\n")
    with pytest.raises(ValueError, match=r"bad\.bvh: frame 2 \(line \d+\) has 50 values, expected 51 channels"):
        read_bvh(path)
    path.write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(ValueError, match=r"'Frames: 2' but 1 frames follow"):
        read_bvh(path)
    names = "\n".join(lines).replace("INDEX_", "A_").replace("MIDDLE_", "B_").replace("RING_", "C_")
    path.write_text(names.replace("PINKY_", "D_") + "\n")
    with pytest.raises(ValueError, match="at least three digits to find the palm, found 1"):
        read_bvh(path)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match="maps to 'thumb_pip', not a joint of the model"):
        read_bvh(path, joint_map={"THUMB_MCP": "thumb_pip"})
    with pytest.raises(ValueError, match="rest_frame 5 is outside the 2 frames"):
        read_bvh(path, rest_frame=5)


# -- data gloves --------------------------------------------------------------------------------


def test_glove_mat_and_csv_with_a_column_map(tmp_path, rng):
    raw = rng.uniform(0.0, 255.0, (6, 4))
    column_map = {"index_mcp_flex": 2, "index_pip_flex": (0, 0.01), "thumb_cmc_abd": (3, -0.002, 0.1)}
    expected = np.zeros((6, 20))
    expected[:, _column("index_mcp_flex")] = raw[:, 2]
    expected[:, _column("index_pip_flex")] = 0.01 * raw[:, 0]
    expected[:, _column("thumb_cmc_abd")] = -0.002 * raw[:, 3] + 0.1
    mat = tmp_path / "glove.mat"
    savemat(mat, {"sensors": raw})
    data = load_postures(mat, column_map=column_map, units="deg")
    np.testing.assert_allclose(data.postures, np.radians(expected), rtol=1e-15, atol=0)
    assert data.format == "glove" and data.notes[0].startswith("not in the column map, set to zero: thumb_cmc_flex")
    csv = tmp_path / "glove.csv"
    csv.write_text("a,b,c,d\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in raw) + "\n")
    named = {"index_mcp_flex": "c", "index_pip_flex": ("a", 0.01), "thumb_cmc_abd": ("d", -0.002, 0.1)}
    np.testing.assert_array_equal(load_postures(csv, column_map=named, units="deg").postures, data.postures)


def test_glove_errors(tmp_path):
    mat = tmp_path / "glove.mat"
    savemat(mat, {"a": np.zeros((3, 2)), "b": np.ones((3, 2))})
    with pytest.raises(ValueError, match=r"glove\.mat: name the glove matrix \(variable=\.\.\.\) among \['a', 'b'\]"):
        read_glove(mat, {"index_mcp_flex": 0})
    with pytest.raises(ValueError, match="column map names 'index_flex', which is not one of"):
        read_glove(mat, {"index_flex": 0}, variable="a")
    with pytest.raises(ValueError, match="uses column 2 for index_mcp_flex, the file has 2"):
        read_glove(mat, {"index_mcp_flex": 2}, variable="a")
    savemat(mat, {"a": np.array([[0.0, 1.0], [np.nan, 2.0]])})
    with pytest.raises(ValueError, match=r"row 2, column 0 \(mapped to index_mcp_flex\): nan is not a number"):
        read_glove(mat, {"index_mcp_flex": 0})
    savemat(mat, {"a": np.array([[0.0, 60.0]])})
    with pytest.raises(ValueError, match="column index_pip_flex: 60 is more than pi"):
        read_glove(mat, {"index_pip_flex": 1})
    text = tmp_path / "glove.txt"
    text.write_text("1 2 3\n4 5\n")
    with pytest.raises(ValueError, match=r"glove\.txt: row 2 has 2 columns, expected 3"):
        read_glove(text, {"index_mcp_flex": 0})


def test_resolve_format_and_the_default_corpus():
    assert [resolve_format(p) for p in ("a.bvh", "a.mat", "a.csv", "a.txt", "a", "default")] == [
        "bvh", "glove", "csv", "text26", "text26", "default",
    ]  # fmt: skip
    assert resolve_format("a.csv", glove=True) == "glove" and resolve_format("a.bvh", "csv") == "csv"
    with pytest.raises(ValueError, match="unknown posture format 'npz'"):
        resolve_format("a.npz", "npz")
    data = load_postures("default")
    assert data.format == "default" and data.n_outside == 0
    np.testing.assert_array_equal(data.postures, default_postures())
