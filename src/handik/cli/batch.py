"""``handik batch track``: many recordings, one task each, on Ray or in one local process."""

from __future__ import annotations

import time
from pathlib import Path

import click

from handik.cli.track import tracker_options

# --ray, --workers, --retries: how a batch runs (handik batch track, handik sweep)
ENGINE_OPTIONS = (
    click.option("--ray", "ray_address", default="local", show_default=True, metavar="local|auto|ADDRESS|off",
                 help="local: start Ray on this machine (with its cores); auto: join the running cluster "
                      "(RAY_ADDRESS, or this machine's); ADDRESS: join the cluster there; off: no Ray, one local "
                      'process (also what happens without the ray extra).'),
    click.option("--workers", type=click.IntRange(min=1),
                 help="At most N tasks at a time [default: one per CPU of the Ray cluster]."),
    click.option("--retries", default=3, show_default=True, type=click.IntRange(min=0),
                 help="Times a task runs again when its Ray worker dies (a task that fails is not retried)."),
)  # fmt: skip


def engine_options(command):
    """``command`` with :data:`ENGINE_OPTIONS`."""
    for option in reversed(ENGINE_OPTIONS):
        command = option(command)
    return command


def start_engine(ray_address: str, workers: int | None, retries: int):
    """The engine ``--ray`` names (:func:`handik.batch.engine.open_engine`), saying what it is
    on stderr (starting Ray takes seconds)."""
    from handik.batch.engine import open_engine

    if ray_address != "off":
        where = "on this machine" if ray_address == "local" else f"at {ray_address}"
        click.echo(f"starting Ray {where} ...", err=True)
    engine = open_engine(ray_address, workers, retries)
    click.echo(engine.note or f"running on {engine.description}", err=True)
    return engine


def run_tasks(tasks: list, run, engine_settings: tuple, stopped: str):
    """``run(engine, progress)`` on the engine of ``engine_settings`` (``--ray``, ``--workers``,
    ``--retries``; none where there is no task), closed after; on Ctrl-C (or a stop signal)
    ``stopped`` is said first."""
    engine = start_engine(*engine_settings) if tasks else None
    try:
        return run(engine, BatchProgress(len(tasks)))
    except KeyboardInterrupt:
        click.echo(stopped, err=True)
        raise
    finally:
        if engine is not None:
            engine.close()


def _clock(seconds: float) -> str:
    seconds = round(seconds)
    hours, rest = divmod(seconds, 3600)
    return f"{hours}:{rest // 60:02d}:{rest % 60:02d}" if hours else f"{rest // 60}:{rest % 60:02d}"


class BatchProgress:
    """One line on stderr per finished task: which, how it ended, the batch's counts and its ETA."""

    def __init__(self, total: int) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.started = time.perf_counter()

    def __call__(self, outcome) -> None:
        if outcome.ok:
            self.done += 1
            how = f"ok, {outcome.seconds:.1f} s"
        else:
            self.failed += 1
            how = f"FAILED: {outcome.error}"
        finished = self.done + self.failed
        left = self.total - finished
        eta = (time.perf_counter() - self.started) / finished * left
        counts = f"{self.done} done, {self.failed} failed" + (f", {left} to go, ETA {_clock(eta)}" if left else "")
        click.echo(f"[{finished}/{self.total}] {outcome.task.label}: {how} ({counts})", err=True)


@click.group()
def batch() -> None:
    """Many inputs at once, one task each: on Ray (this machine or a cluster) or in one process."""


@batch.command()
@click.argument("inputs", nargs=-1, required=True)
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Folder for one subfolder per recording and the summary table.")  # fmt: skip
@engine_options
@tracker_options
@click.option("--keypoints", is_flag=True, help="Also write each recording's 21 keypoints per frame (keypoints.csv).")
@click.option("--bvh", is_flag=True, help="Also write each recording's motion as BVH (motion.bvh).")
def track(inputs, out, ray_address, workers, retries, method, components, correctives, points, init, max_frames, fps,
          monitor, search_every, finger_search, working_width, held, reinitialise, reacquire, hand_scale,
          calibrate_frames, hand_model, synergy_model, hand, keypoints, bvh) -> None:  # fmt: skip
    """Track every recording of INPUTS into --out, one task per recording.

    INPUTS are recording folders, .npz depth stacks, RealSense .db3/.bag recordings, glob
    patterns ("takes/*", expanded here) and folders of recordings. Each recording NAME gets
    --out/NAME/track.csv and summary.json as handik track --out/--summary writes them (the
    same bytes for the CSV); --out/summary.csv and summary.json list every recording. A run
    again into the same --out skips the recordings whose outputs are complete and redoes the
    others (after a killed batch: nothing finished is recomputed or lost). A recording that
    fails is reported with its reason; the others finish; the exit status is then 2.
    """
    from handik.batch.track import OUTPUT_FILES, TrackSettings, find_recordings, plan_batch, track_batch
    from handik.outputs import claim, output_folder

    recordings = find_recordings(inputs)
    settings = TrackSettings(method=method, components=components, correctives=correctives, points=points, init=init,
                             max_frames=max_frames, monitor=monitor, search_every=search_every,
                             finger_search=finger_search, working_width=working_width, held=held,
                             reinitialise=reinitialise,
                             reacquire=reacquire,
                             hand_scale=hand_scale, calibrate_frames=calibrate_frames, hand=hand,
                             hand_model=str(hand_model.resolve()) if hand_model else None,
                             synergy_model=str(synergy_model.resolve()) if synergy_model else None,
                             keypoints=keypoints, bvh=bvh, fps=fps)  # fmt: skip
    settings.config()  # a combination the tracker refuses: before anything is written
    outputs = [output_folder("--out", out, OUTPUT_FILES)]
    inputs_read = [rec.path for rec in recordings] + [hand_model, synergy_model]
    click.get_current_context().with_resource(claim(outputs, inputs=inputs_read))

    started = time.perf_counter()
    plan = plan_batch(recordings, out, settings)
    before = f"; {len(plan.rows)} complete before, skipped" if plan.rows else ""
    click.echo(f"{len(recordings)} recordings into {out}{before}; {len(plan.tasks)} to track", err=True)
    run = run_tasks(plan.tasks, lambda engine, progress: track_batch(plan, engine, progress),
                    (ray_address, workers, retries), f"stopped; {out / 'summary.csv'} lists what finished, a run again "
                    "resumes")  # fmt: skip
    tracked = sum(1 for row in run.rows if row["status"] == "ok" and not row["resumed"])
    line = f"tracked {tracked} recordings in {time.perf_counter() - started:.0f} s"
    if run.resumed:
        line += f" ({len(run.resumed)} more complete before)"
    click.echo(f"{line}; per recording in {out}/NAME/, the table in {out / 'summary.csv'}")
    if run.failed:
        listed = "; ".join(f"{row['input']}: {row['reason']}" for row in run.failed[:3])
        more = f"; and {len(run.failed) - 3} more" if len(run.failed) > 3 else ""
        raise ValueError(f"{len(run.failed)} of {len(run.rows)} recordings failed: {listed}{more}")
