"""``handik bench``: speed measurements, each a thin layer over a library function."""

from __future__ import annotations

import json
import os
import sys

import click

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

    from handik.synergy.benchmark import BATCH_BUDGET_S, bench_pca

    results = bench_pca(sizes=sizes_n, repeats=repeats)
    if as_json:
        click.echo(json.dumps([{"backend": r.backend, "n": r.n, "us_per_update": r.us_per_update} for r in results]))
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
