"""Gantt charts of schedules (matplotlib, Agg canvas, no pyplot global state).

One row per robot for temporal and coalition schedules (a coalition task appears on every
member's row); for transport, one row per machine (operations, with their set-up drawn
hatched before processing) and one per robot (its loaded moves). Used by
``robosched solve --gantt``, ``robosched adapt --gantt`` and by the report.

What the chart shows:

* temporal and coalition: every bar is labelled with its task id, and coloured by a greedy
  colouring of the tasks, so that bars next to each other on a row, and bars of different
  tasks that overlap in time on different rows, get different colours. A task done by a
  subteam has one colour and one label on every member's row;
* transport: one colour per job, the same on machines and on the robots that carry it,
  labelled with the job id, with a legend of the jobs when there are few;
* robot failures (coalition): the robot's row is hatched red from the failure time on,
  with a red cross at the failure;
* deadlines (temporal): a red tick at the deadline on the row of the robot doing the task
  (a red arrow at the right edge for a deadline far past the makespan);
* the makespan: a dashed vertical line with its value;
* the objective in the title (``gantt(..., objective=...)``; :func:`gantt_title` is the one
  place the title text is made).

Labels that do not fit inside their bar (measured with the renderer, in pixels) are left
out, so 100-task charts stay readable.
"""

from __future__ import annotations

import os
import tempfile
from collections import defaultdict
from collections.abc import Iterable
from itertools import pairwise
from pathlib import Path
from typing import TYPE_CHECKING, Any

from robosched.problems import Problem, Schedule, TransportProblem

if TYPE_CHECKING:
    from matplotlib.figure import Figure

# Tableau 10, then the light Tableau 20 companions: the greedy colouring takes the lowest
# free index, so the light ones appear only where ten colours are not enough.
_COLOURS = (
    "#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1", "#ff9da7", "#9c755f", "#bab0ac",
    "#a0cbe8", "#ffbe7d", "#8cd17d", "#b6992d", "#f1ce63", "#86bcb6", "#d37295", "#fabfd2", "#d4a6c8", "#79706e",
)  # fmt: skip
_FAILURE = "#c00000"
_DEADLINE = "#c00000"
_LEGEND_JOBS = 15  # a legend of the jobs when there are at most this many
Bar = tuple[str, int, int, str, str, bool]  # row, start, end, label, colour key, hatched


def _fmt(v: float) -> str:
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def gantt_title(title: str, objective: float | None = None) -> str:
    """``title``, with ``, objective N`` added where an objective is known (the one Gantt
    title format, shared by ``solve --gantt``, ``adapt --gantt`` and the report)."""
    if objective is None or (isinstance(objective, float) and objective != objective):
        return title
    return f"{title}, objective {_fmt(objective)}"


def _rows(problem: Problem, schedule: Schedule) -> tuple[list[str], list[Bar]]:
    """Row labels and bars (row, start, end, label, colour key, hatched)."""
    bars: list[Bar] = []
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


def _greedy_colours(bars: list[Bar]) -> dict[str, str]:
    """Colour per task key: bars adjacent on a row, and bars of different tasks overlapping in
    time on different rows, get different colours where the palette allows (greedy, in order
    of start time; one colour per task, so a subteam keeps it on every row)."""
    neighbours: dict[str, set[str]] = defaultdict(set)
    first: dict[str, tuple[int, int]] = {}
    by_row: dict[str, list[Bar]] = defaultdict(list)
    for b in bars:
        by_row[b[0]].append(b)
        first[b[4]] = min(first.get(b[4], (b[1], b[2])), (b[1], b[2]))
    for row_bars in by_row.values():
        row_bars.sort(key=lambda b: (b[1], b[2]))
        for a, b in pairwise(row_bars):
            if a[4] != b[4]:
                neighbours[a[4]].add(b[4])
                neighbours[b[4]].add(a[4])
    ordered = sorted(bars, key=lambda b: (b[1], b[2]))
    for i, a in enumerate(ordered):  # overlapping or touching in time (sweep over later starts)
        for b in ordered[i + 1 :]:
            if b[1] > a[2]:
                break
            if a[4] != b[4]:
                neighbours[a[4]].add(b[4])
                neighbours[b[4]].add(a[4])
    colour: dict[str, int] = {}
    for key in sorted(first, key=lambda k: (first[k], k)):
        taken = [colour[n] for n in neighbours[key] if n in colour]
        free = [c for c in range(len(_COLOURS)) if c not in taken]
        colour[key] = free[0] if free else min(range(len(_COLOURS)), key=taken.count)
    return {k: _COLOURS[c] for k, c in colour.items()}


