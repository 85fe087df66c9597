"""Stop signals (handik.stop) in this process: raised as Ctrl-C, held back where outputs are
being written, ignored ones left ignored."""

import os
import signal

import pytest

from handik.stop import Stopped, deferred, finishing, raise_held, stop_signals


def send(signum):
    assert signal.getsignal(signum) not in (signal.SIG_DFL, signal.SIG_IGN)  # never kill the test run
    os.kill(os.getpid(), signum)
    _entered()  # entering a Python function runs a pending handler, if os.kill has not


def _entered():
    pass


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
