"""``handik batch track``: many recordings, one task each, into one folder.

The folder ``--out DIR`` holds:

- ``DIR/NAME/track.csv``: the recording's per-frame results, as ``handik track --out`` writes
  them (the same bytes: one :func:`track_recording` runs :func:`handik.run.track.track_source`
  with the settings ``handik track`` makes from the same options);
- ``DIR/NAME/summary.json``, as ``handik track --summary`` writes it (and, with ``keypoints`` and
  ``bvh``, ``keypoints.csv`` and ``motion.bvh``);
- ``DIR/batch.json``: the settings, and which input each NAME is (a re-run must agree);
- ``DIR/summary.csv`` and ``DIR/summary.json``: one row per input of the run (:data:`COLUMNS`).

NAME is the recording's file or folder name without its suffix. A recording's folder is
written beside its place (``.NAME.partial-XXXX``) and moved in when it is complete, so
``DIR/NAME`` exists only whole: a re-run skips it (nothing is recomputed), and a task killed
half-way leaves only its partial folder, which the next run of the batch removes (the command
holds ``DIR`` locked, so no other handik run writes into it meanwhile). A recording that fails
leaves nothing but its row: a re-run tries it again.
"""

from __future__ import annotations

import glob
import re
import shutil
import signal
import time
from collections.abc import Callable, Iterable, Sequence
from contextlib import closing
from dataclasses import asdict, dataclass, field
from pathlib import Path

from handik.batch.engine import LocalEngine, Outcome, RayEngine, Task
from handik.batch.table import write_table
from handik.files import read_json, write_json_atomic
from handik.hand.model import HandModel
from handik.outputs import OutputError, staged_folder
from handik.run.sinks import BVHSink
from handik.run.track import track_source, tracker_config
from handik.sensor.frames import REALSENSE_SCHEME
from handik.sensor.recording import INTRINSICS
from handik.sensor.sources import REALSENSE_SUFFIXES, open_source
from handik.stop import Stopped, one_of_many
from handik.synergy.pca import SynergyModel
from handik.tracker import TrackerConfig

TRACK_CSV, SUMMARY, KEYPOINTS, BVH = "track.csv", "summary.json", "keypoints.csv", "motion.bvh"
MANIFEST, TABLE_CSV, TABLE_JSON = "batch.json", "summary.csv", "summary.json"
OUTPUT_FILES = (MANIFEST, TABLE_CSV, TABLE_JSON)  # what the batch writes at the top of DIR
RECORDING_SUFFIXES = (".npz", *REALSENSE_SUFFIXES)
# the columns of the summary table: status is ok, failed or "not run" (the batch was stopped first)
COLUMNS = ("name", "input", "status", "resumed", "reason", "frames", "frames_with_hand", "fps", "constraint_error_mm",
           "joint_error_deg", "joint_position_error_mm", "hand_scale", "seconds")  # fmt: skip
_LEFTOVER = re.compile(r"^\..+\.(partial|old)-[0-9a-f]{8}$")  # what outputs.staged_folder leaves when killed


@dataclass(frozen=True)
class TrackSettings:
    """What ``handik batch track`` applies to every recording: ``handik track``'s options.

    Attributes
    ----------
    method, components, correctives, points, reinitialise, hand_scale, calibrate_frames, reacquire,
    monitor, search_every, finger_search, working_width, held, hand
        The tracker's settings, as :func:`handik.run.track.tracker_config` takes them.
    init : {"auto", "ground-truth", "automatic"}
    max_frames : int or None
    hand_model, synergy_model : str or None
        Absolute paths of a hand model JSON and a synergy model ``.npz`` (None: the defaults).
    keypoints, bvh : bool
        Also write ``keypoints.csv`` (21 keypoints per frame) and ``motion.bvh``.
    fps : float or None
        The BVH's frame rate (None: the source's own, else 30).
    """

    method: str = "adaptive-soft"
    components: int | None = None
    correctives: int = 3
    points: int = 256
    init: str = "auto"
    max_frames: int | None = None
    monitor: bool = True
    search_every: int = 0
    finger_search: int = 0
    working_width: int = 0
    held: bool = True
    reinitialise: bool = True
    reacquire: bool = True
    hand_scale: float | None = None
    calibrate_frames: int = 0
    hand: str | None = None
    hand_model: str | None = None
    synergy_model: str | None = None
    keypoints: bool = False
    bvh: bool = False
    fps: float | None = None

    def config(self) -> TrackerConfig:
        """The tracker's settings (``ValueError`` for a combination the tracker refuses)."""
        return tracker_config(self.method, self.components, self.correctives, self.points,
                              reinitialise=self.reinitialise, hand_scale=self.hand_scale,
                              calibrate_frames=self.calibrate_frames, reacquire=self.reacquire, monitor=self.monitor,
                              search_every=self.search_every, working_width=self.working_width,
                              hand=self.hand, finger_search=self.finger_search, held=self.held)  # fmt: skip

    @property
    def files(self) -> tuple[str, ...]:
        """The files of a recording's folder (the summary, written last, at the end)."""
        return (TRACK_CSV, *((KEYPOINTS,) if self.keypoints else ()), *((BVH,) if self.bvh else ()), SUMMARY)


