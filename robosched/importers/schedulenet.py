"""ScheduleNet / MRCScheduling's four text files -> :class:`TemporalProblem`.

Files share a prefix (``.../00374``):

* ``PREFIX_dur.txt``: one row per task, one column per robot (the task's duration on it);
* ``PREFIX_ddl.txt``: rows ``task deadline`` (finish <= deadline), tasks 1-based;
* ``PREFIX_wait.txt``: rows ``i j w``: task i starts at least w after task j finishes,
  i.e. ``Wait(first=j, second=i, wait=w)``;
* ``PREFIX_loc.txt``: one row ``x y`` per task (1-based grid cell).

``prefix`` may also be a folder that holds exactly one such instance.

The numbering is kept (tasks ``"1".."N"``, robots ``"0".."R-1"``) so that a schedule can
be compared with ScheduleNet's Gurobi output line by line. The proximity rule is theirs:
tasks in the same or a 4-adjacent cell (manhattan distance <= 1) may not overlap.
``_ddl``, ``_wait`` and ``_loc`` may be missing or empty (no such constraints).
"""

from __future__ import annotations

import os
from pathlib import Path

from robosched.errors import InputError
from robosched.importers._text import ints, read_lines
from robosched.problems.temporal import Proximity, TemporalProblem, TemporalTask, Wait


def _path(prefix: str, suffix: str) -> Path:
    return Path(f"{prefix}_{suffix}.txt")


def read_schedulenet(prefix: str | os.PathLike[str]) -> TemporalProblem:
    """Read the instance whose files are ``PREFIX_dur.txt`` etc.; name = basename of prefix."""
    prefix = str(prefix)
    if Path(prefix).is_dir():  # a folder holding exactly one instance: use its prefix
        found = sorted(Path(prefix).glob("*_dur.txt"))
        if len(found) != 1:
            raise InputError("", f"expected one *_dur.txt in the folder, found {len(found)}; pass the prefix", file=prefix)
        prefix = str(found[0])[: -len("_dur.txt")]
    dur_file = _path(prefix, "dur")
    if not dur_file.exists():
        raise InputError("", "no such file (PATH is the common prefix of the four files, e.g. .../00374)", file=str(dur_file))
    rows = []
    for lineno, text in read_lines(dur_file):
        values = ints(text, lineno, str(dur_file))
        if rows and len(values) != len(rows[0][1]):
            raise InputError(
                f"line {lineno}", f"expected {len(rows[0][1])} durations (one per robot), got {len(values)}", file=str(dur_file)
            )
        for v in values:
            if v < 0:
                raise InputError(f"line {lineno}", f"negative duration {v}", file=str(dur_file))
        rows.append((lineno, values))
    if not rows or not rows[0][1]:
        raise InputError("tasks", "no durations: the file is empty", file=str(dur_file))
    n_tasks, n_robots = len(rows), len(rows[0][1])
    robots = tuple(str(r) for r in range(n_robots))

    deadlines: dict[int, int] = {}
    ddl_file = _path(prefix, "ddl")
    if ddl_file.exists():
        for lineno, text in read_lines(ddl_file):
            values = ints(text, lineno, str(ddl_file))
            if len(values) != 2:
                raise InputError(f"line {lineno}", "expected 'task deadline'", file=str(ddl_file))
            task, deadline = values
            if not 1 <= task <= n_tasks:
                raise InputError(f"line {lineno}", f"unknown task {task} (tasks are 1..{n_tasks})", file=str(ddl_file))
            deadlines[task] = min(deadline, deadlines.get(task, deadline))

    waits: list[Wait] = []
    wait_file = _path(prefix, "wait")
    if wait_file.exists():
        for lineno, text in read_lines(wait_file):
            values = ints(text, lineno, str(wait_file))
            if len(values) != 3:
                raise InputError(f"line {lineno}", "expected 'i j w' (i starts >= w after j finishes)", file=str(wait_file))
            i, j, w = values
            for t in (i, j):
                if not 1 <= t <= n_tasks:
                    raise InputError(f"line {lineno}", f"unknown task {t} (tasks are 1..{n_tasks})", file=str(wait_file))
            waits.append(Wait(first=str(j), second=str(i), wait=w))

    locations: dict[int, tuple[float, float]] = {}
    loc_file = _path(prefix, "loc")
    if loc_file.exists():
        loc_rows = read_lines(loc_file)
        if len(loc_rows) not in (0, n_tasks):
            raise InputError("", f"expected {n_tasks} rows 'x y' (one per task), got {len(loc_rows)}", file=str(loc_file))
        for k, (lineno, text) in enumerate(loc_rows, start=1):
            values = ints(text, lineno, str(loc_file))
            if len(values) != 2:
                raise InputError(f"line {lineno}", "expected 'x y'", file=str(loc_file))
            locations[k] = (float(values[0]), float(values[1]))

    tasks = tuple(
        TemporalTask(
            id=str(k),
            durations=dict(zip(robots, values)),
            deadline=deadlines.get(k),
            location=locations.get(k),
        )
        for k, (_, values) in enumerate(rows, start=1)
    )
    try:
        return TemporalProblem(
            robots=robots,
            tasks=tasks,
            waits=tuple(waits),
            proximity=Proximity(threshold=1.0, metric="manhattan"),
            name=Path(prefix).name,
        )
    except InputError as exc:
        raise exc.with_file(str(dur_file)) from None
