"""Exact optimum of a tiny temporal instance by enumeration, independent of robosched's models.

Semantics (robosched/problems/temporal.py): task ``t`` on robot ``r`` runs exactly
``durations[r]``; starts >= 0 and >= release; finish <= deadline; ``second`` starts at
least ``wait`` after ``first`` finishes; STN edge ``X_target - X_source <= bound`` over
start/finish events and the origin (time 0); one task at a time per robot; located tasks
within the proximity threshold never overlap (intervals are half-open). Objective:
makespan = latest finish. Integer times.

Why enumeration is exact: take any feasible schedule and sort its tasks by start time
(durations are >= 1 here, so two tasks that may not overlap are ordered by start). That
order, with the schedule's robots, turns every disjunction (same robot, proximity pair)
into a precedence ``start(later) >= finish(earlier)``. All constraints are then
difference constraints, whose least solution (longest paths from the origin,
Bellman-Ford) is feasible whenever any solution is and minimises every event time at once,
so its makespan is at most the schedule's. Enumerating every robot assignment and every
order of the tasks (deduplicated by the precedences they induce) therefore finds the
optimum. Exponential: for <= 6 tasks.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from robosched.problems.schedule import Assignment, Schedule
from robosched.problems.temporal import TemporalProblem

Edge = tuple[int, int, int]  # (u, v, w): x[v] >= x[u] + w


@dataclass
class BruteResult:
    makespan: int | None  # None: infeasible
    schedule: Schedule | None
    candidates: int  # difference systems solved


def _conflict_pairs(problem: TemporalProblem) -> set[frozenset[str]]:
    """Located pairs that may not overlap, computed here from the definition."""
    prox = problem.proximity
    if prox is None:
        return set()
    located = [t for t in problem.tasks if t.location is not None]
    out = set()
    for a, b in itertools.combinations(located, 2):
        d = [abs(x - y) for x, y in zip(a.location, b.location)]  # type: ignore[arg-type]
        dist = {"manhattan": sum(d), "chebyshev": max(d), "euclidean": math.sqrt(sum(x * x for x in d))}[prox.metric]
        if dist <= prox.threshold:
            out.add(frozenset((a.id, b.id)))
    return out


def least_solution(n_nodes: int, edges: list[Edge]) -> list[int] | None:
    """Least x >= 0 with x[0] == 0 meeting every edge, or None (positive cycle, or the
    origin pushed above 0)."""
    x = [0] * n_nodes
    for _ in range(n_nodes + 1):
        changed = False
        for u, v, w in edges:
            if x[u] + w > x[v]:
                x[v] = x[u] + w
                changed = True
        if x[0] > 0:
            return None
        if not changed:
            return x
    return None


def solve_bruteforce(problem: TemporalProblem) -> BruteResult:
    tasks = list(problem.tasks)
    n = len(tasks)
    idx = {t.id: i for i, t in enumerate(tasks)}
    S = lambda i: 1 + 2 * i  # noqa: E731 - node of task i's start
    F = lambda i: 2 + 2 * i  # noqa: E731 - node of task i's finish

    def node(ev) -> int:  # type: ignore[no-untyped-def]
        if ev.task is None:
            return 0
        return S(idx[ev.task]) if ev.point == "start" else F(idx[ev.task])

    fixed: list[Edge] = []
    for i, t in enumerate(tasks):
        fixed.append((0, S(i), t.release or 0))
        if t.deadline is not None:
            fixed.append((F(i), 0, -t.deadline))
    for w in problem.waits:
        fixed.append((F(idx[w.first]), S(idx[w.second]), w.wait))
    for e in problem.stn_edges:  # x_t - x_s <= b  <=>  x_s >= x_t - b
        fixed.append((node(e.target), node(e.source), -e.bound))
    proximity = _conflict_pairs(problem)

    best: tuple[int, list[int], tuple[str, ...]] | None = None
    count = 0
    for robots in itertools.product(*[sorted(t.durations) for t in tasks]):
        base = list(fixed)
        for i, t in enumerate(tasks):
            d = t.durations[robots[i]]
            base += [(S(i), F(i), d), (F(i), S(i), -d)]
        pairs = [
            (i, j)
            for i, j in itertools.combinations(range(n), 2)
            if robots[i] == robots[j] or frozenset((tasks[i].id, tasks[j].id)) in proximity
        ]
        seen: set[frozenset[tuple[int, int]]] = set()
        for order in itertools.permutations(range(n)):
            pos = {k: p for p, k in enumerate(order)}
            prec = frozenset((i, j) if pos[i] < pos[j] else (j, i) for i, j in pairs)
            if prec in seen:
                continue
            seen.add(prec)
            count += 1
            x = least_solution(1 + 2 * n, base + [(F(a), S(b), 0) for a, b in prec])
            if x is None:
                continue
            ms = max(x[F(i)] for i in range(n))
            if best is None or ms < best[0]:
                best = (ms, x, robots)
    if best is None:
        return BruteResult(None, None, count)
    ms, x, robots = best
    sched = Schedule(tuple(Assignment(t.id, (robots[i],), x[S(i)], x[F(i)]) for i, t in enumerate(tasks)))
    return BruteResult(ms, sched, count)
