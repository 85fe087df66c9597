"""Optional dependencies ("extras"): the install command named for where the user stands, and one
check of an extra that a command can make before it creates any output.

handik installs light; a few outputs and sources need more (``pyproject.toml``'s
``[project.optional-dependencies]``):

=============  ======================  ===============================================
extra          module                  what needs it
=============  ======================  ===============================================
``viewer``     ``rerun`` (rerun-sdk)   ``handik track --view / --save-rrd``
``realsense``  ``pyrealsense2``        ``realsense://`` cameras, ``.bag`` / ``.db3``
``video``      ``imageio_ffmpeg``      ``handik track --video FILE.mp4`` (a GIF needs none)
=============  ======================  ===============================================

Where handik was installed from a folder (a clone: ``pip install .``) or is run from its source
tree, the extra is installed from that folder, ``pip install ".[viewer]"`` (the folder's path
where the user is elsewhere); where it came from a package index, ``pip install "handik[viewer]"``.
"""

from __future__ import annotations

import importlib
import json
import os
from pathlib import Path
from types import ModuleType
from urllib.parse import unquote, urlparse

# extra -> (the module it provides, what it is for a person)
EXTRAS = {
    "viewer": ("rerun", "the rerun SDK"),
    "realsense": ("pyrealsense2", "pyrealsense2"),
    "video": ("imageio_ffmpeg", "imageio-ffmpeg"),
}
SOURCE_TREE = Path(__file__).resolve().parents[2]  # src/handik/extras.py -> the clone, when run from one


class MissingExtra(ImportError, ValueError):
    """An optional dependency is not installed; the message is one line naming the install command.
    Also a ``ValueError``, so that the command line reports it as bad input (exit status 2)."""


def _installed_from() -> Path | str:
    """The folder handik is installed from or run in (a clone), or ``"index"``."""
    if (SOURCE_TREE / "pyproject.toml").is_file() and Path(__file__).resolve().parent == SOURCE_TREE / "src" / "handik":
        return SOURCE_TREE  # run from a clone (PYTHONPATH, an editable install)
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        text = distribution("handik").read_text("direct_url.json")  # PEP 610: pip writes it for a folder or URL
        url = urlparse(json.loads(text).get("url", "")) if text else None
    except (PackageNotFoundError, ValueError, AttributeError):
        return "index"
    return Path(unquote(url.path)) if url is not None and url.scheme == "file" else "index"


def install_command(extra: str, cwd: str | Path | None = None) -> str:
    """``pip install ...`` for ``extra`` as the user at ``cwd`` (default: the working folder) runs
    it: ``".[extra]"`` in the clone handik came from, ``"PATH[extra]"`` elsewhere, ``"handik[extra]"``
    for an install from a package index."""
    where = _installed_from()
    if where == "index":
        return f'pip install "handik[{extra}]"'
    here = Path(cwd if cwd is not None else os.getcwd()).resolve()
    folder = "." if here == Path(where).resolve() else str(where)
    return f'pip install "{folder}[{extra}]"'


def require(extra: str, needed_for: str, also: str = "", error: type[MissingExtra] = MissingExtra) -> ModuleType:
    """Import the module of ``extra`` (:data:`EXTRAS`) and return it.

    Raises
    ------
    MissingExtra
        (or the subclass ``error``) It cannot be imported: one line, ``{needed_for} needs {what}:
        pip install ...{also} ({why})``, ``also`` naming what else to install (a system library).
    """
    module, what = EXTRAS[extra]
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        also = f", {also}" if also else ""
        raise error(f"{needed_for} needs {what}: {install_command(extra)}{also} ({exc})") from None
