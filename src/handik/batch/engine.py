"""The engines that run a batch's tasks: Ray (on this machine or a cluster), or one local process.

A :class:`Task` is a plain function and its arguments: a function defined at the top of a
module, so that Ray sends it by name and each worker imports it (the compiled numba kernels then
come from the on-disk cache, see ``docs/batch.md``). It returns a small dict or raises. An engine
runs tasks and yields one :class:`Outcome` per task as each finishes, in the order they finish.

Faults:

- a task that raises is reported with its reason (for the package's own errors, a ``ValueError``
  or ``OSError``, their message, which names the file and what is wrong; for anything else,
  the exception's type and where it was raised) and the other tasks go on;
- under Ray, a task whose worker process dies (killed, out of memory, its node lost) runs again,
  up to ``retries`` times, on any node; only then is it reported failed. In the local process
  there is no worker to lose: a crash of the process ends the batch, and a re-run resumes it;
- Ctrl-C (any ``KeyboardInterrupt``) ends the run: the tasks in flight are cancelled.

Ray is optional (the ``ray`` extra) and imported only by :class:`RayEngine`.
"""

from __future__ import annotations

import logging
import re
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from handik.extras import install_command

RAY_EXTRA = install_command("ray")  # (named for where handik came from: ".[ray]" in a clone)
# the object store of a Ray started here: tasks pass paths and small dicts, never arrays
LOCAL_OBJECT_STORE_BYTES = 256 * 2**20


@dataclass(frozen=True)
class Task:
    """One unit of a batch.

    Attributes
    ----------
    key : str
        Unique within the batch (a recording's output name, an evaluation's file name).
    label : str
        What a person reads in the progress and the report (the input path, the grid point).
    fn : callable
        A module-level function (Ray sends it by name), ``fn(*args) -> dict``.
    args : tuple
        Small, picklable arguments (paths, settings), not arrays.
    """

    key: str
    label: str
    fn: Callable[..., dict]
    args: tuple = ()


@dataclass(frozen=True)
class Outcome:
    """How one task ended.

    Attributes
    ----------
    task : Task
    value : dict or None
        What the task returned (None if it failed).
    error : str or None
        Why it failed, one line (None if it did not).
    seconds : float
        Time inside the task (the worker's clock) if it finished; for a failure, from its
        submission to the failure.
    cpu_seconds : float or None
        CPU time of the worker's process inside the task (all its threads), if it finished.
    """

    task: Task
    value: dict | None
    error: str | None
    seconds: float
    cpu_seconds: float | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


def describe(exc: BaseException, traceback_text: str = "") -> str:
    """One line on why a task failed: the package's own errors (``ValueError``, ``OSError``)
    by their message, anything else (a crash) by its type, message and where it was raised
    (from its traceback, or from ``traceback_text`` where it came without one, from a worker)."""
    if isinstance(exc, (ValueError, OSError)) and str(exc):
        return str(exc)
    frames = [(f.filename, f.lineno, f.name) for f in traceback.extract_tb(exc.__traceback__)]
    frames = frames or _FRAME.findall(traceback_text)
    where = f" (at {Path(frames[-1][0]).name}:{frames[-1][1]} in {frames[-1][2]})" if frames else ""
    return f"{type(exc).__name__}: {exc}{where}"


_FRAME = re.compile(r'File "([^"]+)", line (\d+), in (\S+)')  # a frame of a traceback as Python prints it


def call(fn: Callable[..., dict], args: tuple) -> tuple[dict, float, float]:
    """``fn(*args)``, the seconds it took and the process's CPU seconds meanwhile (what a
    worker runs for each task)."""
    start, cpu = time.perf_counter(), time.process_time()
    value = fn(*args)
    return value, time.perf_counter() - start, time.process_time() - cpu


class LocalEngine:
    """Every task in this process, one after another (no Ray, or ``--ray off``).

    Attributes
    ----------
    workers : int
        Always 1.
    note : str
        Why the batch runs here (shown to the user), "" if nothing needs saying.
    """

    kind = "local"
    workers = 1

    def __init__(self, note: str = "") -> None:
        self.note = note

    def __enter__(self) -> LocalEngine:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def description(self) -> str:
        return "one local process, one task at a time"

    def run(self, tasks: Iterable[Task]) -> Iterator[Outcome]:
        """Run ``tasks`` in order; yield each one's :class:`Outcome` when it ends."""
        for task in tasks:
            start = time.perf_counter()
            try:
                value, seconds, cpu = call(task.fn, task.args)
            except Exception as exc:  # the task failed; a KeyboardInterrupt ends the batch
                yield Outcome(task, None, describe(exc), time.perf_counter() - start)
                continue
            yield Outcome(task, value, None, seconds, cpu)

    def close(self) -> None:
        pass


