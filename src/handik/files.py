"""Small JSON files: reading with errors that name the file, writing whole or not at all."""

from __future__ import annotations

import json
import os
import secrets
import stat
from pathlib import Path


def read_json(path: str | Path, what: str):
    """The parsed contents of ``path``; ``ValueError`` ``"<path>: no <what> file"`` or
    ``"<path>: cannot read <what> (<why>)"``."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise ValueError(f"{path}: no {what} file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: cannot read {what} ({exc})") from exc


def write_json(path: str | Path, data) -> None:
    """Write ``data`` as indented JSON with a final newline."""
    Path(path).write_text(json.dumps(data, indent=2) + "\n")


def write_json_atomic(path: str | Path, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` so that readers never see a half-written file (a
    temporary file beside it, then renamed over it).

    Only a regular file is replaced (``ValueError`` for a device node, a FIFO, a folder); it
    keeps its mode, a new file gets 0666 less the umask (0644 as a rule), as ``open`` gives.
    A symlink at ``path`` is kept and the file it points to replaced."""
    path = Path(path)
    target = path.resolve()
    try:
        mode = target.stat().st_mode
    except FileNotFoundError:
        mode = None
    if mode is not None and not stat.S_ISREG(mode):
        raise ValueError(f"{path}: not a regular file; a summary replaces only regular files")
    while True:  # not mkstemp: that makes the file 0600 whatever the umask
        tmp = target.parent / f".{target.name}.{secrets.token_hex(4)}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            break
        except FileExistsError:
            continue
    try:
        if mode is not None and hasattr(os, "fchmod"):
            os.fchmod(fd, stat.S_IMODE(mode))
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2)
            f.write("\n")
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
