"""The ``schema`` command: the JSON Schema of a kind's instance file, for editors and other tools."""

from __future__ import annotations

import json
from typing import Annotated

import typer


def schema(kind: Annotated[str, typer.Argument(help="Problem kind: temporal, coalition or transport.")]) -> None:
    """Print the JSON Schema of a kind's instance file.

    Draft 2020-12: the fields, their types and the supported magnitudes. What refers to
    other fields (known ids, cycles, the horizon) is checked by robosched when it loads the
    file.

    \b
    Example:
      robosched schema temporal > temporal.schema.json
    """
    from robosched.problems.schema import schema as of_kind

    typer.echo(json.dumps(of_kind(kind), indent=2))


def register(app: typer.Typer) -> None:
    """Add ``schema`` to ``app``."""
    app.command()(schema)