class RayEngine:
    """The tasks on Ray workers, each task one CPU, at most ``workers`` at a time.

    Parameters
    ----------
    address : str or None
        None: start Ray on this machine (``ray.init()``, with the cores it has); ``"auto"``:
        join the cluster this machine is part of (or ``RAY_ADDRESS``); else the address of a
        running cluster's head (``HOST:PORT`` or ``ray://HOST:PORT``). A Ray this process has
        already connected is used as it is (and left connected).
    workers : int or None
        At most this many tasks in flight (None: one per CPU of the cluster).
    retries : int
        Times a task runs again when its worker dies (Ray's ``max_retries``); a task that
        raises is not retried (a broken recording stays broken).
    object_store_bytes : int
        The object store of a Ray started here (Ray's minimum is 75 MiB).
    """

    kind = "ray"
    note = ""

    def __init__(self, address: str | None = None, workers: int | None = None, retries: int = 3,
                 object_store_bytes: int = LOCAL_OBJECT_STORE_BYTES) -> None:  # fmt: skip
        if workers is not None and workers < 1:
            raise ValueError(f"workers must be 1 or more, got {workers}")
        if retries < 0:
            raise ValueError(f"retries must be 0 or more, got {retries}")
        import ray

        self._ray = ray
        self.retries = retries
        self._owned = not ray.is_initialized()
        if self._owned:
            options = dict(log_to_driver=False, logging_level=logging.WARNING)
            if address is None:
                options.update(include_dashboard=False, object_store_memory=object_store_bytes)
            else:
                options["address"] = address
            # ray.init makes SIGTERM exit the process at once; handik's own handling (the
            # outputs finished, exit status 143) is put back
            previous = (
                signal.getsignal(signal.SIGTERM) if threading.current_thread() is threading.main_thread() else None
            )
            try:
                ray.init(**options)
            except ConnectionError as exc:
                raise OSError(f"cannot join the Ray cluster at {address}: {exc}") from None
            finally:
                if previous is not None:
                    signal.signal(signal.SIGTERM, previous)
        resources = ray.cluster_resources()
        self.cpus = int(resources.get("CPU", 0))
        self.nodes = sum(1 for node in ray.nodes() if node.get("Alive"))
        self.workers = workers or max(self.cpus, 1)
        self._remote = ray.remote(num_cpus=1, max_retries=retries)(call)

    def __enter__(self) -> RayEngine:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def description(self) -> str:
        nodes = f"{self.nodes} node" + ("s" if self.nodes != 1 else "")
        return f"Ray {self._ray.__version__}, {self.cpus} CPUs on {nodes}, {self.workers} tasks at a time"

    def run(self, tasks: Iterable[Task]) -> Iterator[Outcome]:
        """Submit ``tasks`` (at most ``workers`` in flight); yield each one's :class:`Outcome`
        as it ends. Closing the iterator early (Ctrl-C) cancels the tasks in flight."""
        ray = self._ray
        queue = iter(tasks)
        pending: dict = {}  # object ref -> (task, submitted at)
        try:
            while True:
                while len(pending) < self.workers:
                    task = next(queue, None)
                    if task is None:
                        break
                    pending[self._remote.remote(task.fn, task.args)] = (task, time.perf_counter())
                if not pending:
                    return
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    task, submitted = pending.pop(ref)
                    yield self._outcome(task, ref, submitted)
        finally:
            for ref in pending:
                ray.cancel(ref, force=True)

    def _outcome(self, task: Task, ref, submitted: float) -> Outcome:
        ray = self._ray
        try:
            value, seconds, cpu = ray.get(ref)
        except ray.exceptions.RayTaskError as exc:  # the task raised: its own exception
            cause = exc.cause if isinstance(exc.cause, BaseException) else exc
            why = describe(cause, str(exc))  # (its text holds the traceback in the worker)
            return Outcome(task, None, why, time.perf_counter() - submitted)
        except ray.exceptions.RayError as exc:  # its worker or node died, every time it was tried
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            why = f"its worker died {self.retries + 1} times (Ray: {type(exc).__name__}: {first})"
            return Outcome(task, None, why, time.perf_counter() - submitted)
        return Outcome(task, value, None, seconds, cpu)

    def close(self) -> None:
        """Shut down the Ray this engine started or joined (one it found connected stays)."""
        if self._owned and self._ray.is_initialized():
            self._ray.shutdown()
            self._owned = False


def open_engine(ray: str = "local", workers: int | None = None, retries: int = 3) -> LocalEngine | RayEngine:
    """The engine ``--ray`` names: ``local`` (start Ray here; without Ray installed, the local
    process, with a ``note`` saying so), ``auto`` or an address (join a cluster: Ray is needed),
    ``off`` (the local process)."""
    if ray == "off":
        return LocalEngine("--ray off: the tasks run one after another in this process")
    try:
        import ray as _  # noqa: F401
    except ImportError:
        if ray != "local":
            raise ValueError(f"--ray {ray} needs Ray: {RAY_EXTRA}") from None
        capped = f" (--workers {workers} needs Ray)" if workers is not None and workers > 1 else ""
        return LocalEngine(f"Ray is not installed ({RAY_EXTRA}): the tasks run one after another in this process"
                           + capped)  # fmt: skip
    return RayEngine(None if ray == "local" else ray, workers, retries)
