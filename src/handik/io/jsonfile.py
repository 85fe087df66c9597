"""Reading and writing small JSON files with errors that name the file."""

from __future__ import annotations

import json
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
