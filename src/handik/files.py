"""Small JSON files: reading with errors that name the file, writing whole or not at all."""

from __future__ import annotations

import json
import os
import tempfile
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
    temporary file beside it, then renamed over it)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(data, f, indent=2)
            f.write("\n")
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
