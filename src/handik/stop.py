"""Stop signals: SIGINT (Ctrl-C), SIGTERM and SIGHUP end a ``handik`` command the same way.

Inside :func:`stop_signals` (the CLI's entry point holds it) each of them raises :class:`Stopped`,
a ``KeyboardInterrupt``, so everything that already copes with Ctrl-C (a tracking run keeps every
finished frame and writes its summary, temporary files are removed) copes with them too. Two
things make that exact:

- inside :func:`deferred` (the writing of one frame's outputs, a folder swap) a signal waits
  until the block ends, so no output is left with a frame the others lack;
- after the first signal, or once a run calls :func:`finishing` (its last frame is done), later
  signals are held back, so the outputs and the summary get finished; the exit status is 128 +
  the first one's number (130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP).

A signal the caller ignores (``nohup`` sets SIGHUP to ignored) stays ignored. Outside
:func:`stop_signals` nothing changes: :func:`deferred` then only marks a block, and Ctrl-C raises
Python's own ``KeyboardInterrupt`` wherever it falls.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager

# the signals that end a command like Ctrl-C (SIGHUP does not exist on Windows)
STOP_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name))


class Stopped(KeyboardInterrupt):
    """A stop signal, raised as Ctrl-C's exception; ``signum`` is its number."""

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        super().__init__(self.name)

    @property
    def name(self) -> str:
        """``"SIGTERM"`` and the like."""
        return signal.Signals(self.signum).name

    @property
    def exit_status(self) -> int:
        """128 + the signal's number, as a shell reports a command a signal ended."""
        return 128 + self.signum


class _State:
    handling = False  # inside stop_signals
    depth = 0  # deferred blocks running now
    finishing = False  # the command is finishing its outputs: signals are held back for good
    held: int | None = None  # the first signal held back
    raised: int | None = None  # the signal raised, once one has been


def _handle(signum: int, frame) -> None:
    if _State.raised is not None:  # stopping already: let the outputs be finished
        return
    if _State.depth > 0 or _State.finishing:
        _State.held = _State.held or signum
        return
    _State.raised = signum
    raise Stopped(signum)


@contextmanager
def stop_signals() -> Iterator[None]:
    """Turn SIGINT, SIGTERM and SIGHUP into :class:`Stopped` for the block (module docstring);
    the previous handlers come back after it. Outside the main thread, where Python cannot
    install handlers, it does nothing."""
    if threading.current_thread() is not threading.main_thread() or _State.handling:
        yield
        return
    previous = {}
    for signum in STOP_SIGNALS:
        handler = signal.getsignal(signum)
        if handler in (signal.SIG_DFL, signal.default_int_handler):  # never one ignored on purpose
            previous[signum] = signal.signal(signum, _handle)
    _reset(handling=True)
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _reset(handling=False)


def _reset(handling: bool) -> None:
    _State.handling, _State.depth, _State.finishing, _State.held, _State.raised = handling, 0, False, None, None


@contextmanager
def deferred() -> Iterator[None]:
    """Hold a stop signal back until the block ends (then raise it), so that what the block
    writes is written whole. Blocks nest; only the outermost raises."""
    _State.depth += 1
    try:
        yield
    finally:
        _State.depth -= 1
    if _State.depth == 0 and not _State.finishing:
        raise_held()


def finishing() -> None:
    """From now on (to the end of :func:`stop_signals`) hold every stop signal back: what is
    left to do is finishing the outputs (closing files, writing the summary). The command
    reports a signal that came meanwhile by :func:`raise_held` when it is done."""
    _State.finishing = True


@contextmanager
def one_of_many() -> Iterator[None]:
    """One run of several in one command (a batch's recordings, one after another): a
    :func:`finishing` inside the block holds stop signals back only until the block ends. Then
    a signal that came meanwhile is raised (:class:`Stopped`, also over an error of the run:
    the stop wins), and the next run starts with signals raised at once again."""
    was = _State.finishing
    try:
        yield
    finally:
        _State.finishing = was
        if not was and _State.depth == 0:
            raise_held()


def raised_signal() -> int | None:
    """The stop signal raised as :class:`Stopped` in this :func:`stop_signals` block, if one was
    (for a caller that got a plain ``KeyboardInterrupt``: a library such as Ray raises its own
    when a signal interrupts its wait, and which signal it was is lost)."""
    return _State.raised


def raise_held() -> None:
    """Raise :class:`Stopped` for a signal held back, if one was (and none raised before)."""
    if _State.held is not None and _State.raised is None:
        signum, _State.held = _State.held, None
        _State.raised = signum
        raise Stopped(signum)
