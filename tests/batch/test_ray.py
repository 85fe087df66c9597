"""The batch on Ray: started on this machine, and joined to a simulated two-node cluster
(``ray.cluster_utils.Cluster``) with a recording that fails and a worker killed mid-task.

Skipped without Ray (``pip install "handik[ray]"``); CI installs it. Each test starts Ray
processes (seconds), so there are few of them.
"""

import json
import os
import signal
import sys
from functools import partial

import pytest

ray = pytest.importorskip("ray")

from ray.cluster_utils import Cluster  # noqa: E402

from handik.batch.engine import RayEngine, Task  # noqa: E402
from handik.batch.track import TrackSettings, find_recordings, plan_batch, track_batch, track_recording  # noqa: E402
from handik.cli.main import main  # noqa: E402

OBJECT_STORE = 80 * 2**20  # the tasks pass paths and small dicts
QUICK = ["--scenario", "fast", "--step", "10", "--points", "64"]


def test_ray_started_here_writes_what_serial_track_writes(takes, serial, track_args, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["batch", "track", str(takes), "--out", str(out), "--workers", "2", *track_args]) == 0  # --ray local
    for name, (serial_csv, _) in serial.items():
        assert (out / name / "track.csv").read_bytes() == serial_csv
    err = capsys.readouterr().err
    assert "starting Ray on this machine ..." in err and ", 2 tasks at a time" in err and "(3 done, 0 failed)" in err
    assert not ray.is_initialized()  # shut down again
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # ray.init's handler is not left behind


@pytest.fixture(scope="module")
def cluster():
    """Two Ray nodes of one CPU each on this machine."""
    sigterm = signal.getsignal(signal.SIGTERM)  # a head node started in this process takes SIGTERM over
    nodes = Cluster(initialize_head=True, head_node_args={"num_cpus": 1, "include_dashboard": False,
                                                          "object_store_memory": OBJECT_STORE})  # fmt: skip
    nodes.add_node(num_cpus=1, object_store_memory=OBJECT_STORE)
    nodes.wait_for_nodes()
    signal.signal(signal.SIGTERM, sigterm)  # (the tests of handik.stop after these need the default)
    yield nodes
    if ray.is_initialized():
        ray.shutdown()
    nodes.shutdown()
    signal.signal(signal.SIGTERM, sigterm)


def die_once_half_way(source, folder, settings, log):
    """Track ``source``; for rec-b, the first time, kill this worker process after two frames."""
    with open(log, "a") as f:
        f.write(f"{ray.get_runtime_context().get_node_id()} {os.getpid()} {os.path.basename(source)}\n")
    first = "rec-b" in source and not os.path.exists(f"{log}.killed")

    def progress(done, total):
        if first and done == 2:
            with open(f"{log}.killed", "w") as f:
                f.write(str(os.getpid()))
            os._exit(1)  # no clean-up, no exception: the process is gone

    return {**track_recording(source, folder, settings, progress=progress), "pid": os.getpid()}


def crash(x):
    return {"x": 1 / x}


CRASH_LINE = crash.__code__.co_firstlineno + 1


@pytest.fixture
def by_value():
    """Ray sends this module's functions by value (its workers cannot import a test module)."""
    module = sys.modules[__name__]
    ray.cloudpickle.register_pickle_by_value(module)
    yield
    ray.cloudpickle.unregister_pickle_by_value(module)


def test_two_nodes_a_broken_recording_and_a_killed_worker(cluster, takes, serial, broken, tmp_path, by_value):
    out, log = tmp_path / "out", tmp_path / "tasks.log"
    out.mkdir()
    settings = TrackSettings(method="full", points=64, reinitialise=False)  # what track_args say
    recordings = find_recordings([takes / "rec-a", broken, takes / "rec-b", takes / "rec-c.npz"])
    task = partial(die_once_half_way, log=str(log))
    with RayEngine(cluster.address, workers=2, retries=2) as engine:
        assert (engine.nodes, engine.cpus, engine.workers) == (2, 2, 2)
        run = track_batch(plan_batch(recordings, out, settings, task=task), engine)
        assert [r["status"] for r in run.rows] == ["ok", "failed", "ok", "ok"]  # the batch finished
        assert run.rows[1]["reason"].startswith(f"{broken / 'intrinsics.json'}: cannot read intrinsics (")
        for name, (serial_csv, _) in serial.items():
            assert (out / name / "track.csv").read_bytes() == serial_csv
        killed = int((tmp_path / "tasks.log.killed").read_text())
        finished = {o.task.key: o.value["pid"] for o in run.outcomes if o.ok}
        assert finished["rec-b"] != killed  # it ran again, in another worker
        started = [line.split() for line in log.read_text().splitlines()]
        assert [name for _, _, name in started].count("rec-b") == 2
        assert len({node for node, _, _ in started}) == 2  # both nodes ran tasks
        assert not [p for p in out.iterdir() if p.name.startswith(".")]  # the killed task's partial folder is gone
        again = plan_batch(recordings, out, settings, task=task)  # a re-run: only the failed one again
        assert [t.key for t in again.tasks] == ["broken"] and sorted(again.rows) == ["rec-a", "rec-b", "rec-c"]
        (crashed,) = engine.run([Task("c", "c", crash, (0,))])  # a crash in a worker: where it was raised
        assert crashed.error == f"ZeroDivisionError: division by zero (at test_ray.py:{CRASH_LINE} in crash)"
    assert not ray.is_initialized()


def test_the_commands_join_a_cluster(cluster, takes, serial, track_args, tmp_path, capsys):
    out = tmp_path / "batch"
    args = ["--out", str(out), "--ray", cluster.address]
    assert main(["batch", "track", str(takes / "rec-a"), str(takes / "rec-b"), *args, *track_args]) == 0
    assert (out / "rec-b" / "track.csv").read_bytes() == serial["rec-b"][0]
    assert f"starting Ray at {cluster.address} ...\nrunning on Ray " in capsys.readouterr().err
    methods = "full,adaptive-soft-3+3"
    assert main(["sweep", *QUICK, "--seeds", "0-1", "--methods", methods, "--out", str(tmp_path / "sweep"),
                 "--ray", cluster.address]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["evaluate", *QUICK, "--seed", "0", "--json"]) == 0
    evaluated = json.loads(capsys.readouterr().out)
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
    rows = json.loads((tmp_path / "sweep" / "sweep.json").read_text())["rows"]
    for row in rows[:2]:
        assert row["seed"] == 0
        for key, value in evaluated[row["method"]].items():
            if key != "fps":
                assert row[key] == value, key  # to the last digit
    assert not ray.is_initialized()