def track_recording(source: str, folder: str, settings: TrackSettings,
                    progress: Callable[[int, int | None], None] | None = None) -> dict:  # fmt: skip
    """Track the recording ``source`` into the folder ``folder`` as ``handik track`` would
    (one task of a batch; a worker runs it).

    ``folder`` is written whole (:func:`handik.outputs.staged_folder`): on any error, or a stop,
    it is left as it was. A source that stops delivering before its end (a truncated
    RealSense recording) is an error here (``OSError``), not a shorter result.

    Parameters
    ----------
    source : str
        A recording folder, ``.npz`` depth stack or RealSense ``.bag``/``.db3``.
    folder : str
        Where ``settings.files`` go.
    progress : callable, optional
        ``progress(done, total)`` after each frame (see :func:`track_source`).

    Returns
    -------
    dict
        The summary (``summary.json``): frames, fps, errors, ``seconds``.
    """
    # track_source holds stop signals back once its last frame is done (finishing), for its summary:
    # here only until this recording's folder is whole, so that a stop ends the batch there
    with one_of_many():
        return _track_recording(source, folder, settings, progress)


def _track_recording(source: str, folder: str, settings: TrackSettings, progress) -> dict:
    started = time.perf_counter()
    model = HandModel.load_json(settings.hand_model) if settings.hand_model is not None else HandModel.default()
    synergy = SynergyModel.load(settings.synergy_model) if settings.synergy_model is not None else None
    config = settings.config()
    frames = open_source(source)
    try:
        with staged_folder(folder) as staging:
            sinks = [BVHSink(staging / BVH, model, 1.0 / (settings.fps or frames.fps or 30.0))] if settings.bvh else []
            run = track_source(frames, staging / TRACK_CSV, config, model=model, synergy=synergy, init=settings.init,
                               keypoints_csv=staging / KEYPOINTS if settings.keypoints else None,
                               max_frames=settings.max_frames, sinks=sinks, progress=progress)  # fmt: skip
            if run.interrupted:  # the folder is not kept: the batch stops, a re-run redoes this one
                raise Stopped(getattr(signal, run.stop_signal))
            if run.source_error is not None:
                raise OSError(f"{frames.name}: stopped after {len(run.results)} frames: {run.source_error}")
            info = run.summary()
            info["seconds"] = time.perf_counter() - started
            write_json_atomic(staging / SUMMARY, info)
    finally:
        frames.close()
    return info


@dataclass(frozen=True)
class Recording:
    """One input of a batch: its output ``name`` (a folder of ``--out``) and its ``path``."""

    name: str
    path: Path


def _is_recording(path: Path) -> bool:
    if path.is_dir():
        return (path / INTRINSICS).exists() or len(list(path.glob("*.db3"))) == 1  # (a ROS 2 bag folder)
    return path.suffix.lower() in RECORDING_SUFFIXES


def _name(path: Path) -> str:
    name = path.stem if path.suffix.lower() in RECORDING_SUFFIXES else path.name
    return name.lstrip(".") or "recording"


