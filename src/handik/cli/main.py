"""The ``handik`` command: a thin layer over library functions.

Each subcommand lives in its own module, imported only when it runs (or when ``--help`` lists
it), so starting the CLI stays quick. Known errors (bad input files or values, outputs refused by
:mod:`handik.outputs`) become one line on stderr and exit status 2.
"""

from __future__ import annotations

import importlib
import sys

import click

from handik import __version__
from handik.stop import Stopped, raised_signal, stop_signals

EXIT_BAD_INPUT = 2

# name -> (module, attribute) of each subcommand
COMMANDS = {
    "batch": ("handik.cli.batch", "batch"),
    "bench": ("handik.cli.bench", "bench"),
    "calibrate": ("handik.cli.calibrate", "calibrate"),
    "demo": ("handik.cli.evaluate", "demo"),
    "evaluate": ("handik.cli.evaluate", "evaluate"),
    "fit-demo": ("handik.cli.demo", "demo"),
    "hand-model": ("handik.cli.hand_model", "hand_model"),
    "learn": ("handik.cli.learn", "learn"),
    "postures": ("handik.cli.postures", "postures"),
    "segment": ("handik.cli.segment", "segment"),
    "sweep": ("handik.cli.sweep", "sweep"),
    "synth": ("handik.cli.synth", "synth"),
    "track": ("handik.cli.track", "track"),
}


class LazyGroup(click.Group):
    """A click group whose subcommands are imported on first use."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name not in COMMANDS:
            return None
        module, attribute = COMMANDS[name]
        return getattr(importlib.import_module(module), attribute)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="handik")
def cli() -> None:
    """Track a bare hand's full articulation from a depth camera, on a CPU.

    handik fits a 26-DoF capsule hand model to depth data by inverse kinematics
    inside an online-adaptive synergy subspace (Schröder & Botsch 2014).
    """


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status.

    SIGINT (Ctrl-C), SIGTERM and SIGHUP end every command alike (:mod:`handik.stop`): the
    outputs are finished and the status is 128 + the signal's number (130, 143, 129)."""
    with stop_signals():
        try:
            cli.main(args=argv, prog_name="handik", standalone_mode=False)
        except click.exceptions.Exit as exc:
            return exc.exit_code
        except click.ClickException as exc:
            exc.show()
            return exc.exit_code
        except click.exceptions.Abort as exc:  # click's form of a KeyboardInterrupt
            stopped = exc.__cause__ if isinstance(exc.__cause__, Stopped) else None
            if stopped is None and raised_signal() is not None:  # a library raised its own KeyboardInterrupt
                stopped = Stopped(raised_signal())
            named = f" ({stopped.name})" if stopped is not None and stopped.name != "SIGINT" else ""
            click.echo(f"handik: aborted{named}", err=True)
            return 130 if stopped is None else stopped.exit_status
        except (ValueError, OSError) as exc:
            click.echo(f"handik: error: {exc}", err=True)
            return EXIT_BAD_INPUT
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
