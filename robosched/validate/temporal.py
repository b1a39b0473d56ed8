"""Independent checker for temporal schedules, written from the problem definition alone.

It shares no code with any solver: durations, deadlines, waits, STN edges, robot
overlaps, robot failures and the proximity rule are all re-derived here from the
instance fields (the proximity distance is the problem definition's own,
:func:`robosched.problems.proximity.pair_distances`). Each constraint is checked
directly, so a check costs ``O(n log n)`` plus the pairs that overlap in time: no
structure over all pairs of tasks.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from robosched.problems.proximity import pair_distances
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import Proximity, TemporalProblem
from robosched.validate.violation import Violation, overlapping_index_pairs, overlapping_pairs, sorted_pairs


def _near_overlapping(prox: Proximity, xy: np.ndarray, starts: list[int], ends: list[int]
                      ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Blocks of the pairs that overlap in time (a sweep over start times) and lie within
    ``prox.threshold``: the distance is computed only for pairs that overlap."""
    for i, j in overlapping_index_pairs(starts, ends):
        near = pair_distances(prox.metric, xy, i, j) <= prox.threshold
        yield i[near], j[near]


def _proximity_violations(
    problem: TemporalProblem, rows: dict[str, tuple[str, int, int]], out: list[Violation]
) -> None:
    """Two located tasks within the threshold that overlap in time, in the order of a
    pair-by-pair loop over the scheduled tasks."""
    prox = problem.proximity
    if prox is None:
        return
    location = {t.id: t.location for t in problem.tasks}
    located = [tid for tid in rows if location[tid] is not None]
    if len(located) < 2:
        return
    xy = np.array([location[tid] for tid in located], dtype=np.float64).reshape(len(located), -1)
    starts = [rows[tid][1] for tid in located]
    ends = [rows[tid][2] for tid in located]
    for a, b in sorted_pairs(_near_overlapping(prox, xy, starts, ends)):
        ta, tb = located[a], located[b]
        out.append(
            Violation(
                "proximity",
                (ta, tb),
                f"tasks {ta!r} and {tb!r} are within {prox.threshold} of each other and overlap in time",
            )
        )


def validate_temporal(problem: TemporalProblem, schedule: Schedule) -> list[Violation]:
    out: list[Violation] = []
    tasks = {t.id: t for t in problem.tasks}
    robots = set(problem.robots)
    rows: dict[str, tuple[str, int, int]] = {}
    if schedule.operations or schedule.moves:
        out.append(Violation("structure", (), "temporal schedules have no operations or moves"))
    for a in schedule.assignments:
        if a.task not in tasks:
            out.append(Violation("unknown_task", (a.task,), f"task {a.task!r} is not in the instance"))
            continue
        if a.task in rows:
            out.append(Violation("duplicate_task", (a.task,), f"task {a.task!r} is scheduled more than once"))
            continue
        if len(a.robots) != 1:
            out.append(
                Violation(
                    "robot_count", (a.task, *a.robots), f"task {a.task!r} needs exactly one robot, got {list(a.robots)}"
                )
            )
            continue
        r = a.robots[0]
        if r not in robots:
            out.append(
                Violation("unknown_robot", (a.task, r), f"robot {r!r} of task {a.task!r} is not in the instance")
            )
            continue
        t = tasks[a.task]
        if r not in t.durations:
            out.append(Violation("eligibility", (a.task, r), f"robot {r!r} cannot do task {a.task!r}"))
            continue
        if a.end - a.start != t.durations[r]:
            out.append(
                Violation(
                    "duration",
                    (a.task, r),
                    f"task {a.task!r} on robot {r!r} lasts {a.end - a.start}, its duration is {t.durations[r]}",
                )
            )
        if a.start < 0:
            out.append(Violation("start", (a.task,), f"task {a.task!r} starts at {a.start} < 0"))
        if t.release is not None and a.start < t.release:
            out.append(
                Violation("release", (a.task,), f"task {a.task!r} starts at {a.start} before its release {t.release}")
            )
        if t.deadline is not None and a.end > t.deadline:
            out.append(
                Violation("deadline", (a.task,), f"task {a.task!r} ends at {a.end} after its deadline {t.deadline}")
            )
        rows[a.task] = (r, a.start, a.end)
    flagged = {v.ids[0] for v in out if v.ids}  # tasks with a violation of their own already
    for tid in tasks:
        if tid not in rows and tid not in flagged:
            out.append(Violation("missing_task", (tid,), f"task {tid!r} is not scheduled"))

    for w in problem.waits:
        if w.first in rows and w.second in rows:
            earliest = rows[w.first][2] + w.wait
            if rows[w.second][1] < earliest:
                out.append(
                    Violation(
                        "wait",
                        (w.first, w.second),
                        f"task {w.second!r} starts at {rows[w.second][1]} but must wait {w.wait} after "
                        f"{w.first!r} ends at {rows[w.first][2]}",
                    )
                )

    def event_time(task: str | None, point: str) -> int | None:
        if task is None:
            return 0
        if task not in rows:
            return None
        return rows[task][1] if point == "start" else rows[task][2]

    for e in problem.stn_edges:
        xs = event_time(e.source.task, e.source.point)
        xt = event_time(e.target.task, e.target.point)
        if xs is not None and xt is not None and xt - xs > e.bound:
            out.append(
                Violation(
                    "stn_edge",
                    tuple(x for x in (e.source.task, e.target.task) if x is not None),
                    f"{e.target} - {e.source} = {xt - xs} exceeds {e.bound}",
                )
            )

    # a robot stops for good at its failure time: each task on it that ends later is one violation
    failed_at: dict[str, int] = {}
    for fl in problem.failures:
        failed_at[fl.robot] = min(fl.time, failed_at.get(fl.robot, fl.time))
    for tid, (r, _s, f) in rows.items():
        if r in failed_at and f > failed_at[r]:
            out.append(
                Violation("failure", (r, tid), f"robot {r!r} fails at {failed_at[r]} but works on {tid!r} until {f}")
            )

    by_robot: dict[str, list[tuple[int, int, str]]] = {}
    for tid, (r, s, f) in rows.items():
        by_robot.setdefault(r, []).append((s, f, tid))
    for r, items in by_robot.items():
        for a, b in overlapping_pairs(items):
            out.append(Violation("robot_overlap", (r, a, b), f"robot {r!r} does {a!r} and {b!r} at the same time"))

    _proximity_violations(problem, rows, out)
    return out


def temporal_metrics(problem: TemporalProblem, schedule: Schedule) -> dict[str, float]:
    ends = [a.end for a in schedule.assignments]
    return {"makespan": max(ends, default=0)}
