"""The ``robosched`` console script and ``python -m robosched``.

Why a module apart from :mod:`robosched.cli`: importing the command line (typer, rich,
the command modules) takes a few hundred milliseconds, longer on a slow disk, and a
Ctrl-C in that window is raised before :func:`robosched.cli.main` can catch it. This
module imports nothing heavy, so an interrupt during start-up gets the same one line and
exit status 130 as one anywhere else, never a traceback.
"""

from __future__ import annotations

import sys

INTERRUPTED = 130  # the shell's exit status for SIGINT


def main() -> None:
    """Import the command line, then run it; a Ctrl-C while importing exits 130."""
    try:
        from robosched.cli import main as run
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        raise SystemExit(INTERRUPTED) from None
    run()


__all__ = ["main"]
