"""The one event-driven list-scheduling core shared by the coalition heuristics.

Why one core: DBGM's RAND and GRP baselines and our priority rule differ only in which
(ready task, available team) pair they start next; time, precedence, team membership and
failures are handled here once. At each event time ``t`` (time 0, then every time a robot
becomes free or a task is released) the core offers a policy every pair where

* the task is not started, has been released by ``t`` (``release <= t``) and all its
  predecessors have finished by ``t``;
* the team is one of ``problem.feasible_teams(task)`` (capabilities, payload, size), all
  of whose members are free at ``t`` (a task with more than :data:`HEURISTIC_TEAMS`
  minimal teams is offered up to :data:`OFFERED_TEAMS` of them, found among the free
  robots by a bounded search at each event);
* no member fails before the task would end (``t + duration <= failure time``).

The policy picks one pair, which starts at ``t`` and keeps every member busy for the whole
task, or waits (returns ``None``): nothing more starts at ``t``. Waiting makes the core
able to build every left-shifted schedule (a robot may stay idle beside a task it could
start), not only the non-delay ones. Failures are respected, not just checked: a task
that only teams with a failing member can do has a deadline (the last start before that
member fails); while such a task is ready and a team for it is free, the policy is
offered only such urgent pairs, so a failing robot is not spent on work that others can
do later; offering and picking repeat until no pair is left at ``t`` (or the policy
waits), then time advances to the next event.

A failure at time 0 is a failure (the robot does only zero-duration work). A ready task
that no team can still finish before a member fails is a dead end of the heuristic, not a
proof of infeasibility: the core then re-runs once offering only the urgent tasks with
the earliest deadline, and if that gets stuck too it says the heuristic got stuck
(``unknown``). Only an instance that
:func:`~robosched.analysis.coalition.explain_infeasible` proves infeasible is
reported ``infeasible``, with that reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from robosched.errors import InputError
from robosched.heuristics.common import TIME_LIMIT_MESSAGE, heuristic_result, infeasible_result, past
from robosched.problems import Assignment, CoalitionProblem, Schedule
from robosched.problems.coalition import CoalitionTask
from robosched.problems.common import topological_order
from robosched.result import Result


@dataclass(frozen=True, slots=True)
class Option:
    """Start ``task`` with ``team`` now."""

    task: str
    team: tuple[str, ...]
    duration: int
    excess: int  # team payload - required payload
    payload: int  # team payload
    time: int = 0  # now: the event time at which it is offered


Policy = Callable[[list[Option]], Option | None]
"""Picks one of the offered options, or ``None`` to *wait*: start nothing more at this
event and let time advance to the next one (allowed only while some robot is busy or a
task is still to arrive, so that a next event exists). RAND, GRP and priority never wait; DBGM may, to keep a robot
free for a task it will be best at (see :mod:`robosched.learning.coalition.rollout`).
A stateful policy may define ``restart()``: the core calls it before each pass."""


@dataclass(frozen=True, slots=True)
class CoalitionOutcome:
    schedule: Schedule | None
    message: str = ""
    infeasible: bool = False  # proven (``explain_infeasible``), not a heuristic dead end
    timed_out: bool = False  # the deadline came before a complete schedule


#: A task with more minimal teams than this is offered teams lazily: at each event, up to
#: :data:`OFFERED_TEAMS` minimal teams among its free robots (a bounded search), instead
#: of every team it has (13 of 26 robots: 10,400,600 teams).
HEURISTIC_TEAMS = 2_000
#: The most teams offered for one lazily-served task at one event.
OFFERED_TEAMS = 200


def task_teams(problem: CoalitionProblem, task: str) -> tuple[tuple[str, ...], ...] | None:
    """Every minimal team of ``task`` (``feasible_teams``) when it has at most
    :data:`HEURISTIC_TEAMS` of them, else ``None``: offer them lazily
    (:meth:`~robosched.problems.coalition.CoalitionProblem.teams_among`)."""
    if not problem.few_teams(task, HEURISTIC_TEAMS):
        return None
    try:
        return problem.feasible_teams(task)
    except InputError:  # the quick search was cut short of a count above the exact models' limit
        return None


def _failure_or_inf(problem: CoalitionProblem, robot: str) -> float:
    """When ``robot`` fails, ``inf`` if never (a failure at time 0 is a failure)."""
    t = problem.failure_time(robot)
    return math.inf if t is None else t


def run(
    problem: CoalitionProblem, policy: Policy, name: str = "the heuristic", deadline: float | None = None
) -> CoalitionOutcome:
    """Schedule every task, asking ``policy`` to pick among the options at each event.

    An instance :func:`~robosched.analysis.coalition.explain_infeasible`
    proves infeasible gives ``infeasible=True`` and its reason. Otherwise, when the first
    pass gets stuck (a ready task that no team it can still choose can finish before a
    member fails), one more pass offers the policy only the urgent tasks with the
    earliest latest start (earliest deadline first); if that gets stuck too, the
    message says that ``name`` got stuck, not that the instance is infeasible.
    ``deadline`` (a :func:`time.perf_counter` value) is checked at every event and pick:
    past it, no schedule and :data:`~robosched.heuristics.common.TIME_LIMIT_MESSAGE`.
    """
    from robosched.analysis.coalition import explain_infeasible

    reason = explain_infeasible(problem)
    if reason is not None:
        return CoalitionOutcome(None, reason, infeasible=True)
    restart = getattr(policy, "restart", None)
    if restart is not None:
        restart()
    first = _run(problem, policy, edf=False, deadline=deadline)
    if first.schedule is not None or first.timed_out:
        return first
    if restart is not None:
        restart()
    second = _run(problem, policy, edf=True, deadline=deadline)
    if second.timed_out:
        return CoalitionOutcome(None, f"{TIME_LIMIT_MESSAGE} (the first pass got stuck: {first.message})",
                                timed_out=True)
    if second.schedule is not None:
        return CoalitionOutcome(
            second.schedule, f"{name}: first pass got stuck ({first.message}); re-ran with earliest-deadline urgency"
        )
    return CoalitionOutcome(None, f"{name} got stuck: {first.message}; the instance may still be feasible (try cpsat)")


def _run(problem: CoalitionProblem, policy: Policy, edf: bool, deadline: float | None = None) -> CoalitionOutcome:
    preds: dict[str, set[str]] = {t.id: set() for t in problem.tasks}
    for a, b in problem.precedence:
        preds[b].add(a)
    fail = {r.id: _failure_or_inf(problem, r.id) for r in problem.robots}
    any_failure = any(math.isfinite(f) for f in fail.values())
    payload = {r.id: r.payload for r in problem.robots}
    free_at = dict.fromkeys(fail, 0)
    finish: dict[str, int] = {}
    rows: list[Assignment] = []
    robots = [r.id for r in problem.robots]

    def with_sums(teams: Iterable[tuple[str, ...]]) -> list[tuple[tuple[str, ...], int, float]]:
        return [(team, sum(payload[r] for r in team), min(fail[r] for r in team)) for team in teams]

    # per task, once: (team, summed payload, earliest member failure); the option loop
    # below runs after every start and must not redo these sums (100 robots: ~1000 teams a
    # task). None: too many teams, offered lazily among the free robots (see task_teams).
    teams_of: dict[str, list[tuple[tuple[str, ...], int, float]] | None] = {}
    for task in problem.tasks:
        if past(deadline):
            return CoalitionOutcome(None, TIME_LIMIT_MESSAGE, timed_out=True)
        listed = task_teams(problem, task.id)
        teams_of[task.id] = None if listed is None else with_sums(listed)

    def lasting(until: float) -> list[str]:
        """The robots that do not fail before ``until``."""
        return [r for r in robots if fail[r] >= until]

    def can_finish(task: CoalitionTask, now: int) -> bool:
        """Whether some team can still do ``task`` from ``now`` with no member failing first."""
        listed = teams_of[task.id]
        if listed is not None:
            return any(first_fail >= now + task.duration for _, _, first_fail in listed)
        return problem.has_team_among(task.id, lasting(now + task.duration)) is not False  # undecided: go on

    def latest_start(task: str, now: int) -> float:
        """The last start of ``task`` with a team none of whose members fails first, among
        teams still able to finish it from ``now`` (inf: never forced)."""
        d = problem.task(task).duration
        listed = teams_of[task]
        if listed is not None:
            return max((first_fail - d for _, _, first_fail in listed if first_fail >= now + d), default=-math.inf)
        # the best team's earliest failure is the largest failure time f such that the
        # robots lasting until f still hold a team (one bounded search per distinct time)
        for f in sorted({v for v in fail.values() if v >= now + d}, reverse=True):
            if problem.has_team_among(task, lasting(f)) is not False:
                return f - d
        return -math.inf

    def offered(task: CoalitionTask, busy: set[str], now: int) -> list[tuple[tuple[str, ...], int, float]]:
        """``task``'s teams all free at ``now`` whose members last until it would end."""
        listed = teams_of[task.id]
        if listed is not None:
            return [x for x in listed if x[2] >= now + task.duration and busy.isdisjoint(x[0])]
        free = [r for r in lasting(now + task.duration) if r not in busy]
        return with_sums(problem.teams_among(task.id, free, OFFERED_TEAMS))

    release = {task.id: task.release for task in problem.tasks}
    t = 0
    while len(finish) < len(problem.tasks):
        options: list[Option] | None = None  # the options at t, kept from one pick to the next
        while True:
            if past(deadline):
                return CoalitionOutcome(None, TIME_LIMIT_MESSAGE, timed_out=True)
            if options is None:  # readiness is re-read after a zero-duration task: it ends at once
                ready = [
                    task
                    for task in problem.tasks
                    if task.id not in finish
                    and release[task.id] <= t
                    and all(p in finish and finish[p] <= t for p in preds[task.id])
                ]
                for task in ready:  # dead end: every team able to do it has a member failing too early
                    if not can_finish(task, t):
                        return CoalitionOutcome(
                            None,
                            f"no robot or subteam it can still choose can do task {task.id!r} (ready at {t}, duration "
                            f"{task.duration}): every team able to do it has a robot that fails before it could finish",
                        )
                busy = {r for r, v in free_at.items() if v > t}
                options = [
                    Option(task.id, team, task.duration, load - task.payload, load, t)
                    for task in ready
                    for team, load, _ in offered(task, busy, t)
                ]
            if not options:
                break
            urgent: list[Option] = []
            if any_failure:  # without failures every latest start is unbounded: nothing is urgent
                # once per ready task, not per option (a task has as many options as teams)
                latest = {task: latest_start(task, t) for task in {o.task for o in options}}
                urgent = [o for o in options if latest[o.task] < math.inf]
                if edf and urgent:
                    first = min(latest[o.task] for o in urgent)
                    urgent = [o for o in urgent if latest[o.task] == first]
            pick = policy(urgent or options)
            if pick is None:
                # a later event exists: a robot becomes free or an unstarted task arrives
                if any(v > t for v in free_at.values()) or any(
                    release[tid] > t for tid in release if tid not in finish
                ):
                    break
                return CoalitionOutcome(
                None, f"the policy waited at time {t} with no robot busy and no task to arrive: no event would follow"
            )
            end = t + pick.duration
            finish[pick.task] = end
            for r in pick.team:
                free_at[r] = end
            rows.append(Assignment(pick.task, pick.team, t, end))
            if pick.duration > 0:  # nothing new is ready at t: drop the options the pick used up
                used = set(pick.team)
                options = [o for o in options if o.task != pick.task and used.isdisjoint(o.team)]
            else:
                options = None
        if len(finish) == len(problem.tasks):
            break
        arrivals = (release[tid] for tid in release if tid not in finish)
        future = [v for v in (*free_at.values(), *finish.values(), *arrivals) if v > t]
        if not future:
            left = [task.id for task in problem.tasks if task.id not in finish]
            return CoalitionOutcome(None, f"no event left at time {t} but tasks {left[:10]} are not scheduled")
        t = min(future)
    return CoalitionOutcome(Schedule(assignments=tuple(rows)))


def outcome_result(
    problem: CoalitionProblem, method: str, out: CoalitionOutcome, started: float, metrics: dict | None = None
) -> Result:
    """The Result for ``out``: ``infeasible`` with the reason where that is proven, else
    :func:`~robosched.heuristics.common.heuristic_result` (feasible, or unknown when stuck)."""
    if out.infeasible:
        return infeasible_result(problem, method, started, out.message, metrics)
    return heuristic_result(problem, method, out.schedule, started, message=out.message, metrics=metrics)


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
