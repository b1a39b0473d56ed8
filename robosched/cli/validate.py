"""The ``validate`` command: the independent validator on a schedule, and a result file's claims checked."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from robosched.textsafe import terminal


def validate(
    instance: Annotated[Path, typer.Argument(help="Instance file (JSON).")],
    schedule: Annotated[Path, typer.Argument(help="Schedule file, or a result file from `robosched solve --out`.")],
) -> None:
    """Check a schedule, and a result file's claims.

    The kind's independent validator checks the schedule.

    A result file's status, objective, bound and metrics are checked too: the objective and
    metrics are recomputed from the schedule, the bound may not pass the objective,
    `optimal` needs objective == bound and `infeasible` holds no schedule.

    Exit 0: feasible and every claim holds (prints its metrics); 1: infeasible, one
    violation per line, or a false claim, one per line; 2: unreadable input.
    """
    from robosched.io import check_result_for, load_problem, load_schedule
    from robosched.validate import metrics
    from robosched.validate import validate as check
    from robosched.validate.claims import false_claims, unverifiable

    problem = load_problem(instance)
    sched, result = load_schedule(schedule)
    check_result_for(problem, result, schedule)
    claims = [] if result is None else false_claims(problem, result)
    if sched is None:
        status = result.status if result is not None else "unknown"
        typer.echo(f"no schedule in {schedule} (result status {status})")
        _echo_false_claims(claims, schedule)
        raise typer.Exit(1)
    violations = check(problem, sched)
    if violations:
        for v in violations:
            typer.echo(terminal(str(v).replace("\n", " ")))
        typer.echo(f"infeasible: {len(violations)} violation(s)", err=True)
        _echo_false_claims(claims, schedule)
        raise typer.Exit(1)
    if claims:
        _echo_false_claims(claims, schedule)
        raise typer.Exit(1)
    note = None if result is None else unverifiable(result)
    if note:
        typer.echo(note)
    m = metrics(problem, sched)
    typer.echo("feasible: " + ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in m.items()))


def _echo_false_claims(claims: list[str], path: Path) -> None:
    """Each false claim of a result file on a line of its own, then a count on stderr."""
    for claim in claims:
        typer.echo(f"false claim: {terminal(' '.join(claim.split()))}")
    if claims:
        typer.echo(f"{path}: {len(claims)} false claim(s)", err=True)


def register(app: typer.Typer) -> None:
    """Add ``validate`` to ``app``."""
    app.command()(validate)
