"""``handik bench``: speed measurements, each a thin layer over a library function."""

from __future__ import annotations

import os
import sys

import click

from handik.files import dumps_json

BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


@click.group()
def bench() -> None:
    """Measure the speed of handik's kernels on this machine."""


@bench.command()
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list of {backend, n, us_per_update}.")
@click.option(
    "--repeats",
    default=2000,
    show_default=True,
    type=click.IntRange(min=1),
    help="Timed updates per backend and buffer size (the O(N) backends stop after about 1 s each).",
)
@click.option(
    "--sizes",
    default="100,500,1000,10000",
    show_default=True,
    help="Buffer sizes N, comma-separated.",
)
@click.option(
    "--blas-threads",
    default=1,
    show_default=True,
    type=click.IntRange(min=0),
    help="BLAS threads for the O(N) backends (0: the library's default). Takes effect only if NumPy "
    "is not loaded yet; on a busy machine a multi-threaded BLAS stalls for milliseconds on these small matrices.",
)
def pca(as_json: bool, repeats: int, sizes: str, blas_threads: int) -> None:
    """Paper Table 1: microseconds per corrective-matrix update (one sample pushed + new C),
    median over many updates, for every backend and buffer size, all in this run."""
    try:
        sizes_n = tuple(int(s) for s in sizes.split(","))
    except ValueError:
        raise click.BadParameter(f"expected comma-separated integers, got {sizes!r}", param_hint="--sizes") from None
    if min(sizes_n) < 1:
        raise click.BadParameter("buffer sizes must be at least 1", param_hint="--sizes")

    if "numpy" in sys.modules:
        threads = "as NumPy loaded them"
    elif blas_threads:
        threads = str(blas_threads)
        for name in BLAS_THREAD_VARIABLES:
            os.environ[name] = threads
    else:
        threads = "library default"

    from handik.bench.pca import BATCH_BUDGET_S, bench_pca

    results = bench_pca(sizes=sizes_n, repeats=repeats,
                        progress=None if as_json else lambda b: click.echo(f"  timing {b} ...", err=True))  # fmt: skip
    if as_json:
        click.echo(dumps_json([{"backend": r.backend, "n": r.n, "us_per_update": r.us_per_update} for r in results]))
        return
    backends = list(dict.fromkeys(r.backend for r in results))
    cell = {(r.backend, r.n): r for r in results}
    click.echo("Corrective-matrix update (one sample pushed + new C), microseconds, median; l = 3, d = 3")
    click.echo(f"{'backend':<12}" + "".join(f"{f'N = {n}':>13}" for n in sizes_n))
    for b in backends:
        click.echo(f"{b:<12}" + "".join(f"{cell[b, n].us_per_update:13.1f}" for n in sizes_n))
    fewer = [f"{r.backend} N={r.n}: {r.updates}" for r in results if r.updates < repeats]
    note = f"Median of {repeats} updates per cell"
    if fewer:
        note += f"; fewer where one O(N) update is slow (about {BATCH_BUDGET_S:g} s per cell): " + ", ".join(fewer)
    click.echo(f"\n{note}. BLAS threads: {threads}.")


