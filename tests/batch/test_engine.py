"""The batch engines without Ray: outcomes, how a failure is described, choosing the engine."""

import re
import sys

import pytest

from handik.batch.engine import RAY_EXTRA, LocalEngine, Task, describe, open_engine
from handik.extras import install_command


def double(x):
    return {"x": 2 * x}


def broken(path):
    raise ValueError(f"{path}: cannot read intrinsics (not JSON)")


def crash(x):
    return {"x": 1 / x}


def stop(x):
    raise KeyboardInterrupt


def test_the_local_engine_runs_every_task_and_reports_each_failure():
    tasks = [Task("a", "a", double, (1,)), Task("b", "rec/b", broken, ("rec/b",)), Task("c", "c", crash, (0,)),
             Task("d", "d", double, (4,))]  # fmt: skip
    outcomes = list(LocalEngine().run(tasks))
    assert [o.task.key for o in outcomes] == ["a", "b", "c", "d"]
    assert [o.ok for o in outcomes] == [True, False, False, True]
    assert outcomes[0].value == {"x": 2} and outcomes[3].value == {"x": 8} and outcomes[0].seconds >= 0
    # the package's own errors by their message (which names the file); a crash by type, message, place
    assert outcomes[1].error == "rec/b: cannot read intrinsics (not JSON)"
    assert outcomes[2].error.startswith("ZeroDivisionError: division by zero (at test_engine.py:")
    assert outcomes[2].error.endswith(" in crash)") and outcomes[1].value is None


def test_ctrl_c_ends_the_local_run():
    outcomes = LocalEngine().run(
        [Task("a", "a", double, (1,)), Task("b", "b", stop, (1,)), Task("c", "c", double, (2,))]
    )
    assert next(outcomes).ok
    with pytest.raises(KeyboardInterrupt):
        next(outcomes)


def test_describe_without_a_traceback():
    assert describe(RuntimeError("boom")) == "RuntimeError: boom"
    assert describe(OSError(5, "Input/output error", "x.png")) == "[Errno 5] Input/output error: 'x.png'"
    assert describe(ValueError()) == "ValueError: "


def test_without_ray_the_batch_runs_here_and_says_so(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # as if it were not installed
    engine = open_engine("local", workers=2)
    assert isinstance(engine, LocalEngine) and engine.workers == 1
    assert engine.note == (f"Ray is not installed ({RAY_EXTRA}): the tasks run one after another in this process "
                           "(--workers 2 needs Ray)")  # fmt: skip
    assert RAY_EXTRA == install_command("ray")
    for address in ("auto", "10.0.0.1:6379"):
        with pytest.raises(ValueError, match=rf"^--ray {address} needs Ray: {re.escape(RAY_EXTRA)}$"):
            open_engine(address)


def test_ray_off_is_the_local_process():
    engine = open_engine("off")
    assert isinstance(engine, LocalEngine) and "--ray off" in engine.note
