"""The optional dependencies: each named by the install command for where the user stands."""

import json
import sys

import pytest

from handik import extras


def test_from_the_clone_it_runs_in(monkeypatch, tmp_path):
    """The tests run from a clone (the source tree, or a `pip install .` of it that CI makes in
    the clone): ".[x]" there, the clone's path elsewhere."""
    monkeypatch.setattr(extras, "_installed_from", lambda: extras.SOURCE_TREE)
    assert extras.install_command("viewer", cwd=extras.SOURCE_TREE) == 'pip install ".[viewer]"'
    assert extras.install_command("video", cwd=tmp_path) == f'pip install "{extras.SOURCE_TREE}[video]"'


def test_from_an_index(monkeypatch, tmp_path):
    monkeypatch.setattr(extras, "_installed_from", lambda: "index")
    assert extras.install_command("realsense", cwd=tmp_path) == 'pip install "handik[realsense]"'


class Dist:
    def __init__(self, direct_url):
        self.direct_url = direct_url

    def read_text(self, name):
        assert name == "direct_url.json"
        return None if self.direct_url is None else json.dumps(self.direct_url)


@pytest.mark.parametrize(
    ("direct_url", "expected"),
    [
        ({"url": "file:///home/me/handik%20clone", "dir_info": {}}, "/home/me/handik clone"),  # pip install .
        ({"url": "file:///home/me/handik", "dir_info": {"editable": True}}, "/home/me/handik"),  # pip install -e .
        ({"url": "https://github.com/x/handik.git", "vcs_info": {"vcs": "git"}}, "index"),  # pip install git+...
        (None, "index"),  # from an index: pip writes no direct_url.json
    ],
)
def test_an_installed_copy_says_where_it_came_from(monkeypatch, tmp_path, direct_url, expected):
    """An installed handik (its files in site-packages, no pyproject.toml two folders up) reads
    PEP 610's direct_url.json, which pip writes for an install from a folder or a URL."""
    import importlib.metadata

    monkeypatch.setattr(extras, "SOURCE_TREE", tmp_path)  # no pyproject.toml there: an installed copy
    monkeypatch.setattr(importlib.metadata, "distribution", lambda name: Dist(direct_url))
    found = extras._installed_from()
    assert (found if found == "index" else str(found)) == expected


def test_require_names_the_extra_and_what_else(monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(extras.MissingExtra) as info:
        extras.require("video", "--video a.mp4", "or write a .gif")
    message = str(info.value)
    assert message.startswith(
        f"--video a.mp4 needs imageio-ffmpeg: {extras.install_command('video')}, or write a .gif ("
    )
    assert isinstance(info.value, ValueError) and "\n" not in message
