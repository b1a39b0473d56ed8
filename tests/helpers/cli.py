"""The command line run in this process, as tests call it (the console script's code path).

Why a helper: a ``typer`` command ends with ``SystemExit``; every CLI test needs its code
read back the same way, with or without what the command printed."""

from __future__ import annotations

import pytest

from robosched import cli


def exit_code(args: list[str]) -> int:
    """``robosched ARGS``'s exit code (0 where the command returns without exiting)."""
    try:
        cli.main(args)
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """``robosched ARGS``'s exit code, stdout and stderr."""
    code = exit_code(args)
    out, err = capsys.readouterr()
    return code, out, err
