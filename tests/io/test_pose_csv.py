import numpy as np
import pytest

from handik.io.pose_csv import HEADER, read_theta_csv, write_pose_csv


def test_round_trip_is_exact(tmp_path):
    theta = np.random.default_rng(0).normal(size=(7, 26))
    write_pose_csv(tmp_path / "t.csv", theta, frames=np.arange(10, 17))
    frames, back = read_theta_csv(tmp_path / "t.csv")
    np.testing.assert_array_equal(back, theta)
    np.testing.assert_array_equal(frames, np.arange(10, 17))
    assert (tmp_path / "t.csv").read_text().splitlines()[0] == ",".join(HEADER)


def test_extra_columns_and_order_are_accepted(tmp_path):
    theta = np.arange(26.0) / 10  # plausible: metres, radians within pi
    names = list(HEADER[1:])[::-1]
    (tmp_path / "t.csv").write_text(
        "status," + ",".join(names) + ",frame\nok," + ",".join(str(theta[HEADER.index(n) - 1]) for n in names) + ",3\n"
    )
    frames, back = read_theta_csv(tmp_path / "t.csv")
    np.testing.assert_array_equal(back[0], theta)
    assert frames[0] == 3


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "empty file"),
        ("frame,tx\n0,1\n", "missing columns ty, tz"),
        (",".join(HEADER) + "\n", "no data rows"),
        (",".join(HEADER) + "\n0," + ",".join(["1"] * 25) + ",x\n", "line 2, column pinky_dip_flex: not a number"),
        (
            ",".join(HEADER) + "\n0," + ",".join(["1"] * 24) + ",nan,1\n",
            "line 2, column pinky_pip_flex: not a finite number",
        ),
        (",".join(HEADER) + "\n0,1,2\n", "line 2 has 3 fields"),
    ],
)
def test_bad_files_name_file_line_and_column(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message) as info:
        read_theta_csv(path)
    assert str(path) in str(info.value)