def find_recordings(specs: Iterable[str | Path]) -> list[Recording]:
    """The recordings ``specs`` name, each with its output name.

    A spec is a recording (a folder, ``.npz``, ``.bag``, ``.db3``), a glob pattern (``"takes/*"``,
    expanded here, so quoting it works too), or a folder that is not a recording itself but
    holds recordings (each of them, in name order). A path that does not exist stays in the
    list: its task fails and says so, and the others run.

    Raises
    ------
    ValueError
        A live camera (``realsense://``), no recording at all, or two recordings with one name.
    """
    paths: list[Path] = []
    for spec in specs:
        text = str(spec)
        if text.startswith(REALSENSE_SCHEME):
            raise ValueError(f"{text}: a live camera is tracked by handik track; a batch tracks recordings")
        matches = [Path(m) for m in sorted(glob.glob(text))] if glob.has_magic(text) else [Path(text)]
        for path in matches:
            if path.is_dir() and not _is_recording(path):
                inside = sorted(p for p in path.iterdir() if not p.name.startswith(".") and _is_recording(p))
                paths += inside or [path]  # (a folder without any: its task says what it lacks)
            else:
                paths.append(path)
    recordings: dict[str, Recording] = {}
    seen: set[Path] = set()
    for path in paths:
        resolved = path.resolve()
        if resolved in seen:  # named twice (a path and a glob): tracked once
            continue
        seen.add(resolved)
        name = _name(path)
        if name in OUTPUT_FILES:
            raise ValueError(f"{path}: a recording may not be named {name} (the batch's own file)")
        if name in recordings:
            raise ValueError(f"{recordings[name].path} and {path} would both be written to {name}/; "
                             "rename one, or track them in two batches")  # fmt: skip
        recordings[name] = Recording(name, path)
    if not recordings:
        raise ValueError(f"no recording matches {' '.join(map(str, specs))}")
    return list(recordings.values())


@dataclass
class BatchRun:
    """Results of :func:`track_batch`.

    Attributes
    ----------
    rows : list of dict
        One per recording, in input order (:data:`COLUMNS`).
    outcomes : list of Outcome
        The tasks run now, in the order they ended (the resumed recordings ran none).
    interrupted : bool
        Ctrl-C (or SIGTERM, SIGHUP) stopped the batch; the recordings not finished are "not run".
    """

    rows: list[dict] = field(default_factory=list)
    outcomes: list[Outcome] = field(default_factory=list)
    interrupted: bool = False

    @property
    def failed(self) -> list[dict]:
        return [row for row in self.rows if row["status"] == "failed"]

    @property
    def resumed(self) -> list[dict]:
        return [row for row in self.rows if row["resumed"]]


def complete(folder: Path, settings: TrackSettings) -> dict | None:
    """The summary of a recording's folder that has every output of ``settings``, else None."""
    if not all((folder / name).is_file() for name in settings.files):
        return None
    try:
        return read_json(folder / SUMMARY, "summary")
    except ValueError:
        return None


def remove_leftovers(out: Path) -> list[Path]:
    """Remove the partial folders of killed tasks from ``out`` (names as
    :func:`handik.outputs.staged_folder` makes them); returns them."""
    leftovers = [p for p in out.iterdir() if _LEFTOVER.match(p.name) and p.is_dir() and not p.is_symlink()]
    for path in leftovers:
        shutil.rmtree(path, ignore_errors=True)
    return leftovers


def _settings_dict(settings: TrackSettings) -> dict:
    return asdict(settings)


def check_manifest(out: Path, settings: TrackSettings, recordings: Sequence[Recording]) -> None:
    """Refuse a batch into ``out`` that an earlier one wrote with other settings, or with
    another input under one of the names; then record this one's in ``batch.json``."""
    path = out / MANIFEST
    settings_now = _settings_dict(settings)
    inputs = {}
    if path.exists():
        before = read_json(path, "batch manifest")
        if not isinstance(before, dict) or not isinstance(before.get("recordings"), dict):
            raise OutputError(f"{path}: not a handik batch manifest; choose another --out")
        old = before.get("settings", {})
        changed = [
            f"{key} {old.get(key)!r}, now {value!r}" for key, value in settings_now.items() if old.get(key) != value
        ]
        if changed:
            raise OutputError(f"{out} holds a batch tracked with other settings ({'; '.join(changed)}); "
                              "choose another --out")  # fmt: skip
        inputs = dict(before["recordings"])
    for rec in recordings:
        given = str(rec.path.resolve())
        if inputs.get(rec.name, given) != given:
            raise OutputError(f"{out / rec.name} holds the results of {inputs[rec.name]}, not of {rec.path}; "
                              "choose another --out")  # fmt: skip
        inputs[rec.name] = given
    write_json_atomic(path, {"settings": settings_now, "recordings": inputs})


