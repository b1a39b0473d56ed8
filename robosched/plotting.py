"""Gantt charts of schedules (matplotlib, Agg canvas, no pyplot global state).

One row per robot for temporal and coalition schedules (a coalition task appears on every
member's row); for transport, one row per machine (operations, with their set-up drawn
hatched before processing) and one per robot (its loaded moves). Used by
``robosched solve --gantt`` and by the report.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from robosched.problems import Problem, Schedule, TransportProblem

_COLOURS = ("#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1", "#ff9da7", "#9c755f", "#bab0ac")


def _colour(key: str, keys: list[str]) -> str:
    return _COLOURS[keys.index(key) % len(_COLOURS)] if key in keys else "#888888"


def _rows(problem: Problem, schedule: Schedule) -> tuple[list[str], list[tuple[str, int, int, str, str, bool]]]:
    """Row labels and bars (row, start, end, label, colour key, hatched)."""
    bars: list[tuple[str, int, int, str, str, bool]] = []
    if isinstance(problem, TransportProblem):
        rows = [s.id for s in problem.machines] + [r.id for r in problem.robots]
        for op in schedule.operations:
            setup = problem.station(op.machine).setup if op.machine in {s.id for s in problem.stations} else 0
            if setup:
                bars.append((op.machine, op.start - setup, op.start, "", op.job, True))
            bars.append((op.machine, op.start, op.end, op.job, op.job, False))
        for mv in schedule.moves:
            bars.append((mv.robot, mv.start, mv.end, mv.job, mv.job, False))
        return rows, bars
    rows = [r if isinstance(r, str) else r.id for r in problem.robots]
    for a in schedule.assignments:
        for r in a.robots:
            bars.append((r, a.start, a.end, a.task, a.task, False))
    return rows, bars


def gantt(problem: Problem, schedule: Schedule, path: str | os.PathLike[str], title: str | None = None) -> Path:
    """Draw ``schedule`` as a Gantt chart into ``path`` (format from the suffix, e.g. .png).

    Written atomically (temporary file, then rename), like every robosched output.
    """
    from matplotlib.figure import Figure

    rows, bars = _rows(problem, schedule)
    keys = sorted({b[4] for b in bars})
    height = max(2.0, 0.45 * len(rows) + 1.2)
    fig = Figure(figsize=(10, height))
    ax = fig.add_subplot()
    index = {r: i for i, r in enumerate(rows)}
    for row, start, end, label, key, hatched in bars:
        if row not in index:
            index[row] = len(index)
            rows.append(row)
        y = index[row]
        ax.barh(
            y,
            end - start,
            left=start,
            height=0.7,
            color="white" if hatched else _colour(key, keys),
            edgecolor=_colour(key, keys) if hatched else "black",
            hatch="//" if hatched else None,
            linewidth=0.6,
        )
        if label and end > start:
            ax.text((start + end) / 2, y, label, ha="center", va="center", fontsize=7)
    ax.set_yticks(range(len(rows)), labels=rows)
    ax.invert_yaxis()
    ax.set_xlabel("time")
    ax.grid(axis="x", alpha=0.3)
    ax.set_title(title or f"{problem.kind} {problem.name}")
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=out.suffix or ".png")
    os.close(fd)
    try:
        fig.savefig(tmp, format=(out.suffix.lstrip(".") or "png"), dpi=110)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
