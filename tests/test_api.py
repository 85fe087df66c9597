"""The public API: the names ``handik`` exports, loaded when first used."""

import json
import subprocess
import sys

import pytest

import handik

PUBLIC = ["Tracker", "TrackerConfig", "FrameResult", "Status", "HandModel", "keypoints", "KEYPOINT_NAMES",
          "CameraIntrinsics", "open_source", "segment_hand", "SynergyModel", "AdaptiveSynergy"]  # fmt: skip


def test_every_public_name_imports_from_the_package():
    from handik.hand.model import HandModel
    from handik.tracker import Tracker

    namespace = {}
    exec(f"from handik import {', '.join(PUBLIC)}", namespace)
    assert namespace["Tracker"] is Tracker and namespace["HandModel"] is HandModel
    assert set(PUBLIC) <= set(dir(handik)) and set(PUBLIC) <= set(handik.__all__)
    with pytest.raises(AttributeError, match="no attribute 'Trackr'"):
        handik.Trackr  # noqa: B018


def test_importing_handik_loads_nothing_heavy():
    """``import handik`` (what the command line starts with) loads no numba and no tracker."""
    code = "import sys, handik; print(sorted(m for m in ('numba', 'handik.tracker') if m in sys.modules))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_status_is_written_as_its_value():
    from handik.tracker import Status

    assert Status.NO_HAND == "no-hand" and str(Status.NO_HAND) == "no-hand" and f"{Status.OK}" == "ok"
    assert json.dumps({"status": Status.LOST, Status.OK.value: 1}) == '{"status": "lost", "ok": 1}'
    assert Status.REINITIALISED.has_hand and not Status.SKIPPED.has_hand
