"""An independent exact optimum for tiny coalition instances (tests only).

Written from the problem statement (the validator's rules), not from
``robosched.analysis.coalition`` or ``CoalitionProblem.feasible_teams``: it
reads only the raw robot and task fields, so a bug shared by the CP-SAT and MILP models
(which both use ``robosched.analysis.coalition``) cannot hide here.

Why it is optimal (every objective is ``a * makespan + b * resource_cost``, a, b >= 0):

* Teams. Any team covering a task contains a *minimal* covering team (drop robots while
  it still covers). Using the minimal one keeps the schedule feasible (fewer robots busy,
  fewer failure deadlines) and its excess payload is no larger (payloads are >= 0). So
  some optimum uses minimal teams only, and we enumerate those (computed here from the
  raw fields).
* Times. Fix the teams; the resource cost is then fixed, so the best schedule minimises
  the makespan, a regular objective. Take any feasible schedule S and list its tasks by
  (start, topological rank), a precedence-consistent order. The serial generation
  scheme with insertion (each task in that order at the earliest time >= its
  predecessors' ends at which every team member is free of the tasks placed so far)
  starts every task no later than S does (induction: the tasks placed before it end no
  later than in S, and in S they do not overlap its slot), so every end, the makespan
  and every failure deadline (a task ends by its members' failure times) hold too.
  Enumerating every order and every team choice with that scheme therefore meets an
  optimal schedule. (With zero-duration tasks, which may touch another task's interval
  on a shared robot but not sit strictly inside it, list ties in start with the
  zero-duration tasks first: still precedence-consistent, and the induction holds.)
  Branch and bound only cuts a branch whose lower bound (its current
  makespan and resource cost, plus the cheapest excess of every task still to place)
  is no better than a schedule already found.

:func:`exhaustive` is a slower second check of the same optimum with no dominance
argument at all: every covering team (minimal or not) and every start in a time grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from itertools import combinations, product

from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Assignment, Schedule


@dataclass(frozen=True)
class Optimum:
    value: Fraction
    makespan: int
    resource_cost: int
    schedule: Schedule


def _weights(problem: CoalitionProblem) -> tuple[Fraction, Fraction]:
    if problem.objective == "makespan":
        return Fraction(1), Fraction(0)
    if problem.objective == "resource_cost":
        return Fraction(0), Fraction(1)
    return Fraction(1), Fraction(str(problem.resource_weight))


def _covers(problem: CoalitionProblem, team: tuple[str, ...], task) -> bool:
    robots = {r.id: r for r in problem.robots}
    caps: set[str] = set()
    for r in team:
        caps |= set(robots[r].capabilities)
    return set(task.capabilities) <= caps and sum(robots[r].payload for r in team) >= task.payload


def covering_teams(problem: CoalitionProblem, task, minimal: bool = True) -> list[tuple[str, ...]]:
    ids = [r.id for r in problem.robots]
    out = [
        team
        for k in range(1, min(problem.max_team_size, len(ids)) + 1)
        for team in combinations(ids, k)
        if _covers(problem, team, task)
    ]
    if minimal:
        out = [t for t in out if not any(set(o) < set(t) for o in out)]
    return out


def _fail(problem: CoalitionProblem) -> dict[str, int]:
    fail: dict[str, int] = {}
    for f in problem.failures:
        fail[f.robot] = min(f.time, fail.get(f.robot, f.time))
    return fail


def optimum(problem: CoalitionProblem) -> Optimum | None:
    """The optimum (``None``: infeasible) by branch and bound over (order, team)."""
    a, b = _weights(problem)
    tasks = {t.id: t for t in problem.tasks}
    payload = {r.id: r.payload for r in problem.robots}
    fail = _fail(problem)
    teams = {}
    for t in problem.tasks:
        opts = []
        for team in covering_teams(problem, t):
            deadline = min((fail[r] for r in team if r in fail), default=None)
            if deadline is not None and t.duration > deadline:
                continue
            opts.append((sum(payload[r] for r in team) - t.payload, team, deadline))
        teams[t.id] = sorted(opts)
    if any(not v for v in teams.values()):
        return None
    preds = {t: set() for t in tasks}
    for x, y in problem.precedence:
        preds[y].add(x)
    min_excess = {t: teams[t][0][0] for t in tasks}

    best: list = [None]  # (value, ms, rc, rows)
    busy: dict[str, list[tuple[int, int]]] = {r.id: [] for r in problem.robots}
    end: dict[str, int] = {}
    rows: list[Assignment] = []

    def earliest(task_id: str, team: tuple[str, ...]) -> int:
        """The earliest start >= the predecessors' ends at which ``[c, c + d)`` overlaps
        no placed interval of a member, overlap as the validator defines it (``c < e and
        s < c + d``: a zero-duration task may touch an interval but not sit inside it).
        The earliest such ``c`` is the ready time or the end of a blocking interval."""
        d = tasks[task_id].duration
        t = max((end[p] for p in preds[task_id]), default=0)
        cands = sorted({t} | {e for r in team for (_, e) in busy[r] if e > t})
        for c in cands:
            if all(not (c < e and s < c + d) for r in team for (s, e) in busy[r]):
                return c
        raise AssertionError("unreachable: the latest end is always free")

    def dfs(ms: int, rc: int, rest_excess: int) -> None:
        if best[0] is not None and a * ms + b * (rc + rest_excess) >= best[0][0]:
            return
        if len(end) == len(tasks):
            best[0] = (a * ms + b * rc, ms, rc, list(rows))
            return
        for tid in tasks:
            if tid in end or not preds[tid] <= end.keys():
                continue
            d = tasks[tid].duration
            for excess, team, deadline in teams[tid]:
                s = earliest(tid, team)
                if deadline is not None and s + d > deadline:
                    continue
                end[tid] = s + d
                for r in team:
                    busy[r].append((s, s + d))
                rows.append(Assignment(tid, team, s, s + d))
                dfs(max(ms, s + d), rc + excess, rest_excess - min_excess[tid])
                rows.pop()
                for r in team:
                    busy[r].pop()
                del end[tid]

    dfs(0, 0, sum(min_excess.values()))
    if best[0] is None:
        return None
    value, ms, rc, found = best[0]
    return Optimum(value, ms, rc, Schedule(assignments=tuple(found)))


def exhaustive(problem: CoalitionProblem) -> Fraction | None:
    """The optimum by plain enumeration: every covering team (minimal or not) per task and
    every start in ``0 .. sum of durations`` (an optimal makespan never needs a later
    start). Only for 2-3 tasks with short durations."""
    a, b = _weights(problem)
    payload = {r.id: r.payload for r in problem.robots}
    fail = _fail(problem)
    ts = list(problem.tasks)
    horizon = sum(t.duration for t in ts)
    best: Fraction | None = None
    team_opts = [covering_teams(problem, t, minimal=False) for t in ts]
    for choice in product(*team_opts):
        rc = sum(sum(payload[r] for r in team) - t.payload for team, t in zip(choice, ts, strict=True))
        for starts in product(*(range(horizon - t.duration + 1) for t in ts)):
            ends = [s + t.duration for s, t in zip(starts, ts, strict=True)]
            idx = {t.id: i for i, t in enumerate(ts)}
            if any(starts[idx[y]] < ends[idx[x]] for x, y in problem.precedence):
                continue
            ok = all(ends[i] <= fail[r] for i, team in enumerate(choice) for r in team if r in fail)
            for i, j in combinations(range(len(ts)), 2):
                if not ok:
                    break
                if set(choice[i]) & set(choice[j]) and starts[i] < ends[j] and starts[j] < ends[i]:
                    ok = False
            if not ok:
                continue
            value = a * max(ends, default=0) + b * rc
            if best is None or value < best:
                best = value
    return best
