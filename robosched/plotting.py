"""Gantt charts of schedules (matplotlib, Agg canvas, no pyplot global state).

One row per robot for temporal and coalition schedules (a coalition task appears on every
member's row); for transport, one row per machine (operations, with their set-up drawn
hatched before processing) and one per robot (its loaded moves). Used by
``robosched solve --gantt``, ``robosched adapt --gantt`` and by the report.

What the chart shows:

* temporal and coalition: one row per robot (the y axis says so), every bar labelled with
  its task id where it fits, and coloured by a greedy colouring of the tasks, so that bars
  next to each other on a row, and bars of different tasks that overlap in time on
  different rows, get different colours. A task done by a subteam has one colour and one
  label on every member's row. In temporal charts the colour also says whether the task
  has a deadline (warm colours) or not (cool ones), with a legend;
* a task of duration 0 (allowed) is a diamond at its time on its row, so it is not lost;
* lost tasks (``lost=``: a robot failed while running them, as in ``robosched simulate``)
  are drawn hatched over the time they ran;
* transport: one colour per job, the same on machines and on the robots that carry it,
  labelled with the job id, with a legend of the jobs when there are few;
* robot failures (coalition): the robot's row is hatched red from the failure time on,
  with a red cross at the failure;
* deadlines (temporal): a red tick across the row of the robot doing the task, at the
  deadline, with the task id beside it (a red arrow at the right edge for a deadline far
  past the makespan);
* the makespan: a dashed vertical line with its value;
* the objective in the title (``gantt(..., objective=...)``; :func:`gantt_title` is the one
  place the title text is made).

Labels that do not fit inside their bar (measured with the renderer, in pixels) are left
out, so 100-task charts stay readable.
"""

from __future__ import annotations

import os
from collections import defaultdict
from collections.abc import Callable, Iterable
from itertools import pairwise
from pathlib import Path
from typing import TYPE_CHECKING, Any

from robosched.problems import Problem, Schedule, TransportProblem
from robosched.textsafe import figure as safe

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
#: temporal tasks: cool colours without a deadline, warm ones with one (neighbours still differ)
_COOL = ("#4e79a7", "#76b7b2", "#59a14f", "#a0cbe8", "#86bcb6", "#8cd17d", "#bab0ac", "#79706e", "#9c755f")
_WARM = ("#f28e2b", "#e15759", "#edc948", "#ffbe7d", "#ff9da7", "#d37295", "#b07aa1", "#f1ce63", "#b6992d")
FONT = 9  # points at DPI (110): about 14 px, as 10 pt at 100 dpi
DPI = 110
MAX_WIDTH_IN = 14.0  # 1540 px at DPI: readable at 100% without scrolling
Lost = tuple[str, tuple[str, ...], int, int]  # task, robots, start, time it was lost
Bar = tuple[str, int, int, str, str, bool]  # row, start, end, label, colour key, hatched


def _fmt(v: float) -> str:
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    return f"{v:.6g}" if isinstance(v, float) else str(v)


ID_CHARS = 40  # ids drawn as labels are cut here (see robosched.textsafe.short)


def gantt_title(title: str, objective: float | None = None) -> str:
    """``title``, with ``, objective N`` added where an objective is known (the one Gantt
    title format, shared by ``solve --gantt``, ``adapt --gantt`` and the report). The title
    is cut to 120 characters (names come from files: a 1 MB one took minutes to lay out)."""
    title = safe(title, 120)
    if objective is None or (isinstance(objective, float) and objective != objective):
        return title
    return f"{title}, objective {_fmt(objective)}"


def _rows(problem: Problem, schedule: Schedule) -> tuple[list[str], list[Bar]]:
    """Row labels and bars (row, start, end, label, colour key, hatched), as the kind's
    record says (:attr:`robosched.kinds.Kind.gantt_rows`)."""
    from robosched.kinds import kind_of

    rows_of: Callable[[Problem, Schedule], tuple[list[str], list[Bar]]] = kind_of(problem).load("gantt_rows")
    return rows_of(problem, schedule)


def transport_rows(problem: TransportProblem, schedule: Schedule) -> tuple[list[str], list[Bar]]:
    """A row per machine (its setups hatched before each operation), then per robot (its moves)."""
    bars: list[Bar] = []
    rows = [s.id for s in problem.machines] + [r.id for r in problem.robots]
    for op in schedule.operations:
        setup = problem.station(op.machine).setup if op.machine in {s.id for s in problem.stations} else 0
        if setup:
            bars.append((op.machine, op.start - setup, op.start, "", op.job, True))
        bars.append((op.machine, op.start, op.end, op.job, op.job, False))
    for mv in schedule.moves:
        bars.append((mv.robot, mv.start, mv.end, mv.job, mv.job, False))
    return rows, bars


