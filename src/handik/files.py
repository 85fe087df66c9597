"""Small files: reading with errors that name the file, writing whole or not at all.

Every file the package reads as a whole (JSON, CSV and text tables, BVH) goes through
:func:`read_bytes`: only a regular file is opened (a FIFO or a device would block or never end),
and no more than a cap is read (``intrinsics.json`` linked to ``/dev/zero`` is refused, not read
until memory runs out). Errors are ``ValueError``s that begin with the file's path.
"""

from __future__ import annotations

import json
import math
import os
import secrets
import stat
from pathlib import Path

MAX_JSON_BYTES = 16 * 2**20  # intrinsics, hand models, summaries: a few kB
MAX_TABLE_BYTES = 256 * 2**20  # pose CSVs, posture tables, BVH: a 6000-posture table is 1.5 MB
MAX_JSON_DEPTH = 64  # nesting of arrays and objects: the package's own files need 4


def check_regular(path: str | Path, what: str = "file") -> Path:
    """``path`` if it is a regular file (a link to one counts); ``ValueError``
    ``"<path>: no <what> file"`` or ``"<path>: cannot read <what> (a FIFO, not a regular file)"``
    otherwise."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise ValueError(f"{path}: no {what} file") from None
    except OSError as exc:
        raise ValueError(f"{path}: cannot read {what} ({exc.strerror or exc})") from exc
    if not stat.S_ISREG(mode):
        raise ValueError(f"{path}: cannot read {what} (a {_kind(mode)}, not a regular file)")
    return path


def read_bytes(path: str | Path, what: str = "file", max_bytes: int = MAX_TABLE_BYTES) -> bytes:
    """The contents of the regular file ``path``, at most ``max_bytes`` (see :func:`check_regular`;
    a larger file is refused)."""
    path = check_regular(path, what)
    try:
        # O_NONBLOCK: should the path turn into a FIFO after the check, the open does not wait
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as f:
            if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                raise ValueError(f"{path}: cannot read {what} (not a regular file)")
            data = f.read(max_bytes + 1)
    except OSError as exc:
        raise ValueError(f"{path}: cannot read {what} ({exc.strerror or exc})") from exc
    if len(data) > max_bytes:
        raise ValueError(f"{path}: {what} is larger than {_size(max_bytes)}")
    return data


def read_head(path: str | Path, what: str, n: int) -> bytes:
    """The first ``n`` bytes of the regular file ``path`` (its magic number; see :func:`check_regular`)."""
    path = check_regular(path, what)
    try:
        with open(path, "rb") as f:
            return f.read(n)
    except OSError as exc:
        raise ValueError(f"{path}: cannot read {what} ({exc.strerror or exc})") from exc


def read_text(path: str | Path, what: str = "file", max_bytes: int = MAX_TABLE_BYTES) -> str:
    """:func:`read_bytes` decoded as UTF-8; ``ValueError`` ``"<path>: not a text file ..."``."""
    data = read_bytes(path, what, max_bytes)
    try:
        return data.decode()
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text file ({exc})") from exc


def read_json(path: str | Path, what: str):
    """The parsed contents of ``path``; ``ValueError`` ``"<path>: no <what> file"`` or
    ``"<path>: cannot read <what> (<why>)"`` (see :func:`parse_json`)."""
    return parse_json(read_text(path, what, MAX_JSON_BYTES), str(path), what)


def parse_json(text: str, where: str, what: str):
    """``text`` parsed as JSON; ``ValueError`` ``"<where>: cannot read <what> (<why>)"``. Numbers
    too large for a float, NaN and infinities are refused, and so is nesting deeper than
    :data:`MAX_JSON_DEPTH`."""
    if len(text) > MAX_JSON_BYTES:
        raise ValueError(f"{where}: cannot read {what} (larger than {_size(MAX_JSON_BYTES)})")
    try:
        data = json.loads(text, parse_constant=_no_constant)
    except RecursionError:
        raise ValueError(f"{where}: cannot read {what} (nested too deeply)") from None
    except ValueError as exc:  # json.JSONDecodeError among them
        raise ValueError(f"{where}: cannot read {what} ({exc})") from exc
    _check_tree(data, where, what)
    return data


def finite_json(data):
    """``data`` with every NaN and infinite float replaced by None (JSON's ``null``): what
    ``json.dumps`` writes for them otherwise (``NaN``, ``Infinity``) is not JSON."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {key: finite_json(value) for key, value in data.items()}
    if isinstance(data, list | tuple):
        return [finite_json(value) for value in data]
    return data


def dumps_json(data, **options) -> str:
    """``json.dumps`` of ``data`` with non-finite floats as ``null`` (:func:`finite_json`)."""
    return json.dumps(finite_json(data), allow_nan=False, **options)


def write_json(path: str | Path, data) -> None:
    """Write ``data`` as indented JSON with a final newline (non-finite floats as ``null``)."""
    Path(path).write_text(dumps_json(data, indent=2) + "\n")


def write_json_atomic(path: str | Path, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` so that readers never see a half-written file (a
    temporary file beside it, then renamed over it); non-finite floats as ``null``.

    Only a regular file is replaced (``ValueError`` for a device node, a FIFO, a folder); it
    keeps its mode, a new file gets 0666 less the umask (0644 as a rule), as ``open`` gives.
    A symlink at ``path`` is kept and the file it points to replaced."""
    write_text_atomic(path, json.dumps(finite_json(data), indent=2, allow_nan=False) + "\n", "a summary")


def write_text_atomic(path: str | Path, text: str, what: str = "handik") -> None:
    """Write ``text`` to ``path`` whole or not at all, as :func:`write_json_atomic` does
    (``what`` names the writer in the message for a path that is not a regular file)."""
    path = Path(path)
    target = path.resolve()
    try:
        mode = target.stat().st_mode
    except FileNotFoundError:
        mode = None
    if mode is not None and not stat.S_ISREG(mode):
        raise ValueError(f"{path}: not a regular file; {what} replaces only regular files")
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
            f.write(text)
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


def _check_tree(data, where: str, what: str) -> None:
    """Refuse nesting deeper than :data:`MAX_JSON_DEPTH` and integers no float can hold."""
    stack = [(data, 0)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, dict | list):
            if depth >= MAX_JSON_DEPTH:
                raise ValueError(f"{where}: cannot read {what} (nested more than {MAX_JSON_DEPTH} levels deep)")
            children = value.values() if isinstance(value, dict) else value
            stack.extend((child, depth + 1) for child in children)
        elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > 2**1023:
            raise ValueError(f"{where}: cannot read {what} (the number {str(value)[:12]}... is too large)")


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "folder"), (stat.S_ISFIFO, "FIFO"), (stat.S_ISCHR, "character device"),
                       (stat.S_ISBLK, "block device"), (stat.S_ISSOCK, "socket")):  # fmt: skip
        if test(mode):
            return name
    return "special file"


def _size(n: int) -> str:
    return f"{n / 2**20:g} MiB" if n >= 2**20 else f"{n} bytes"
