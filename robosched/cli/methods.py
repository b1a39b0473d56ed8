"""The ``methods`` command: the registered methods per kind, their options, and whether each is installed."""

from __future__ import annotations

import importlib.util
from typing import Annotated

import typer

from robosched.cli.common import console, esc
from robosched.errors import InputError


def _available(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:
        return False


def methods(kind: Annotated[str | None, typer.Argument(help="Only this kind (temporal, coalition, transport).")] = None) -> None:
    """List the registered methods and their options.

    Per kind, with whether each is installed; every line comes from the method registry.
    """
    from robosched.methods.docs import default_text
    from robosched.methods.registry import specs
    from robosched.problems import KINDS

    if kind is not None and kind not in KINDS:
        raise InputError("KIND", f"unknown kind {kind!r} (one of {', '.join(KINDS)})")
    out = console()
    for k in [kind] if kind is not None else list(KINDS):
        out.print(f"{k} methods")
        for s in specs(k):
            note = "" if _available(s.module) else " (not installed)"
            out.print(f"  {esc(s.name)}{note}: {esc(s.doc)}")
            for o in s.options:
                out.print(f"    {esc(o.name)}={esc(default_text(o))}  ({esc(o.domain())}) {esc(o.doc)}")
            if s.passthrough is not None:
                out.print(f"    any other name: one of the {esc(s.passthrough)}, checked there")


def register(app: typer.Typer) -> None:
    """Add ``methods`` to ``app``."""
    app.command()(methods)