def task_rows(problem: Problem, schedule: Schedule) -> tuple[list[str], list[Bar]]:
    """A row per robot, a bar per task on each of its robots (temporal, coalition)."""
    bars: list[Bar] = []
    rows = [r if isinstance(r, str) else r.id for r in problem.robots]
    for a in schedule.assignments:
        for r in a.robots:
            bars.append((r, a.start, a.end, a.task, a.task, False))
    return rows, bars


def _greedy_colours(bars: list[Bar], palettes: dict[str, tuple[str, ...]] | None = None) -> dict[str, str]:
    """Colour per task key: bars adjacent on a row, and bars of different tasks overlapping in
    time on different rows, get different colours where the palette allows (greedy, in order
    of start time; one colour per task, so a subteam keeps it on every row). ``palettes``
    gives a key its own palette (a temporal task with a deadline: warm colours)."""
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
    colour: dict[str, str] = {}
    for key in sorted(first, key=lambda k: (first[k], k)):
        palette = (palettes or {}).get(key, _COLOURS)
        taken = [colour[n] for n in neighbours[key] if n in colour]
        free = [c for c in palette if c not in taken]
        colour[key] = free[0] if free else min(palette, key=taken.count)
    return colour


def _temporal_palettes(problem: Problem) -> dict[str, tuple[str, ...]]:
    """Warm colours for the tasks with a deadline, cool ones for the others."""
    return {t.id: _WARM if getattr(t, "deadline", None) is not None else _COOL for t in getattr(problem, "tasks", ())}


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
    problem: Problem,
    schedule: Schedule,
    title: str | None = None,
    objective: float | None = None,
    *,
    failures: Iterable[tuple[str, int]] | None = None,
    lost: Iterable[Lost] = (),
    legend: Iterable[Any] = (),
) -> Figure:
    """The Gantt chart of ``schedule`` as a matplotlib figure (Agg canvas, laid out, labels
    that do not fit their bar already dropped). ``failures`` ((robot, time); default: the
    instance's own) are hatched on their rows; ``lost`` tasks are drawn hatched where they
    ran until lost; ``legend`` adds handles for what the caller draws on top. Artists carry gids: ``task:ID`` / ``job:ID`` / ``setup:ID`` bars (a
    zero-duration task's diamond too), ``lost:ID``, ``label:KEY`` texts, ``failure:ROBOT``,
    ``deadline:TASK`` (and ``deadline-label:TASK``), ``makespan``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    transport = isinstance(problem, TransportProblem)
    temporal = problem.kind == "temporal"
    rows, bars = _rows(problem, schedule)
    lost = list(lost)
    lost_bars: list[Bar] = [(r, s, e, t, t, True) for t, robots, s, e in lost for r in robots]
    palettes = _temporal_palettes(problem) if temporal else None
    colours = _job_colours(problem) if transport else _greedy_colours(bars + lost_bars, palettes)
    index = {r: i for i, r in enumerate(rows)}
    for b in bars + lost_bars:
        if b[0] not in index:
            index[b[0]] = len(rows)
            rows.append(b[0])
    makespan = _makespan(schedule)
    failures = [(r, t) for r, t in (_failures(problem) if failures is None else failures) if r in index]
    deadlines = [d for d in _deadlines(problem, schedule) if d[1] in index]
    right = max([makespan or 0, *(t for _, t in failures), *(b[2] for b in lost_bars), 1])
    right = max([right, *(d[3] for d in deadlines if d[3] <= 1.15 * right)])  # later ones: an arrow at the edge
    x_max = right * 1.03 + 0.5

    per_row = defaultdict(int)
    for b in bars:
        per_row[b[0]] += 1
    busiest = max(per_row.values(), default=0)
    width = min(MAX_WIDTH_IN, max(10.0, 10.0 + 0.15 * (busiest - 15)))  # wider for long rows
    height = max(2.4, 0.5 * len(rows) + 1.6)
    fig = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()

    def colour_of(key: str) -> str:
        return colours.get(key, "#888888")

    drawn: list[tuple[Any, str, int, int, str, str]] = []  # (patch, row, start, end, label, key)
    instants = False
    for row, start, end, label, key, hatched in bars:
        c = colour_of(key)
        gid = f"{'setup' if hatched else 'job' if transport else 'task'}:{key}"
        if end == start and not hatched:  # a task of duration 0: a diamond, not an invisible bar
            ax.plot([start], [index[row]], marker="D", markersize=8, color=c, markeredgecolor="black",
                    linestyle="none", zorder=5, clip_on=False, gid=gid)
            if label:
                ax.annotate(safe(label, ID_CHARS), (start, index[row]), xytext=(6, 0), textcoords="offset points", fontsize=FONT - 1,
                            ha="left", va="center", gid=f"label:{key}")
            instants = True
            continue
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
        patch.set_gid(gid)
        if label and end > start:
            drawn.append((patch, row, start, end, label, key))
    for row, start, end, label, key, _ in lost_bars:
        c = colour_of(key)
        (patch,) = ax.barh(index[row], max(end - start, 0.1), left=start, height=0.7, color="white", edgecolor=c,
                           hatch="///", linewidth=1.2, linestyle="--")
        patch.set_gid(f"lost:{key}")
        drawn.append((patch, row, start, end, label, "#lost"))

    handles: list[Any] = []
    if temporal and deadlines:  # colours mean something only where some tasks have a deadline
        handles += [Patch(facecolor=_COOL[0], edgecolor="black", label="task (no deadline)"),
                    Patch(facecolor=_WARM[0], edgecolor="black", label="task with a deadline")]
    if instants:
        handles.append(Line2D([], [], marker="D", color="0.5", markeredgecolor="black", linestyle="none",
                              label="task of duration 0"))
    if lost_bars:
        handles.append(Patch(facecolor="white", edgecolor="0.3", hatch="///", linestyle="--",
                             label="lost (its robot failed)"))
    for robot, t in failures:
        y = index[robot]
        (patch,) = ax.barh(
            y, x_max - t, left=t, height=0.9, color="none", edgecolor=_FAILURE, hatch="xx", linewidth=0, alpha=0.6
        )
        patch.set_gid(f"failure:{robot}")
        ax.plot([t], [y], marker="X", color=_FAILURE, markersize=9, markeredgecolor="white", zorder=5)
        ax.get_lines()[-1].set_gid(f"failure-marker:{robot}")
    if failures:
        handles.append(Patch(facecolor="none", edgecolor=_FAILURE, hatch="xx", label="robot failed (X: when)"))
    later = False
    for task, robot, _end, deadline in deadlines:
        y = index[robot]
        if deadline > x_max:
            ax.plot(
                [x_max], [y], marker=">", color=_DEADLINE, markersize=6, clip_on=False, gid=f"deadline:{task}"
            )
            later = True
            continue
        ax.vlines(deadline, y - 0.45, y + 0.45, colors=_DEADLINE, linewidth=1.8, zorder=4, gid=f"deadline:{task}")
        ax.annotate(safe(task, ID_CHARS), (deadline, y - 0.28), xytext=(2.5, 0), textcoords="offset points", color=_DEADLINE,
                    fontsize=FONT - 1, ha="left", va="center", zorder=6, gid=f"deadline-label:{task}",
                    bbox={"boxstyle": "square,pad=0.05", "facecolor": "white", "edgecolor": "none", "alpha": 0.85})
    if deadlines:
        handles.append(
            Line2D([], [], color=_DEADLINE, marker="|", markersize=10, markeredgewidth=1.8, ls="none",
                   label="deadline (task id beside it)")
        )
    if later:
        handles.append(
            Line2D([], [], color=_DEADLINE, marker=">", markersize=6, linestyle="none", label="deadline later")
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
            fontsize=FONT,
            gid="makespan-label",
        )
    if transport and len(problem.jobs) <= _LEGEND_JOBS:
        handles = [Patch(facecolor=colour_of(j.id), edgecolor="black", label=safe(j.id, ID_CHARS))
                   for j in problem.jobs] + handles
    handles += list(legend)
    if handles:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.005, 1.0), fontsize=FONT, frameon=False)

    ax.set_yticks(range(len(rows)), labels=[safe(r, ID_CHARS) for r in rows], fontsize=FONT)
    failed = {index[r] for r, _ in failures}
    for i, tick in enumerate(ax.get_yticklabels()):
        if i in failed:
            tick.set_color(_FAILURE)
    ax.set_ylim(len(rows) - 0.5, -0.5)  # first row on top
    ax.set_xlim(min([0, *(b[1] for b in bars)]), x_max)
    ax.set_xlabel("time", fontsize=FONT)
    ax.set_ylabel("machine / robot" if transport else "robot", fontsize=FONT)
    ax.tick_params(axis="x", labelsize=FONT)
    ax.grid(axis="x", alpha=0.3)
    ax.set_title(gantt_title(title or f"{problem.kind} {problem.name}", objective), pad=16, fontsize=FONT + 1)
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
            safe(label, ID_CHARS),
            ha="center",
            va="center",
            fontsize=FONT,
            color="black" if key == "#lost" else _text_colour(colour_of(key)),
            clip_on=True,
            gid=f"lost-label:{label}" if key == "#lost" else f"label:{key}",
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
    from robosched.io import save_figure

    fig = gantt_figure(problem, schedule, title=title, objective=objective)
    return save_figure(fig, path, dpi=DPI)