def _job_colours(problem: TransportProblem) -> dict[str, str]:
    return {job.id: _COLOURS[i % len(_COLOURS)] for i, job in enumerate(problem.jobs)}


def _text_colour(hex_colour: str) -> str:
    r, g, b = (int(hex_colour[i : i + 2], 16) / 255 for i in (1, 3, 5))
    return "white" if 0.299 * r + 0.587 * g + 0.114 * b < 0.45 else "black"


def _makespan(schedule: Schedule) -> int | None:
    ends = [a.end for a in schedule.assignments] + [o.end for o in schedule.operations]
    ends += [m.end for m in schedule.moves]
    return max(ends) if ends else None


def _failures(problem: Problem) -> list[tuple[str, int]]:
    return [(f.robot, f.time) for f in getattr(problem, "failures", ())]


def _deadlines(problem: Problem, schedule: Schedule) -> list[tuple[str, str, int, int]]:
    """(task, robot row, bar end, deadline) for every scheduled task with a deadline."""
    tasks = getattr(problem, "tasks", ())
    deadline = {t.id: t.deadline for t in tasks if getattr(t, "deadline", None) is not None}
    return [(a.task, r, a.end, deadline[a.task]) for a in schedule.assignments if a.task in deadline for r in a.robots]


def gantt_figure(
    problem: Problem, schedule: Schedule, title: str | None = None, objective: float | None = None
) -> Figure:
    """The Gantt chart of ``schedule`` as a matplotlib figure (Agg canvas, laid out, labels
    that do not fit their bar already dropped). Artists carry gids: ``task:ID`` / ``job:ID``
    / ``setup:ID`` bars, ``label:KEY`` texts, ``failure:ROBOT``, ``deadline:TASK``,
    ``makespan``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    transport = isinstance(problem, TransportProblem)
    rows, bars = _rows(problem, schedule)
    colours = _job_colours(problem) if transport else _greedy_colours(bars)
    index = {r: i for i, r in enumerate(rows)}
    for b in bars:
        if b[0] not in index:
            index[b[0]] = len(rows)
            rows.append(b[0])
    makespan = _makespan(schedule)
    failures = [(r, t) for r, t in _failures(problem) if r in index]
    deadlines = [d for d in _deadlines(problem, schedule) if d[1] in index]
    right = max([makespan or 0, *(t for _, t in failures), 1])
    right = max([right, *(d[3] for d in deadlines if d[3] <= 1.15 * right)])  # later ones: an arrow at the edge
    x_max = right * 1.03 + 0.5

    per_row = defaultdict(int)
    for b in bars:
        per_row[b[0]] += 1
    busiest = max(per_row.values(), default=0)
    width = min(24.0, max(10.0, 10.0 + 0.15 * (busiest - 15)))  # wider for long rows, up to 24 in
    height = max(2.0, 0.45 * len(rows) + 1.4)
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()

    def colour_of(key: str) -> str:
        return colours.get(key, "#888888")

    drawn: list[tuple[Any, str, int, int, str, str]] = []  # (patch, row, start, end, label, key)
    for row, start, end, label, key, hatched in bars:
        c = colour_of(key)
        (patch,) = ax.barh(
            index[row],
            end - start,
            left=start,
            height=0.7,
            color="white" if hatched else c,
            edgecolor=c if hatched else "black",
            hatch="//" if hatched else None,
            linewidth=0.6,
        )
        patch.set_gid(f"{'setup' if hatched else 'job' if transport else 'task'}:{key}")
        if label and end > start:
            drawn.append((patch, row, start, end, label, key))

    handles: list[Any] = []
    for robot, t in failures:
        y = index[robot]
        (patch,) = ax.barh(
            y, x_max - t, left=t, height=0.9, color="none", edgecolor=_FAILURE, hatch="xx", linewidth=0, alpha=0.6
        )
        patch.set_gid(f"failure:{robot}")
        ax.plot([t], [y], marker="X", color=_FAILURE, markersize=9, markeredgecolor="white", zorder=5)
        ax.get_lines()[-1].set_gid(f"failure-marker:{robot}")
    if failures:
        handles.append(Patch(facecolor="none", edgecolor=_FAILURE, hatch="xx", label="robot failed"))
    later = False
    for task, robot, _end, deadline in deadlines:
        y = index[robot]
        if deadline > x_max:
            ax.plot(
                [x_max], [y + 0.3], marker=">", color=_DEADLINE, markersize=5, clip_on=False, gid=f"deadline:{task}"
            )
            later = True
            continue
        ax.vlines(deadline, y + 0.1, y + 0.48, colors=_DEADLINE, linewidth=1.6, zorder=4, gid=f"deadline:{task}")
    if deadlines:
        handles.append(
            Line2D([], [], color=_DEADLINE, marker="|", markersize=9, markeredgewidth=1.6, ls="none", label="deadline")
        )
    if later:
        handles.append(
            Line2D([], [], color=_DEADLINE, marker=">", markersize=5, linestyle="none", label="deadline later")
        )
    if makespan is not None:
        ax.axvline(makespan, color="black", linestyle="--", linewidth=1.0, zorder=4, gid="makespan")
        ax.text(
            makespan,
            1.0,
            f"makespan {makespan}",
            transform=ax.get_xaxis_transform(),
            ha="right",
            va="bottom",
            fontsize=8,
            gid="makespan-label",
        )
    if transport and len(problem.jobs) <= _LEGEND_JOBS:
        handles = [Patch(facecolor=colour_of(j.id), edgecolor="black", label=j.id) for j in problem.jobs] + handles
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=7, frameon=False)

    ax.set_yticks(range(len(rows)), labels=rows)
    failed = {r for r, _ in failures}
    for tick in ax.get_yticklabels():
        if tick.get_text() in failed:
            tick.set_color(_FAILURE)
    ax.set_ylim(len(rows) - 0.5, -0.5)  # first row on top
    ax.set_xlim(min([0, *(b[1] for b in bars)]), x_max)
    ax.set_xlabel("time")
    ax.grid(axis="x", alpha=0.3)
    ax.set_title(gantt_title(title or f"{problem.kind} {problem.name}", objective), pad=14, fontsize=10)
    fig.tight_layout()
    _label_bars(fig, ax, drawn, colour_of)
    return fig


def _label_bars(fig: Figure, ax: Any, drawn: Iterable[tuple[Any, str, int, int, str, str]], colour_of: Any) -> None:
    """Label each bar, and take the label off again where it is wider than its bar."""
    renderer = fig.canvas.get_renderer()
    to_px = ax.transData.transform
    for patch, _row, start, end, label, key in drawn:
        y = patch.get_y() + patch.get_height() / 2
        text = ax.text(
            (start + end) / 2,
            y,
            label,
            ha="center",
            va="center",
            fontsize=7,
            color=_text_colour(colour_of(key)),
            clip_on=True,
            gid=f"label:{key}",
        )
        bar_px = to_px((end, y))[0] - to_px((start, y))[0]
        if text.get_window_extent(renderer).width + 4 > bar_px:  # 2 px free each side
            text.remove()


def gantt(
    problem: Problem,
    schedule: Schedule,
    path: str | os.PathLike[str],
    title: str | None = None,
    objective: float | None = None,
) -> Path:
    """Draw ``schedule`` as a Gantt chart into ``path`` (format from the suffix, e.g. .png);
    ``objective``, where given, goes into the title (see :func:`gantt_title`).

    Written atomically (temporary file, then rename), like every robosched output.
    """
    fig = gantt_figure(problem, schedule, title=title, objective=objective)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=out.suffix or ".png")
    os.close(fd)
    try:
        fig.savefig(tmp, format=(out.suffix.lstrip(".") or "png"), dpi=110)
        mask = os.umask(0)
        os.umask(mask)
        os.chmod(tmp, 0o666 & ~mask)  # mkstemp makes 0600; outputs are for everyone, as in io.write_text
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
