import pytest

from handik.hand.layout import JOINT_NAMES, N_PARAMS, PARAM_NAMES, POSTURE_NAMES, param_index


def test_parameter_names_follow_the_design():
    assert N_PARAMS == 26
    assert PARAM_NAMES[:6] == ("tx", "ty", "tz", "rx", "ry", "rz")
    assert POSTURE_NAMES[:4] == ("thumb_cmc_abd", "thumb_cmc_flex", "thumb_mcp_flex", "thumb_ip_flex")
    assert POSTURE_NAMES[4:8] == ("index_mcp_abd", "index_mcp_flex", "index_pip_flex", "index_dip_flex")
    assert POSTURE_NAMES[-1] == "pinky_dip_flex"
    assert len(set(PARAM_NAMES)) == 26


def test_joint_names():
    assert len(JOINT_NAMES) == 16
    assert JOINT_NAMES[:4] == ("wrist", "thumb_cmc", "thumb_mcp", "thumb_ip")
    assert JOINT_NAMES[-1] == "pinky_dip"


def test_param_index():
    assert param_index("ring_pip_flex") == 20
    with pytest.raises(KeyError, match="unknown parameter 'ring_pip'"):
        param_index("ring_pip")
