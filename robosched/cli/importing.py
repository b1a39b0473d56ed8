"""The ``import`` command: an instance in a peer format (ScheduleNet, JSSP, Bilge-Ulusoy) as robosched's JSON."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from robosched.errors import InputError
from robosched.textsafe import terminal


def import_(
    format: Annotated[str, typer.Argument(help="Peer format: schedulenet, jssp or bilge-ulusoy.")],
    path: Annotated[
        str,
        typer.Argument(
            help="schedulenet: the four files' common prefix (e.g. .../00374); jssp: the instance file; "
            "bilge-ulusoy: the benchmark file jobsets_and_layouts.txt."
        ),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Instance file (JSON) to write.")],
    instance: Annotated[
        str | None,
        typer.Option(help="bilge-ulusoy only, required: EXij = job set i (1..10) with layout j (1..4), e.g. EX11."),
    ] = None,
    return_to_end: Annotated[
        bool, typer.Option("--return-to-end", help="bilge-ulusoy only: jobs must be carried back to L/U.")
    ] = False,
) -> None:
    """Convert an instance from a peer format.

    Writes robosched's JSON.

    \b
    Examples:
      robosched import schedulenet ../shared/benchmarks/schedulenet-r5t17-00374/00374 --out 00374.json
      robosched import jssp ../shared/benchmarks/jssp/ft06.txt --out ft06.json
      robosched import bilge-ulusoy ../shared/benchmarks/bilge-ulusoy/jobsets_and_layouts.txt \\
          --instance EX11 --out ex11.json
    """
    from robosched.importers import FORMATS
    from robosched.io import check_writable, save_problem

    check_writable(out, "--out", "instance.json")
    if format not in FORMATS:
        raise InputError("FORMAT", f"unknown format {format!r} (one of {', '.join(FORMATS)})")
    if format == "bilge-ulusoy":
        if instance is None:  # no silent default: the file holds 40 instances
            from robosched.importers.bilge_ulusoy import INSTANCE_CHOICES

            raise InputError("--instance", f"bilge-ulusoy needs one instance: {INSTANCE_CHOICES}")
        problem = FORMATS[format](path, instance=instance, return_to_end=return_to_end)
    else:
        if instance is not None or return_to_end:
            raise InputError("--instance", "--instance and --return-to-end apply to bilge-ulusoy only")
        problem = FORMATS[format](path)
    save_problem(problem, out)
    typer.echo(f"{out}: {problem.kind} instance {terminal(repr(problem.name))}")


def register(app: typer.Typer) -> None:
    """Add ``import`` to ``app`` (``import_`` in Python, where ``import`` is a keyword)."""
    app.command("import")(import_)
