"""The one event-driven list-scheduling core shared by the coalition heuristics.

Why one core: DBGM's RAND and GRP baselines and our priority rule differ only in which
(ready task, available team) pair they start next; time, precedence, team membership and
failures are handled here once. At each event time ``t`` (time 0, then every time a robot
becomes free) the core offers a policy every pair where

* the task is not started and all its predecessors have finished by ``t``;
* the team is one of ``problem.feasible_teams(task)`` (capabilities, payload, size), all
  of whose members are free at ``t``;
* no member fails before the task would end (``t + duration <= failure time``).

The policy picks one pair, which starts at ``t`` and keeps every member busy for the whole
task. Failures are respected, not just checked: a task that only teams with a failing
member can do has a deadline (the last start before that member fails); while such a task
is ready and a team for it is free, the policy is offered only such urgent pairs, so a
failing robot is not spent on work that others can do later; offering and picking repeat until no pair is left at ``t``, then time advances to the
next event. A ready task that no team can ever do (its robots fail too early) ends the run
with an explicit failure naming the task.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from robosched.problems import Assignment, CoalitionProblem, Schedule
from robosched.problems.common import topological_order


@dataclass(frozen=True, slots=True)
class Option:
    """Start ``task`` with ``team`` now."""

    task: str
    team: tuple[str, ...]
    duration: int
    excess: int  # team payload - required payload
    payload: int  # team payload


Policy = Callable[[list[Option]], Option]


@dataclass(frozen=True, slots=True)
class CoalitionOutcome:
    schedule: Schedule | None
    message: str = ""


def run(problem: CoalitionProblem, policy: Policy) -> CoalitionOutcome:
    """Schedule every task, asking ``policy`` to pick among the options at each event."""
    preds: dict[str, set[str]] = {t.id: set() for t in problem.tasks}
    for a, b in problem.precedence:
        preds[b].add(a)
    fail = {r.id: (problem.failure_time(r.id) or math.inf) for r in problem.robots}
    payload = {r.id: r.payload for r in problem.robots}
    free_at = dict.fromkeys(fail, 0)
    finish: dict[str, int] = {}
    rows: list[Assignment] = []
    # the last time a task can start with some team before a member fails (inf: never forced)
    latest_start = {
        task.id: max(min(fail[r] for r in team) - task.duration for team in problem.feasible_teams(task.id))
        for task in problem.tasks
    }
    t = 0
    while len(finish) < len(problem.tasks):
        while True:  # readiness is re-read after each start: zero-duration tasks end at once
            ready = [
                task
                for task in problem.tasks
                if task.id not in finish and all(p in finish and finish[p] <= t for p in preds[task.id])
            ]
            for task in ready:  # never-doable tasks: every team has a member failing too early
                if not any(all(fail[r] >= t + task.duration for r in team) for team in problem.feasible_teams(task.id)):
                    return CoalitionOutcome(
                        None,
                        f"task {task.id!r} (ready at {t}, duration {task.duration}) can never be done: every "
                        f"team able to do it has a robot that fails before it could finish",
                    )
            options = [
                Option(
                    task.id,
                    team,
                    task.duration,
                    sum(payload[r] for r in team) - task.payload,
                    sum(payload[r] for r in team),
                )
                for task in ready
                for team in problem.feasible_teams(task.id)
                if all(free_at[r] <= t and fail[r] >= t + task.duration for r in team)
            ]
            if not options:
                break
            urgent = [o for o in options if latest_start[o.task] < math.inf]
            pick = policy(urgent or options)
            end = t + pick.duration
            finish[pick.task] = end
            for r in pick.team:
                free_at[r] = end
            rows.append(Assignment(pick.task, pick.team, t, end))
        if len(finish) == len(problem.tasks):
            break
        future = [v for v in (*free_at.values(), *finish.values()) if v > t]
        if not future:
            left = [task.id for task in problem.tasks if task.id not in finish]
            return CoalitionOutcome(None, f"no event left at time {t} but tasks {left[:10]} are not scheduled")
        t = min(future)
    return CoalitionOutcome(Schedule(assignments=tuple(rows)))


def critical_tail(problem: CoalitionProblem) -> dict[str, int]:
    """A task's duration plus the longest chain of successors' durations (longest path first)."""
    succ: dict[str, list[str]] = {t.id: [] for t in problem.tasks}
    for a, b in problem.precedence:
        succ[a].append(b)
    order = topological_order([t.id for t in problem.tasks], problem.precedence)
    tail: dict[str, int] = {}
    for tid in reversed(order):
        tail[tid] = problem.task(tid).duration + max((tail[s] for s in succ[tid]), default=0)
    return tail
