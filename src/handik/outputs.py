"""Where a command may write: one output policy for every ``handik`` command.

Before it writes anything, a command names its inputs and its outputs and :func:`claim`s the
outputs. The claim refuses, with an :class:`OutputError` (a ``ValueError`` of one line naming the
path and the option, which the CLI turns into exit status 2):

- an output that is an input of the run, or lies inside an input folder (a recording), compared
  by resolved path and by inode, so symlinks and hard links count;
- an output file that exists and is not a regular file (a device node, a FIFO, a folder), or an
  output folder that exists and is not a folder;
- two outputs at one path;
- an output that another process holds (a second ``handik`` run writing it now).

It then creates each output that does not exist yet (files with mode 0666 less the umask, as
``open`` does, so 0644 under the usual umask) and holds an exclusive ``flock`` on it until the
claim is released; an output it created that is still empty then (the run failed before writing
it) is removed again. Output folders of a whole recording are written beside their place and
swapped in when complete (:func:`staged_folder`), so a failed run never leaves half of one and
``--overwrite`` never mixes old frames with new ones.
"""

from __future__ import annotations

import os
import secrets
import shutil
import stat
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from handik.stop import deferred

try:
    import fcntl
except ImportError:  # Windows: no flock; outputs are checked but not locked
    fcntl = None


class OutputError(ValueError):
    """An output the policy refuses; the message is one line naming the path."""


@dataclass(frozen=True)
class Output:
    """One output of a command.

    Attributes
    ----------
    option : str
        The option that names it (``--out``), for messages.
    path : Path
    folder : bool
        A folder the command writes files into (else a file).
    files : tuple of str
        For a folder: the names of the files written into it, each checked like an output file.
    replaced : bool
        For a folder: the command writes it as a whole (:func:`staged_folder`); no input may lie
        inside it, and an existing one that is not empty is refused unless ``overwrite``.
    overwrite : bool
        For a replaced folder: the user asked for an existing one to be replaced.
    """

    option: str
    path: Path
    folder: bool = False
    files: tuple[str, ...] = ()
    replaced: bool = False
    overwrite: bool = False


def output_file(option: str, path: str | Path | None) -> Output | None:
    """The output file ``path`` of ``option`` (None: the option was not given)."""
    return None if path is None else Output(option, Path(path))


def output_folder(option: str, path: str | Path | None, files: Iterable[str] = ()) -> Output | None:
    """The output folder ``path`` of ``option`` that the named ``files`` are written into."""
    return None if path is None else Output(option, Path(path), True, tuple(files))


def replaced_folder(option: str, path: str | Path | None, overwrite: bool = False) -> Output | None:
    """The output folder ``path`` of ``option`` that the command writes as a whole (a
    recording); an existing one that is not empty only with ``overwrite``."""
    return None if path is None else Output(option, Path(path), True, replaced=True, overwrite=overwrite)


class Claim:
    """The outputs of one run, checked, created and locked; release with :meth:`release` or
    use as a context manager."""

    def __init__(self) -> None:
        self._held: list[tuple[Path, int, bool]] = []  # (path, open descriptor, created by the claim)

    def __enter__(self) -> Claim:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def release(self) -> None:
        """Remove the outputs the claim created that nothing was written to, and unlock all."""
        held, self._held = self._held, []
        for path, fd, created in reversed(held):  # files before the folders they may be in
            try:
                if created:
                    _remove_if_unused(path, fd)
            finally:
                os.close(fd)  # closing it releases the lock


def claim(outputs: Iterable[Output | None], inputs: Iterable[str | Path | None] = ()) -> Claim:
    """Check ``outputs`` against the policy (module docstring), then create and lock them.

    Parameters
    ----------
    outputs : iterable of Output or None
        From :func:`output_file` and :func:`output_folder`; None entries (options not given)
        are skipped.
    inputs : iterable of path or None
        Every file and folder the run reads (folders with everything in them); paths that do
        not exist (``realsense://``) and None are skipped.

    Raises
    ------
    OutputError
        The first output the policy refuses; nothing has been created then.
    """
    outputs = [o for o in outputs if o is not None]
    found = _Inputs([Path(p) for p in inputs if p is not None])
    files: list[tuple[Output, Path]] = []  # every file written, for the one-path-per-output check
    for out in outputs:
        if out.folder:
            _check_folder(out, found)
            files += [(out, out.path / name) for name in out.files]
        else:
            files.append((out, out.path))
    _check_distinct(files)
    for out, path in files:
        _check_file(out, path, found)
    held = Claim()
    try:
        for out in outputs:
            held._held.append(_hold(out))
    except BaseException:
        held.release()
        raise
    return held


