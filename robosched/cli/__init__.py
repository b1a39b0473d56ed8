"""The ``robosched`` command line (typer + rich).

The app and its entry point; each command lives in a module of its own in this package
(``generate``, ``import``, ``info``, ``validate``, ``solve``, ``adapt``, ``methods``,
``schema``, and ``report``, ``simulate`` and ``train`` where their dependencies import).

Error contract: any bad input (:class:`~robosched.errors.InputError`) becomes ONE line on
stderr, ``robosched: error: <file>: <field>: <message>``, and exit code 2, with no
traceback and no output file: every command computes everything first and writes last
(atomically). ``validate`` exits 0 for a feasible schedule and 1 with every violation (and
every false claim of a result file: objective, bound, status, metrics).
Ctrl-C during ``solve``/``adapt`` asks the solver to stop (a second one aborts), writes
the best result so far and exits 130; anywhere else it exits 130 with one line.
Heavy modules (solvers, torch, matplotlib) are imported only by the commands that use them.
"""

from __future__ import annotations

import contextlib
import importlib
import signal
import sys
import threading
from typing import Annotated

import typer

from robosched.cli import adapt, generate, importing, info, methods, schema, solve, validate
from robosched.cli.common import error_line, exit_interrupted, on_sigterm, swallowed_interrupt
from robosched.errors import InputError

app = typer.Typer(
    name="robosched",
    help=(
        "Optimisation-first scheduling for teams of robots. Three problem kinds: temporal "
        "(ScheduleNet STN scheduling), coalition (heterogeneous robots, subteams, failures) and "
        "transport (job shop with transport robots). Try:\n\n"
        "  robosched info instances/temporal/schedulenet-00374.json\n\n"
        "  robosched solve instances/temporal/schedulenet-00374.json --method cpsat --time-limit 10"
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},  # every command and group inherits both
)




def _print_version(value: bool) -> None:
    if value:
        from robosched import __version__

        typer.echo(f"robosched {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", is_eager=True, callback=_print_version, help="Print the version and exit.")
    ] = False,
) -> None:
    """The group's options (``--version``); each command does the work."""


for _command in (generate, importing, info, validate, solve, adapt, methods, schema):
    _command.register(app)

# The heavier commands register only where their modules import: a missing optional
# dependency (or a module blocked to time the start-up) leaves the rest of the CLI working.
for _mod in ("robosched.cli.report", "robosched.cli.simulate", "robosched.cli.train"):
    with contextlib.suppress(ModuleNotFoundError):
        importlib.import_module(_mod).register(app)


def main(argv: list[str] | None = None) -> None:
    """Console entry point: runs the app; bad input -> one line on stderr, exit 2."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, on_sigterm)
    try:
        app(args=argv, prog_name="robosched")
    except (InputError, OSError) as exc:  # bad input, or an output path that cannot be written
        sys.stderr.write(error_line(exc))
        sys.exit(2)
    except KeyboardInterrupt:  # Ctrl-C or SIGTERM outside a solve: one line, no traceback
        exit_interrupted()
    except SystemExit as exc:
        if swallowed_interrupt(exc):  # typer turned the Ctrl-C (or SIGTERM) into a silent exit 130
            exit_interrupted()
        raise
