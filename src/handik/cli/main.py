"""The ``handik`` command: a thin layer over library functions.

Subcommands import their heavy modules lazily, so ``handik --help`` stays quick. Known
errors (bad input files or values) become one line on stderr and exit status 2.
"""

from __future__ import annotations

import sys

import click

from handik import __version__

EXIT_BAD_INPUT = 2


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="handik")
def cli() -> None:
    """Track a bare hand's full articulation from a depth camera, on a CPU.

    handik fits a 26-DoF capsule hand model to depth data by inverse kinematics inside an
    online-adaptive synergy subspace (Schröder & Botsch 2014).
    """


@cli.command()
@click.option("--trials", default=20, show_default=True, help="Random poses to fit.")
@click.option("--points", default=1000, show_default=True, help="Surface points sampled per pose.")
@click.option("--start-error-deg", default=15.0, show_default=True, help="Start offset of every joint angle.")
@click.option("--start-offset-m", default=0.02, show_default=True, help="Start offset of the wrist position.")
@click.option("--seed", default=0, show_default=True, help="Random seed.")
def demo(trials: int, points: int, start_error_deg: float, start_offset_m: float, seed: int) -> None:
    """Fit the hand to points sampled on random ground-truth poses and print the errors.

    (The full demo, tracking synthetic depth sequences with every method of the paper, comes
    with the tracker.)
    """
    from handik.cli.demo import run_fitting_demo

    run_fitting_demo(trials, points, start_error_deg, start_offset_m, seed)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    try:
        cli.main(args=argv, prog_name="handik", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return exc.exit_code
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except click.exceptions.Abort:
        click.echo("handik: aborted", err=True)
        return 130
    except (ValueError, OSError) as exc:
        click.echo(f"handik: error: {exc}", err=True)
        return EXIT_BAD_INPUT
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