@contextmanager
def staged_folder(path: str | Path) -> Iterator[Path]:
    """A fresh, empty folder beside ``path`` to write a whole folder output into; when the block
    ends without an error it takes the place of ``path`` (whatever was there is removed), after
    an error it is removed and ``path`` is left as it was.

    The caller has decided that ``path`` may be replaced (a ``claim``, ``--overwrite``). A symlink
    at ``path`` keeps pointing where it did: the folder it points to is the one replaced."""
    path = Path(path).resolve()
    staging = _fresh_folder(path.parent, f".{path.name}.partial-")
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    with deferred():  # a stop signal must not fall between the two renames
        old = None
        try:
            if path.is_dir() and any(path.iterdir()):
                old = _fresh_name(path.parent, f".{path.name}.old-")
                os.rename(path, old)
            os.replace(staging, path)  # over an empty folder, or where the old one was
        except BaseException:
            if old is not None and not os.path.lexists(path):
                os.rename(old, path)
            shutil.rmtree(staging, ignore_errors=True)
            raise
        if old is not None:
            shutil.rmtree(old)


class _Inputs:
    """The run's inputs: resolved paths, folders and the (device, inode) of every file."""

    def __init__(self, paths: list[Path]) -> None:
        self.files: dict[Path, Path] = {}  # resolved -> as given
        self.folders: dict[Path, Path] = {}
        self.inodes: dict[tuple[int, int], Path] = {}
        for path in paths:
            try:
                st = path.stat()
            except (OSError, ValueError):  # not a path on this machine (realsense://), or unreadable
                continue
            resolved = path.resolve()
            if stat.S_ISDIR(st.st_mode):
                self.folders[resolved] = path
                # a recording's files are at its top and one folder down (color/, mask/): their
                # inodes, for hard links elsewhere; anything inside the folder is refused by path
                for child in _entries(resolved):
                    self._add_inode(child)
                    if child.is_dir() and not child.is_symlink():
                        for grandchild in _entries(child):
                            self._add_inode(grandchild)
            else:
                self.files[resolved] = path
                self.inodes[(st.st_dev, st.st_ino)] = path

    def _add_inode(self, path: Path) -> None:
        try:
            st = path.stat()
        except OSError:  # a dangling link in the folder: nothing to overwrite
            return
        if not stat.S_ISDIR(st.st_mode):
            self.inodes.setdefault((st.st_dev, st.st_ino), path)

    def clash(self, path: Path, st: os.stat_result | None) -> str | None:
        """Why ``path`` (its ``stat``, None if it does not exist) may not be written, or None."""
        resolved = path.resolve()
        if resolved in self.files or resolved in self.folders:
            return "is an input of this run"
        for folder, given in self.folders.items():
            if resolved.is_relative_to(folder):
                return f"is inside the input folder {given}"
        if st is not None and (st.st_dev, st.st_ino) in self.inodes:
            return f"is the same file as {self.inodes[st.st_dev, st.st_ino]}, an input of this run"
        return None


def _entries(folder: Path) -> list[Path]:
    try:
        return list(folder.iterdir())
    except OSError:  # unreadable: the run cannot read it either
        return []


_NOT_REGULAR = ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a device"),
                (stat.S_ISBLK, "a device"), (stat.S_ISSOCK, "a socket"))  # fmt: skip


def _stat(path: Path) -> os.stat_result | None:
    try:
        return path.stat()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise OutputError(f"{path}: cannot write here ({exc.strerror})") from None


