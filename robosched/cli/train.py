"""The ``train`` group: one command per learned policy (temporal, coalition, transport).

Each command's module imports its training code only when it runs, so registering the
group costs no torch import.
"""

from __future__ import annotations

import typer

from robosched.errors import InputError

DEFAULT_CACHE = ".robosched-cache/experts"


def jobs_option(jobs: int | None, workers: int | None, default: int = 2) -> int:
    """The train commands' parallelism: ``--jobs``/``-j``, named as ``report``'s; ``--workers``,
    the old name, still works (hidden from the help), but not both at once."""
    if jobs is not None and workers is not None:
        raise InputError("--workers", "is the old name of --jobs; give only --jobs")
    return next((n for n in (jobs, workers) if n is not None), default)


def register(app: typer.Typer) -> None:
    """Add the ``train`` group to ``app`` (or reuse one registered already) with its commands."""
    group = next(
        (g.typer_instance for g in app.registered_groups if g.name == "train" and g.typer_instance is not None), None
    )
    if group is None:
        group = typer.Typer(help="Train learned policies.", no_args_is_help=True)
        app.add_typer(group, name="train")

    from robosched.cli import train_coalition, train_temporal, train_transport

    train_coalition.register(group)  # ``train coalition`` (DBGM)
    train_transport.register(group)  # ``train transport`` (DQN)
    train_temporal.register(group)  # ``train temporal-distill`` and ``train temporal`` (RoboGNN)
