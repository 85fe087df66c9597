"""Stop signals (handik.stop) in this process: raised as Ctrl-C, held back where outputs are
being written, ignored ones left ignored."""

import os
import signal

import click
import pytest

from handik.cli.main import COMMANDS, main
from handik.stop import Stopped, deferred, finishing, one_of_many, raise_held, raised_signal, stop_signals


def send(signum):
    assert signal.getsignal(signum) not in (signal.SIG_DFL, signal.SIG_IGN)  # never kill the test run
    os.kill(os.getpid(), signum)
    _entered()  # entering a Python function runs a pending handler, if os.kill has not


def _entered():
    pass


def test_one_run_of_many_holds_signals_back_only_to_its_end():
    with stop_signals():
        with one_of_many():
            finishing()  # the run's outputs are being finished
        with pytest.raises(Stopped, match="SIGTERM"):  # the next run: at once again
            send(signal.SIGTERM)
    written = []
    with stop_signals(), pytest.raises(Stopped, match="SIGHUP"):
        with one_of_many():
            finishing()
            send(signal.SIGHUP)  # held back ...
            written.append("summary")
        written.append("next run")  # ... and raised when the run's block ends
    assert written == ["summary"]


@click.command()
def swallowing() -> None:
    """A command whose library turns a stop signal into its own KeyboardInterrupt (Ray's wait does)."""
    try:
        send(signal.SIGTERM)
    except Stopped:
        raise KeyboardInterrupt from None


def test_a_signal_a_library_turned_into_its_own_ctrl_c_keeps_its_exit_status(monkeypatch, capsys):
    with stop_signals():
        with pytest.raises(Stopped):
            send(signal.SIGHUP)
        assert raised_signal() == signal.SIGHUP
    assert raised_signal() is None
    monkeypatch.setitem(COMMANDS, "swallowing", (__name__, "swallowing"))
    assert main(["swallowing"]) == 143
    assert capsys.readouterr().err.strip().endswith("handik: aborted (SIGTERM)")


def test_sigterm_and_sighup_are_raised_like_ctrl_c():
    for signum, status in ((signal.SIGTERM, 143), (signal.SIGHUP, 129), (signal.SIGINT, 130)):
        with stop_signals(), pytest.raises(KeyboardInterrupt) as info:
            send(signum)
        assert isinstance(info.value, Stopped) and info.value.exit_status == status
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # the handlers given back
    assert signal.getsignal(signal.SIGINT) == signal.default_int_handler


def test_a_signal_waits_for_a_deferred_block_and_only_the_first_counts():
    written = []
    with stop_signals():
        with pytest.raises(Stopped) as info, deferred():
            send(signal.SIGTERM)
            written.append("frame")  # still written
            with deferred():
                send(signal.SIGHUP)  # held back too; the first one counts
            written.append("after")
        assert info.value.name == "SIGTERM" and written == ["frame", "after"]
        send(signal.SIGTERM)  # stopping already: the outputs are being finished
        raise_held()


def test_once_finishing_a_signal_is_only_reported():
    with stop_signals():
        finishing()
        send(signal.SIGTERM)
        with deferred():
            pass  # does not raise it either
        with pytest.raises(Stopped, match="SIGTERM"):
            raise_held()


def test_an_ignored_signal_stays_ignored():
    previous = signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as under nohup
    try:
        with stop_signals():
            assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
            os.kill(os.getpid(), signal.SIGHUP)
    finally:
        signal.signal(signal.SIGHUP, previous)


def test_outside_stop_signals_nothing_changes():
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
    with deferred():
        pass
    raise_held()
