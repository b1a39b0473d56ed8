"""Pieces the coalition exact models (CP-SAT, MILP) and failure adaptation share.

Kept apart from either backend so both read a schedule, scale the objective, explain an
infeasibility and re-time a solution in exactly the same way, which is what lets the
tests compare the two models' optima.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction

from robosched.errors import InputError
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.coalition_offers import has_team, offer_teams
from robosched.problems.common import topological_order
from robosched.problems.schedule import Assignment, Schedule
from robosched.result import Result, Status

Team = tuple[str, ...]


@dataclass(frozen=True, slots=True)
class ObjectiveScale:
    """The objective as integers: ``(ms * makespan + rc * resource_cost) / divisor``.

    CP-SAT needs integral coefficients; a decimal ``resource_weight`` such as 0.1 becomes
    ``10 * makespan + 1 * rc`` over 10, exactly (no rounding of the weight). The divisor
    is also the objective's lattice step, which lets a MILP prove optimality with an
    absolute gap below one step.
    """

    ms: int
    rc: int
    divisor: int

    def value(self, makespan: float, resource_cost: float) -> float:
        return (self.ms * makespan + self.rc * resource_cost) / self.divisor


def objective_scale(problem: CoalitionProblem) -> ObjectiveScale:
    if problem.objective == "makespan":
        return ObjectiveScale(1, 0, 1)
    if problem.objective == "resource_cost":
        return ObjectiveScale(0, 1, 1)
    # repr() gives the shortest decimal that round-trips, so 0.1 -> 1/10, not 3602879701896397/2**55.
    w = Fraction(repr(float(problem.resource_weight)))
    if w.denominator > 10**6:
        raise InputError(
            "resource_weight",
            f"{problem.resource_weight!r} needs more than 6 decimal places; the exact models scale it to an integer",
        )
    return ObjectiveScale(w.denominator, w.numerator, w.denominator)


def objective_value(problem: CoalitionProblem, schedule: Schedule) -> float:
    """The problem's objective for ``schedule`` (same arithmetic as the models)."""
    ms = max((a.end for a in schedule.assignments), default=0)
    rc = 0
    for a in schedule.assignments:
        team = tuple(dict.fromkeys(a.robots))
        rc += problem.team_excess(team, a.task)
    return objective_scale(problem).value(ms, rc)


def team_for(problem: CoalitionProblem, task: str, robots: tuple[str, ...]) -> Team | None:
    """The minimal team a schedule row means.

    A row may list a non-minimal team (a heuristic or a file may add a helper): dropping
    the extra robots keeps the schedule feasible and cheaper, so the cheapest minimal
    team inside the row's robots is used. ``None`` if no minimal team fits inside.
    """
    # the minimal teams inside the row's robots, the cheapest first, searched among them
    # (bounded), not filtered out of every team the task has
    inside = offer_teams(problem, task, robots, around=False)
    if not inside:
        return None
    return min(inside, key=lambda t: (problem.team_excess(t, task), len(t), t))


def _useful(problem: CoalitionProblem, robot: str, task: str) -> bool:
    """Whether ``robot`` brings ``task`` a needed capability or payload (else it is in no
    minimal team of it)."""
    r, t = problem.robot(robot), problem.task(task)
    return bool(r.capabilities & t.capabilities) or (r.payload > 0 and t.payload > 0)


def failure_times(problem: CoalitionProblem) -> dict[str, int]:
    out: dict[str, int] = {}
    for f in problem.failures:
        out[f.robot] = min(f.time, out.get(f.robot, f.time))
    return out


def team_can_finish_by(problem: CoalitionProblem, team: Team, finish: int) -> bool:
    fail = failure_times(problem)
    return all(finish <= fail.get(r, finish) for r in team)


def earliest_starts(problem: CoalitionProblem) -> dict[str, int]:
    """Earliest start of every task from its release and precedence (a lower bound on any start)."""
    ids = [t.id for t in problem.tasks]
    est = {t.id: t.release for t in problem.tasks}
    succ: dict[str, list[str]] = {i: [] for i in ids}
    for a, b in problem.precedence:
        succ[a].append(b)
    for tid in topological_order(ids, problem.precedence):
        end = est[tid] + problem.task(tid).duration
        for nxt in succ[tid]:
            est[nxt] = max(est[nxt], end)
    return est