def _row(rec: Recording, info: dict | None, *, status: str, resumed: bool = False, reason: str = "") -> dict:
    row = {"name": rec.name, "input": str(rec.path), "status": status, "resumed": resumed, "reason": reason}
    for key in COLUMNS[5:]:
        row[key] = (info or {}).get(key)
    return row


@dataclass
class BatchPlan:
    """What a batch is to do (:func:`plan_batch`): the ``tasks`` to run, and the ``rows`` of the
    recordings complete before (by name)."""

    recordings: list[Recording]
    out: Path
    settings: TrackSettings
    tasks: list[Task]
    rows: dict[str, dict]


def plan_batch(
    recordings: Sequence[Recording],
    out: str | Path,
    settings: TrackSettings,
    task: Callable[..., dict] = track_recording,
) -> BatchPlan:
    """Check a batch of ``recordings`` into the folder ``out`` (module docstring), record it in
    ``batch.json``, remove the partial folders of killed tasks, and find the recordings whose
    outputs are complete (skipped).

    The caller has claimed ``out`` (:func:`handik.outputs.claim`).

    Parameters
    ----------
    task : callable
        ``task(source, folder, settings) -> summary``, a module-level function (default
        :func:`track_recording`; tests put a fault in front of it).

    Raises
    ------
    OutputError
        An input inside ``out``; ``out`` holds a batch of other settings, or another input
        under one of the names.
    ValueError
        Settings the tracker refuses.
    """
    out = Path(out)
    settings.config()  # a setting the tracker refuses: before anything runs
    for rec in recordings:
        if rec.path.resolve().is_relative_to(out.resolve()):
            raise OutputError(f"{rec.path} is inside --out {out}; handik never writes over or into its inputs")
    check_manifest(out, settings, recordings)
    remove_leftovers(out)
    plan = BatchPlan(list(recordings), out, settings, [], {})
    for rec in recordings:
        info = complete(out / rec.name, settings)
        if info is not None:
            plan.rows[rec.name] = _row(rec, info, status="ok", resumed=True)
        else:
            args = (str(rec.path.resolve()), str((out / rec.name).resolve()), settings)
            plan.tasks.append(Task(rec.name, str(rec.path), task, args))
    return plan


def track_batch(
    plan: BatchPlan,
    engine: LocalEngine | RayEngine | None,
    on_outcome: Callable[[Outcome], None] | None = None,
) -> BatchRun:
    """Run the tasks of ``plan`` on ``engine`` (None: there must be none to run), then write the
    summary table of every recording (also when stopped: the table lists what finished).

    Parameters
    ----------
    on_outcome : callable, optional
        Called with each task's :class:`Outcome` as it ends (progress).

    Raises
    ------
    KeyboardInterrupt
        After the summary table was written.
    """
    if engine is None and plan.tasks:
        raise ValueError("a batch with recordings to track needs an engine")
    run = BatchRun()
    rows = dict(plan.rows)
    by_name = {rec.name: rec for rec in plan.recordings}
    try:
        if plan.tasks:
            with closing(engine.run(plan.tasks)) as outcomes:
                for outcome in outcomes:
                    run.outcomes.append(outcome)
                    rec = by_name[outcome.task.key]
                    if outcome.ok:
                        rows[rec.name] = _row(rec, outcome.value, status="ok")
                    else:
                        rows[rec.name] = _row(rec, None, status="failed", reason=outcome.error)
                    if on_outcome is not None:
                        on_outcome(outcome)
    except KeyboardInterrupt:
        run.interrupted = True
        raise
    finally:
        remove_leftovers(plan.out)
        run.rows = [rows.get(rec.name) or _row(rec, None, status="not run") for rec in plan.recordings]
        write_table(plan.out / TABLE_CSV, plan.out / TABLE_JSON, run.rows, COLUMNS,
                    {"settings": _settings_dict(plan.settings), "engine": engine.description if engine else None,
                     "interrupted": run.interrupted})  # fmt: skip
    return run