def _check_file(out: Output, path: Path, inputs: _Inputs) -> None:
    st = _stat(path)
    if st is not None and not stat.S_ISREG(st.st_mode):
        kind = next((name for test, name in _NOT_REGULAR if test(st.st_mode)), "not a regular file")
        raise OutputError(f"{path} ({out.option}) is {kind}; handik writes only regular files")
    why = inputs.clash(path, st)
    if why is not None:
        raise OutputError(f"{path} ({out.option}) {why}; handik never writes over or into its inputs")
    if st is None and not out.folder and not path.parent.is_dir():
        raise OutputError(f"{path} ({out.option}): no such folder to write it in")


def _check_folder(out: Output, inputs: _Inputs) -> None:
    st = _stat(out.path)
    if st is not None and not stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{out.path} ({out.option}) is not a folder")
    why = inputs.clash(out.path, st)
    if why is not None:
        raise OutputError(f"{out.path} ({out.option}) {why}; handik never writes over or into its inputs")
    if out.replaced:
        if st is not None and not out.overwrite and any(out.path.iterdir()):
            raise OutputError(f"{out.path} ({out.option}) exists and is not empty; --overwrite replaces it")
        resolved = out.path.resolve()
        for given in [*inputs.files.values(), *inputs.folders.values()]:
            if given.resolve().is_relative_to(resolved):
                raise OutputError(
                    f"{out.path} ({out.option}) holds {given}, an input of this run; it would be replaced"
                )


def _check_distinct(files: list[tuple[Output, Path]]) -> None:
    seen: dict[object, Output] = {}
    for out, path in files:
        st = _stat(path)
        keys = [path.resolve()] + ([(st.st_dev, st.st_ino)] if st is not None else [])
        for key in keys:
            other = seen.get(key)
            if other is not None and other is not out:
                raise OutputError(
                    f"{path}: {other.option} and {out.option} would both write it; give each its own path"
                )
            seen[key] = out


def _hold(out: Output) -> tuple[Path, int, bool]:
    """Create ``out`` if it does not exist, open and lock it: ``(path, descriptor, created)``."""
    created = False
    try:
        if out.folder:
            if not out.path.is_dir():
                out.path.mkdir(parents=True)
                created = True
            fd = os.open(out.path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_CLOEXEC", 0))
        else:
            # O_NONBLOCK: a FIFO put there since the check must not block the open (fstat refuses it)
            flags = os.O_WRONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
            try:
                fd = os.open(out.path, flags | os.O_CREAT | os.O_EXCL, 0o666)
                created = True
            except FileExistsError:
                fd = os.open(out.path, flags)
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                os.close(fd)
                raise OutputError(f"{out.path} ({out.option}) is not a regular file; handik writes only regular files")
    except OSError as exc:
        raise OutputError(f"{out.path} ({out.option}): cannot write it ({exc.strerror})") from None
    if fcntl is not None:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            if created:
                _remove_if_unused(out.path, fd)
            os.close(fd)
            raise OutputError(
                f"{out.path} ({out.option}): another process is writing it (locked); wait for it or choose another path"
            ) from None
    return out.path, fd, created


def _remove_if_unused(path: Path, fd: int) -> None:
    """Remove ``path`` if it is still the empty file or folder open as ``fd``."""
    held = os.fstat(fd)
    try:
        now = path.stat()
    except OSError:
        return
    if (now.st_dev, now.st_ino) != (held.st_dev, held.st_ino):
        return  # replaced since (a summary written atomically, a folder swapped in): in use
    try:
        if stat.S_ISDIR(held.st_mode):
            path.rmdir()  # only if empty
        elif held.st_size == 0:
            path.unlink()
    except OSError:
        pass


def _fresh_name(parent: Path, prefix: str) -> Path:
    """A name in ``parent`` starting with ``prefix`` that nothing has yet."""
    while True:
        candidate = parent / f"{prefix}{secrets.token_hex(4)}"
        if not os.path.lexists(candidate):
            return candidate


def _fresh_folder(parent: Path, prefix: str) -> Path:
    """Create a new folder in ``parent`` (mode 0777 less the umask, as ``mkdir`` gives)."""
    while True:
        candidate = parent / f"{prefix}{secrets.token_hex(4)}"
        try:
            candidate.mkdir()
            return candidate
        except FileExistsError:
            continue
