"""The ``methods`` command: the registered methods per kind, and whether each is installed."""

from __future__ import annotations

import importlib.util
from typing import Annotated

import typer

from robosched.cli.common import console, esc
from robosched.errors import InputError


def methods(kind: Annotated[str | None, typer.Argument(help="Only this kind (temporal, coalition, transport).")] = None) -> None:
    """List the registered methods per kind.

    With whether each is installed.
    """
    from rich.table import Table

    from robosched.problems import KINDS
    from robosched.solve import METHODS

    if kind is not None and kind not in KINDS:
        raise InputError("KIND", f"unknown kind {kind!r} (one of {', '.join(KINDS)})")
    table = Table("kind", "method", "available", "module")
    for (k, m), target in METHODS.items():
        if kind is not None and k != kind:
            continue
        module = target.split(":")[0]
        try:
            available = importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:
            available = False
        table.add_row(esc(k), esc(m), "yes" if available else "no", esc(module))
    console().print(table)


def register(app: typer.Typer) -> None:
    """Add ``methods`` to ``app``."""
    app.command()(methods)