def explain_infeasible(problem: CoalitionProblem) -> str | None:
    """A one-line reason the instance is infeasible, when a cheap one exists.

    The checks: a task every one of whose covering teams contains a robot that fails
    before the task could finish even if started as early as precedence allows; a
    failing robot that every team of some tasks needs, whose work on them alone
    cannot end by its failure time.

    Each check is a bounded search for one team among the robots that last long enough
    (:func:`~robosched.problems.coalition_offers.has_team`), never a list
    of every team (a task may have millions); an undecided search proves nothing.
    """
    est = earliest_starts(problem)
    fail = failure_times(problem)
    robots = [r.id for r in problem.robots]
    first_failure = min(fail.values(), default=math.inf)
    work = sum(t.duration for t in problem.tasks)

    memo: dict[tuple[int, str | None], list[str]] = {}

    def lasting(finish: int, without: str | None = None) -> list[str]:
        key = (finish, without)
        if key not in memo:
            memo[key] = [r for r in robots if r != without and fail.get(r, finish) >= finish]
        return memo[key]

    for t in problem.tasks:
        finish = est[t.id] + t.duration
        if finish <= first_failure:  # every robot lasts: loading found a team among them
            continue
        if has_team(problem, t.id, lasting(finish)) is not False:  # a team, or undecided: no proof
            continue
        # the failing robots that could be in one of its teams (all robots, no failure
        # filter: a team among them exists, as loading checked)
        failed = sorted({r for r in robots if fail.get(r, finish) < finish and _useful(problem, r, t.id)})
        detail = ", ".join(f"{r} at {fail[r]}" for r in failed)
        return (
            f"task {t.id!r} (capabilities {sorted(t.capabilities)}, payload {t.payload}) can finish at {finish} "
            f"at the earliest, but every robot or subteam able to do it includes a robot that fails before "
            f"then ({detail})"
        )
    for r, t_fail in sorted(fail.items()):
        # tasks every usable team of which includes r: no team among the others lasting.
        # Only tasks r can take part in (for the others the robots without r hold a team,
        # as the first check found), and none if all of those together end by t_fail.
        if work <= t_fail:  # all the work ends by then, whatever needs r
            continue
        usable = [t for t in problem.tasks if _useful(problem, r, t.id)]
        if sum(t.duration for t in usable) <= t_fail:
            continue
        needed = [
            t for t in usable
            if has_team(problem, t.id, lasting(est[t.id] + t.duration, without=r)) is False
        ]
        load = sum(t.duration for t in needed)
        if load > t_fail:
            return (
                f"robot {r!r} fails at {t_fail}, but tasks {[t.id for t in needed]} can only be done by teams "
                f"including it and take {load} time units together"
            )
    return None


def presolve_infeasible(problem: CoalitionProblem, method: str) -> Result | None:
    """``infeasible`` with :func:`explain_infeasible`'s reason, before any model is built
    (both exact models start with it, so they name the same reason)."""
    reason = explain_infeasible(problem)
    if reason is None:
        return None
    return Result(
        method=method, status=Status.INFEASIBLE, kind=problem.kind, instance=problem.name,
        solver_status="presolve", message=reason,
    )


def left_shift(
    problem: CoalitionProblem,
    teams: dict[str, Team],
    keys: dict[str, float],
    fixed: dict[str, int] | None = None,
    release: int = 0,
) -> dict[str, int]:
    """Integral earliest starts that keep the solution's team choice and robot orders.

    A MILP returns continuous starts with slack anywhere in its window; rounding them can
    break a precedence. Re-timing along the orders the solution implies (each robot's
    tasks sorted by ``keys``, plus precedence) gives integer starts that are never later,
    so the makespan cannot grow and failure deadlines still hold. ``fixed`` tasks keep
    their starts (failure adaptation's frozen part); the others start at ``release`` (the
    re-plan time) or later, and never before their own task release.
    """
    fixed = fixed or {}
    ids = [t.id for t in problem.tasks]
    topo = {tid: i for i, tid in enumerate(topological_order(ids, problem.precedence))}
    dur = {t.id: t.duration for t in problem.tasks}
    order = sorted(ids, key=lambda t: (keys[t], keys[t] + dur[t], topo[t]))
    rank = {t: i for i, t in enumerate(order)}
    preds: dict[str, set[str]] = {t: set() for t in ids}
    for a, b in problem.precedence:
        preds[b].add(a)
    last_on: dict[str, str] = {}
    for t in order:
        for r in teams[t]:
            if r in last_on:
                preds[t].add(last_on[r])
            last_on[r] = t
    start: dict[str, int] = {}
    for t in order:  # every predecessor has a smaller rank, so it is already timed
        assert all(rank[p] < rank[t] for p in preds[t])
        if t in fixed:
            start[t] = fixed[t]
        else:
            start[t] = max([release, problem.task(t).release] + [start[p] + dur[p] for p in preds[t]])
    return start


def make_schedule(
    problem: CoalitionProblem, teams: dict[str, Team], starts: dict[str, int], **metadata: object
) -> Schedule:
    rows = [
        Assignment(t.id, teams[t.id], int(starts[t.id]), int(starts[t.id]) + t.duration)
        for t in sorted(problem.tasks, key=lambda t: (starts[t.id], t.id))
    ]
    return Schedule(assignments=tuple(rows), metadata=dict(metadata))


