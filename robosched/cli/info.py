"""The ``info`` command: an instance's kind, sizes and constraint counts, read before solving it."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from robosched.cli.common import console, esc


def summary(problem: Any) -> list[tuple[str, str]]:
    """The (field, value) rows ``info`` prints for ``problem``, by kind."""
    rows: list[tuple[str, str]] = [("kind", problem.kind), ("name", problem.name)]
    if problem.kind == "temporal":
        durations = [d for t in problem.tasks for d in t.durations.values()]
        rows += [
            ("robots", f"{len(problem.robots)}: {', '.join(problem.robots)}"),
            ("tasks", str(len(problem.tasks))),
            ("durations", f"{min(durations)}..{max(durations)}"),
            ("deadlines", str(sum(t.deadline is not None for t in problem.tasks))),
            ("releases", str(sum(t.release is not None for t in problem.tasks))),
            ("waits", str(len(problem.waits))),
            ("stn edges", str(len(problem.stn_edges))),
            ("located tasks", str(sum(t.location is not None for t in problem.tasks))),
            (
                "proximity",
                "none"
                if problem.proximity is None
                else f"{problem.proximity.metric} <= {problem.proximity.threshold:g}: "
                f"{len(problem.conflicting_pairs())} pairs may not overlap",
            ),
        ]
    elif problem.kind == "coalition":
        # no single robot covers it (read from the robots: listing its teams can be exponential)
        needs_team = sum(not any(problem.team_covers((r.id,), t.id) for r in problem.robots) for t in problem.tasks)
        rows += [
            ("capabilities", ", ".join(problem.capabilities)),
            (
                "robots",
                f"{len(problem.robots)}: "
                + ", ".join(f"{r.id}[{'+'.join(sorted(r.capabilities))}; {r.payload}]" for r in problem.robots),
            ),
            ("tasks", f"{len(problem.tasks)} ({needs_team} need a subteam)"),
            ("durations", f"{min(t.duration for t in problem.tasks)}..{max(t.duration for t in problem.tasks)}"),
            ("precedence", str(len(problem.precedence))),
            ("max team size", str(problem.max_team_size)),
            ("failures", ", ".join(f"{f.robot} at {f.time}" for f in problem.failures) or "none"),
            ("objective", f"{problem.objective} (resource weight {problem.resource_weight:g})"),
        ]
    else:
        by_kind: dict[str, list[str]] = {}
        for s in problem.stations:
            extra = [f"setup {s.setup}"] if s.setup else []
            if s.kind != "machine" and s.capacity is not None:
                extra.append(f"capacity {s.capacity}")
            by_kind.setdefault(s.kind, []).append(s.id + (f"({', '.join(extra)})" if extra else ""))
        n_ops = sum(len(j.operations) for j in problem.jobs)
        rows += [
            ("stations", "; ".join(f"{k}: {', '.join(v)}" for k, v in by_kind.items())),
            ("jobs", f"{len(problem.jobs)} with {n_ops} operations"),
            ("robots", ", ".join(f"{r.id}@{r.start}" for r in problem.robots) or "none (classic job shop)"),
            ("blocking", str(problem.blocking)),
            ("return to end", str(problem.return_to_end)),
            ("zones", ", ".join(f"{z.id}={{{','.join(sorted(z.stations))}}}" for z in problem.zones) or "none"),
            (
                "move conflicts",
                ", ".join(f"{'->'.join(c.first)} vs {'->'.join(c.second)}" for c in problem.move_conflicts) or "none",
            ),
        ]
    rows.append(("horizon", str(problem.horizon())))
    return rows


def info(instance: Annotated[Path, typer.Argument(help="Instance file (JSON).")]) -> None:
    """Summarise an instance.

    Kind, sizes, robots, constraint counts and horizon.
    """
    from rich.table import Table

    from robosched.io import load_problem

    problem = load_problem(instance)
    table = Table(title=esc(instance), show_header=False)
    table.add_column("field", style="bold")
    table.add_column("value")
    for k, v in summary(problem):
        table.add_row(esc(k), esc(v))
    console().print(table)


def register(app: typer.Typer) -> None:
    """Add ``info`` to ``app``."""
    app.command()(info)