def _resolution(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise click.BadParameter(f"expected WIDTHxHEIGHT such as 320x240, got {text!r}") from None
    if width < 16 or height < 16:
        raise click.BadParameter(f"resolution {text!r} is too small")
    return width, height


@bench.command()
@click.option("--json", "as_json", is_flag=True,
              help="Print a JSON list of {fps, ms_per_stage, k, method, resolution, backend, ...}.")  # fmt: skip
@click.option(
    "--methods", default="full,pca,pca-refine,adaptive,adaptive-soft", show_default=True, help="Comma-separated."
)
@click.option("--k", "ks", default="256,512,1024", show_default=True, help="Target points per frame, comma-separated.")
@click.option("--resolutions", default="320x240,640x480", show_default=True, help="Comma-separated.")
@click.option("--backends", default="fast,reference", show_default=True,
              help="fast (compiled kernels), reference (the NumPy/SciPy specifications), or both.")  # fmt: skip
@click.option("--frames", default=300, show_default=True, type=click.IntRange(min=2), help="Timed frames per run.")
@click.option("--reference-frames", default=None, type=click.IntRange(min=2),
              help="Timed frames on the reference backend (default: --frames; it is about 40x slower).")  # fmt: skip
@click.option("--warmup", default=10, show_default=True, type=click.IntRange(min=0), help="Untimed frames first.")
@click.option("--threads", type=click.Choice(["auto", "1", "2"]), default="auto", show_default=True,
              help="1: one core; 2: segment the next frame on a second core (a worker process) while tracking the "
                   "current one; auto: 2 where this process has two cores or more (as handik track).")  # fmt: skip
@click.option("--monitor", "monitors", default="on,off", show_default=True,
              help="The fit monitor on, off, or both (each in the same run).")  # fmt: skip
@click.option("--working-width", default=0, show_default=True, type=click.IntRange(min=0),
              help="Segment wider images on every f-th pixel, f = width // N (0: full resolution).")  # fmt: skip
def track(as_json, methods, ks, resolutions, backends, frames, reference_frames, warmup, threads, monitors,
          working_width) -> None:  # fmt: skip
    """Frames per second and milliseconds per stage of the whole tracking pipeline, on the fast
    and the reference backend in the same run (the benchmark scenario, rendered with noise)."""
    from handik.bench.track import METHOD_CONFIGS, bench_track

    method_list = [m for m in methods.split(",") if m]
    unknown = [m for m in method_list if m not in METHOD_CONFIGS]
    if unknown:
        raise click.BadParameter(f"unknown method {unknown[0]!r}; choose from {', '.join(METHOD_CONFIGS)}",
                                 param_hint="--methods")  # fmt: skip
    backend_list = [b for b in backends.split(",") if b]
    if not backend_list or any(b not in ("fast", "reference") for b in backend_list):
        raise click.BadParameter(f"expected fast and/or reference, got {backends!r}", param_hint="--backends")
    try:
        k_list = [int(k) for k in ks.split(",")]
    except ValueError:
        raise click.BadParameter(f"expected comma-separated integers, got {ks!r}", param_hint="--k") from None
    res_list = [_resolution(r) for r in resolutions.split(",")]
    monitor_list = [m for m in monitors.split(",") if m]
    if not monitor_list or any(m not in ("on", "off") for m in monitor_list):
        raise click.BadParameter(f"expected on and/or off, got {monitors!r}", param_hint="--monitor")

    def progress(label: str) -> None:
        click.echo(f"  {label} ...", err=True)

    from handik.run.warmup import compile_kernels
    from handik.tracker.pipeline import auto_threads

    threads = auto_threads() if threads == "auto" else int(threads)
    compile_kernels(lambda text: click.echo(text, err=True))  # a first run: out of the timed frames too

    results = bench_track(method_list, k_list, res_list, backend_list, frames, reference_frames, warmup, threads,
                          [m == "on" for m in monitor_list], None if as_json else progress, working_width)  # fmt: skip
    if as_json:
        click.echo(dumps_json([r.to_dict() for r in results]))
        return
    from handik.bench.track import TRACKER_STAGES
    from handik.solve.lm import STAGES

    width_note = f", segmented at working width {working_width}" if working_width else ""
    click.echo(f"Tracking speed on {_machine()}, {threads} thread(s){width_note}; median over {frames} frames after "
               f"{warmup}")  # fmt: skip
    header = f"{'method':<11}{'k':>5} {'resolution':>10} {'backend':>9} {'monitor':>8} {'fps':>8} " + "".join(
        f"{s:>11}" for s in TRACKER_STAGES
    ) + "  | IK: " + " ".join(f"{s:>16}" for s in STAGES)  # fmt: skip
    click.echo(header)
    fast = {(r.method, r.k, r.resolution, r.monitor): r for r in results if r.backend == "fast"}
    for r in results:
        row = (
            f"{r.method:<11}{r.k:>5} {r.resolution:>10} {r.backend:>9} {'on' if r.monitor else 'off':>8} {r.fps:8.1f} "
        )
        row += "".join(f"{r.ms_per_stage[s]:11.3f}" for s in TRACKER_STAGES) + "  |     "
        row += " ".join(f"{r.ms_per_stage[s]:16.3f}" for s in STAGES)
        click.echo(row)
    ratios = [
        f"{r.method} k={r.k} {r.resolution}: {fast[r.method, r.k, r.resolution, r.monitor].fps / r.fps:.1f}x"
        for r in results
        if r.backend == "reference" and (r.method, r.k, r.resolution, r.monitor) in fast
    ]
    if ratios:
        click.echo("\nFast / reference: " + ", ".join(ratios))
    off = {(r.method, r.k, r.resolution, r.backend): r for r in results if not r.monitor}
    costs = [
        f"{r.method} k={r.k} {r.resolution} {r.backend}: {r.ms_per_frame - o.ms_per_frame:+.2f} ms/frame "
        f"({r.searched_frames} of {r.frames + 1} frames not ok)"
        for r in results
        if r.monitor and (o := off.get((r.method, r.k, r.resolution, r.backend))) is not None
    ]
    if costs:
        click.echo("\nThe fit monitor costs: " + ", ".join(costs))
    click.echo("Stages in ms (median per frame); IK stages: mean per frame from an instrumented pass.")


@bench.command()
@click.option("--json", "as_json", is_flag=True, help="Print a JSON list of {kernel, us, calls}.")
@click.option("--k", "ks", default="256,512,1024", show_default=True, help="Target points, comma-separated.")
@click.option("--repeats", default=200, show_default=True, type=click.IntRange(min=1), help="Timed calls per kernel.")
def kernels(as_json: bool, ks: str, repeats: int) -> None:
    """Median microseconds of each numerical kernel beside its NumPy specification (forward
    kinematics, closest points, normal equations) and of one IK fit."""
    try:
        k_list = [int(k) for k in ks.split(",")]
    except ValueError:
        raise click.BadParameter(f"expected comma-separated integers, got {ks!r}", param_hint="--k") from None
    if min(k_list) < 1:
        raise click.BadParameter("target points must be at least 1", param_hint="--k")
    from handik.bench.kernels import bench_kernels
    from handik.run.warmup import compile_kernels

    compile_kernels(lambda text: click.echo(text, err=True))  # a first run: a step of its own
    if not as_json:
        click.echo("  timing the kernels ...", err=True)
    results = bench_kernels(k_list, repeats)
    if as_json:
        click.echo(dumps_json([{"kernel": r.kernel, "us": r.us, "calls": r.calls} for r in results]))
        return
    click.echo(f"Kernel timings on {_machine()}; median over {repeats} calls (the IK fit: over {results[-1].calls})")
    click.echo(f"{'kernel':<52} {'median':>14}")
    for r in results:
        value = f"{r.us / 1e3:10.2f} ms" if r.us >= 1e4 else f"{r.us:10.1f} us"
        click.echo(f"{r.kernel:<52} {value:>14}")


def _machine() -> str:
    import platform

    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return f"{line.split(':', 1)[1].strip()}, {os.cpu_count()} cores"
    except OSError:
        pass
    return f"{platform.machine()}, {os.cpu_count()} cores"