def greedy(
    problem: CoalitionProblem,
    fixed: dict[str, tuple[tuple[str, ...], int]] | None = None,
    release: int = 0,
    choices: Mapping[str, Sequence[Team]] | None = None,
) -> tuple[dict[str, Team], dict[str, int]] | None:
    """A quick feasible solution (big-M, default MIP start, adaptation hint), or ``None``.

    Tasks in precedence order; each takes the team that finishes it earliest (ties: least
    excess payload, fewest robots, then the robots' order), after every member is free and within every member's failure time.
    ``fixed`` tasks (robots, start) are kept as they are; the others start at ``release``
    (the re-plan time) or later, and never before their own task release. Returned teams
    of fixed tasks are their robots as given. ``choices``: the teams per task (a restricted
    model's); ``None``: every minimal team, searched for (:func:`_earliest_team`), not listed.
    """
    fixed = fixed or {}
    ids = [t.id for t in problem.tasks]
    preds: dict[str, list[str]] = {t: [] for t in ids}
    for a, b in problem.precedence:
        preds[b].append(a)
    free = {r.id: 0 for r in problem.robots}
    fail = failure_times(problem)
    teams: dict[str, Team] = {}
    starts: dict[str, int] = {}
    for tid, (robots, s) in fixed.items():
        teams[tid], starts[tid] = tuple(robots), s
        for r in robots:
            free[r] = max(free[r], s + problem.task(tid).duration)
    for tid in topological_order(ids, problem.precedence):
        if tid in fixed:
            continue
        d = problem.task(tid).duration
        ready = max([release, problem.task(tid).release] + [starts[p] + problem.task(p).duration for p in preds[tid]])
        best: tuple[int, int, Team] | None = None
        if choices is None:
            best = _earliest_team(problem, tid, ready, free, fail)
        pos = problem._robot_position
        key = None
        for team in () if choices is None else choices[tid]:
            s = max([ready] + [free[r] for r in team])
            if not team_can_finish_by(problem, team, s + d):
                continue
            excess = problem.team_excess(team, tid)
            cand_key = (s + d, excess, len(team), sorted(pos[r] for r in team))
            if key is None or cand_key < key:
                best, key = (s + d, excess, team), cand_key
        if best is None:
            return None
        teams[tid] = best[2]
        starts[tid] = best[0] - d
        for r in best[2]:
            free[r] = best[0]
    return teams, starts


def _earliest_team(
    problem: CoalitionProblem, tid: str, ready: int, free: dict[str, int], fail: dict[str, int]
) -> tuple[int, int, Team] | None:
    """(finish, excess, team) of the minimal team finishing ``tid`` earliest after ``ready``
    (ties: least excess, then the fewest robots, then the robots' order in the instance: the
    offer's cheapest), its members free by then and lasting until
    it ends. Candidate starts in increasing order, ``ready`` and the times robots become
    free: the first at which the robots free by then (and lasting) hold a team is the
    earliest start, and every team starting then is among them, so one bounded search
    per candidate replaces the list of every team: an existence check
    (:func:`~robosched.problems.coalition_offers.has_team`, stopping at the first team)
    skips the candidates without one, and only the first with one is offered its cheapest
    team (:func:`~robosched.problems.coalition_offers.offer_teams` with ``k=1``)."""
    d = problem.task(tid).duration
    for tau in sorted({ready, *(v for v in free.values() if v > ready)}):
        pool = [r for r, v in free.items() if v <= tau and fail.get(r, tau + d) >= tau + d]
        if has_team(problem, tid, pool) is False:  # undecided (None): the offer decides
            continue
        found = offer_teams(problem, tid, pool, k=1, around=False)  # the cheapest: least excess, fewest, first robots
        if found:
            return tau + d, problem.team_excess(found[0], tid), found[0]
    return None


def solution_from_schedule(
    problem: CoalitionProblem, schedule: Schedule
) -> tuple[dict[str, Team], dict[str, int], list[str]]:
    """Teams and starts a warm-start schedule gives, and notes on what could not be used."""
    teams: dict[str, Team] = {}
    starts: dict[str, int] = {}
    notes: list[str] = []
    known = {t.id for t in problem.tasks}
    for a in schedule.assignments:
        if a.task not in known:
            notes.append(f"warm start: unknown task {a.task!r} ignored")
            continue
        team = team_for(problem, a.task, tuple(a.robots))
        if team is None:
            notes.append(f"warm start: robots {list(a.robots)} cannot do task {a.task!r}; team left free")
        else:
            teams[a.task] = team
        starts[a.task] = a.start
    for t in known - set(starts):
        notes.append(f"warm start: task {t!r} missing")
    return teams, starts, notes
