"""One tidy table (one row per recording or run) as CSV and JSON, each written whole.

Numbers keep every digit (Python's shortest round-trip form, ``repr``), so a value read back
from the CSV is the float that was computed; a missing value (None, NaN) is an empty cell in the
CSV and ``null`` in the JSON.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path

from handik.files import dumps_json, write_text_atomic


def columns_of(rows: Sequence[dict], first: Sequence[str] = ()) -> list[str]:
    """The columns of ``rows``: ``first`` (those present), then the others in the order they appear."""
    seen = [name for name in dict.fromkeys(first) if any(name in row for row in rows)]
    for row in rows:
        seen += [name for name in row if name not in seen]
    return seen


def _cell(value) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple, dict)):
        return dumps_json(value)
    return str(value)


def table_csv(rows: Sequence[dict], columns: Sequence[str]) -> str:
    """``rows`` as CSV text with a header of ``columns`` (a row's missing column: empty)."""
    text = io.StringIO()
    writer = csv.writer(text, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(name)) for name in columns])
    return text.getvalue()


def write_table(csv_path: str | Path, json_path: str | Path, rows: Sequence[dict], columns: Sequence[str],
                extra: dict | None = None) -> None:  # fmt: skip
    """Write ``rows`` to ``csv_path`` and, as ``{"columns", "rows", **extra}``, to ``json_path``;
    each file whole or not at all."""
    write_text_atomic(csv_path, table_csv(rows, columns))
    data = {"columns": list(columns), "rows": [{name: row.get(name) for name in columns} for row in rows]}
    write_text_atomic(json_path, dumps_json({**data, **(extra or {})}, indent=2) + "\n")
