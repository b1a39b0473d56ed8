"""The ``generate`` command: random instances from a paper's distribution, one file at a time."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

DEFAULT_PRESETS = {"temporal": "small-r5", "coalition": "6r-18t", "transport": "ifac-random"}


def preset_help() -> str:
    """``generate --preset``'s help, listed from the generators' registry so it cannot go stale."""
    from robosched.generators import PRESETS

    listed = "; ".join(f"{kind}: {', '.join(names)}" for kind, names in PRESETS.items())
    defaults = " / ".join(DEFAULT_PRESETS[kind] for kind in PRESETS)
    return f"Distribution preset ({listed}). Default: {defaults}."


def generate(
    kind: Annotated[str, typer.Argument(help="Problem kind: temporal, coalition or transport.")],
    out: Annotated[Path, typer.Option("--out", "-o", help="Directory to write <name>.json files into.")],
    preset: Annotated[str | None, typer.Option(help=preset_help())] = None,
    count: Annotated[int, typer.Option(help="How many instances.")] = 1,
    seed: Annotated[int, typer.Option(help="Random seed; the same seed gives the same files.")] = 0,
) -> None:
    """Generate random instances from a paper's distribution.

    Writes OUT/<preset>-NNNN.json, one file per instance (at most 100000), each as it is
    drawn; an interrupted run leaves the files printed so far, each complete.

    \b
    Example:
      robosched generate temporal --preset small-r5 --count 10 --seed 1 --out data/
    """
    from robosched.generators import iter_generate
    from robosched.io import check_out_dir, save_problem

    check_out_dir(out)
    problems = iter_generate(kind, preset or DEFAULT_PRESETS.get(kind, ""), count, seed)  # checks before any write
    for p in problems:  # one at a time: memory is one instance's, whatever the count
        path = out / f"{p.name}.json"
        save_problem(p, path)  # atomic: no half-written file
        typer.echo(str(path))


def register(app: typer.Typer) -> None:
    """Add ``generate`` to ``app``."""
    app.command()(generate)
