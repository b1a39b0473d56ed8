"""What the temporal CP-SAT and MILP models share: horizon, bounds, cliques, explanations.

Why one module: both exact models must agree on the horizon (so neither declares a
feasible instance infeasible), use the same valid lower bounds, and give the same cheap
infeasibility explanation before any search starts.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

from robosched.problems.common import topological_order
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status
from robosched.stn import TemporalSTN


def remaining(time_limit: float, t0: float, floor: float = 0.05) -> float:
    """What is left of ``time_limit`` since ``t0`` (checks and model building count too)."""
    return max(floor, float(time_limit) - (time.perf_counter() - t0))


def with_setup_time(result: Result, t0: float, solver_started: float) -> Result:
    """Runtime from ``t0`` (model building included); trace times shifted to match."""
    offset = solver_started - t0
    trace = tuple(replace(p, time=p.time + offset) for p in result.trace)
    return replace(result, runtime_s=time.perf_counter() - t0, trace=trace)


def presolve_infeasible(problem: TemporalProblem, method: str, t0: float) -> Result | None:
    """``infeasible`` with :func:`explain_infeasibility`'s reason, before any model is built.

    Both exact models start with this check, so they name the same reason (and report
    the same ``solver_status``) for an instance whose temporal constraints alone fail.
    """
    reason = explain_infeasibility(problem)
    if reason is None:
        return None
    return Result(
        method=method,
        status=Status.INFEASIBLE,
        kind="temporal",
        instance=problem.name,
        runtime_s=time.perf_counter() - t0,
        solver_status="PRESOLVE_STN",
        message=reason,
    )


def safe_horizon(problem: TemporalProblem) -> int:
    """An upper bound on the makespan of *some* optimal schedule, if any schedule exists.

    Fix the robots and the order of every disjunctive pair of a feasible schedule; the
    earliest-time solution of that STN is feasible too, and each event's earliest time is
    minus a shortest path to the origin. Along a simple path only negative edges push
    it later: task durations (at most the longest duration each), waits, one release (the
    path ends at the origin) and negative STN bounds. So their sum bounds the makespan.
    """
    total = sum(max(t.durations.values()) for t in problem.tasks)
    total += sum(max(w.wait, 0) for w in problem.waits)
    total += max((t.release or 0) for t in problem.tasks)
    total += sum(-e.bound for e in problem.stn_edges if e.bound < 0)
    return max(int(total), 1)


def heuristic_horizon(problem: TemporalProblem, schedule: Schedule | None) -> int:
    """``schedule``'s makespan when it passes the validator (a tighter horizon), else :func:`safe_horizon`.

    An invalid schedule proves nothing about the optimum, so it never narrows the horizon.
    """
    if schedule is not None and schedule.assignments:
        from robosched.validate import validate

        if not validate(problem, schedule):
            return max(1, min(safe_horizon(problem), max(a.end for a in schedule.assignments)))
    return safe_horizon(problem)


def greedy_cliques(nodes: list[str], pairs: list[tuple[str, str]]) -> list[tuple[str, ...]]:
    """Cliques of the conflict graph covering every pair (greedy: grow each uncovered edge).

    A no-overlap over a clique propagates (and relaxes) far better than one per pair.
    """
    adj: dict[str, set[str]] = {n: set() for n in nodes}
    for a, b in pairs:
        adj[a].add(b)
        adj[b].add(a)
    order = {n: i for i, n in enumerate(nodes)}
    covered: set[frozenset[str]] = set()
    cliques: list[tuple[str, ...]] = []
    for a, b in sorted(pairs, key=lambda p: -(len(adj[p[0]] & adj[p[1]]))):
        if frozenset((a, b)) in covered:
            continue
        clique = [a, b]
        cands = sorted(adj[a] & adj[b], key=lambda n: (-len(adj[n]), order[n]))
        for c in cands:
            if all(c in adj[m] for m in clique):
                clique.append(c)
        clique.sort(key=order.__getitem__)
        for i in range(len(clique)):
            for j in range(i + 1, len(clique)):
                covered.add(frozenset((clique[i], clique[j])))
        cliques.append(tuple(clique))
    return cliques


def proximity_cliques(problem: TemporalProblem) -> list[tuple[str, ...]]:
    return greedy_cliques(list(problem.task_ids), problem.conflicting_pairs())


@dataclass(frozen=True)
class TemporalBounds:
    """Event windows implied by the STN (with min durations) and simple makespan bounds."""

    earliest_start: dict[str, int]
    latest_finish: dict[str, int | None]  # None: unbounded by the STN
    makespan_lb: int


def temporal_bounds(problem: TemporalProblem) -> TemporalBounds | None:
    """Windows and a makespan lower bound; ``None`` if the STN alone is inconsistent.

    Lower bounds: the longest chain (earliest finish through waits/edges/releases), the
    total minimal work spread over all robots, each proximity clique's total minimal work.
    """
    stn = TemporalSTN.from_problem(problem)
    if not stn.is_consistent():
        return None
    es = {t.id: math.ceil(stn.earliest(f"{t.id}:start") - 1e-9) for t in problem.tasks}
    lf: dict[str, int | None] = {}
    chain = 0
    for t in problem.tasks:
        late = stn.latest(f"{t.id}:finish")
        lf[t.id] = None if math.isinf(late) else math.floor(late + 1e-9)
        chain = max(chain, math.ceil(stn.earliest(f"{t.id}:finish") - 1e-9))
    work = sum(t.min_duration for t in problem.tasks)
    lb = max(chain, math.ceil(work / len(problem.robots)))
    for clique in proximity_cliques(problem):
        lb = max(lb, sum(problem.task(t).min_duration for t in clique))
    return TemporalBounds(es, lf, lb)


def _chains(problem: TemporalProblem) -> tuple[list[str], dict[str, int], dict[str, str | None]]:
    """Tasks in wait order, each one's earliest finish through its chain of waits (shortest
    durations, waits, releases) and the predecessor that sets it (``None``: its release)."""
    ids = list(problem.task_ids)
    order = topological_order(ids, [(w.first, w.second) for w in problem.waits])
    preds: dict[str, list[tuple[str, int]]] = {t: [] for t in ids}
    for w in problem.waits:
        preds[w.second].append((w.first, w.wait))
    finish: dict[str, int] = {}
    via: dict[str, str | None] = {}
    for t in order:
        task = problem.task(t)
        start, best = task.release or 0, None
        for p, w in preds[t]:
            if finish[p] + w > start:
                start, best = finish[p] + w, p
        finish[t], via[t] = start + task.min_duration, best
    return order, finish, via


def failure_infeasibility(problem: TemporalProblem) -> str | None:
    """Check 2 of :func:`explain_infeasibility` alone (robot failures), for the methods
    that do not build a model: a heuristic or a policy that gets stuck proves nothing, but
    with this reason its ``infeasible`` is a proof."""
    if not problem.failures:
        return None
    order, finish, _ = _chains(problem)
    return _failure_reason(problem, {t: finish[t] - problem.task(t).min_duration for t in order})


def explain_infeasibility(problem: TemporalProblem) -> str | None:
    """A cheap, human-readable reason why no schedule exists, or ``None`` if none found.

    1. A deadline below the earliest possible finish through a chain of waits (longest
       path over min durations, waits and releases; the chain is named).
    2. A task that no robot able to do it can finish before that robot fails, even
       started as early as that chain allows (robot failures); or a failing robot that
       alone can do some tasks in time, whose work on them alone ends after its failure.
    3. Otherwise a negative cycle of the STN (waits, deadlines, releases, STN edges, min
       durations), listing the constraints on it.
    Robots' capacity and proximity are not checked here (the exact models prove those).
    """
    order, finish, via = _chains(problem)
    for t in order:
        d = problem.task(t).deadline
        if d is not None and finish[t] > d:
            chain = [t]
            while via[chain[-1]] is not None:
                chain.append(via[chain[-1]])  # type: ignore[arg-type]
            chain.reverse()
            release = problem.task(chain[0]).release
            since = f", from the release {release} of {chain[0]!r}" if release else ""
            return (
                f"deadline {d} of task {t!r} is below its earliest possible finish {finish[t]} "
                f"through the chain {' -> '.join(chain)} (shortest durations plus waits{since})"
            )
    reason = _failure_reason(problem, {t: finish[t] - problem.task(t).min_duration for t in order})
    if reason is not None:
        return reason
    stn = TemporalSTN.from_problem(problem)
    if not stn.is_consistent():
        cycle = stn.negative_cycle() or []
        return "the temporal constraints are inconsistent (negative cycle in the STN): " + "; ".join(cycle)
    return None


def usable_robots(problem: TemporalProblem, task_id: str, earliest_start: int = 0) -> list[str]:
    """The robots able to do ``task_id`` that could end it before they fail, started at
    ``earliest_start`` (or its release, if later)."""
    task = problem.task(task_id)
    start = max(earliest_start, task.release or 0)
    out = []
    for r, d in task.durations.items():
        fail = problem.failure_time(r)
        if fail is None or start + d <= fail:
            out.append(r)
    return out


def _failure_reason(problem: TemporalProblem, earliest_start: dict[str, int]) -> str | None:
    """Why robot failures alone leave no schedule (see :func:`explain_infeasibility`, check 2)."""
    if not problem.failures:
        return None
    usable = {t.id: usable_robots(problem, t.id, earliest_start[t.id]) for t in problem.tasks}
    for t in problem.tasks:
        if usable[t.id]:
            continue
        start = max(earliest_start[t.id], t.release or 0)
        detail = ", ".join(f"{r} fails at {problem.failure_time(r)}, needs {d}" for r, d in t.durations.items())
        return (
            f"task {t.id!r} can start at {start} at the earliest, but every robot able to do it fails "
            f"before it could finish ({detail})"
        )
    for f in problem.failures:
        only = [t for t in problem.tasks if usable[t.id] == [f.robot]]
        load = sum(t.durations[f.robot] for t in only)
        if load > f.time:
            return (
                f"robot {f.robot!r} fails at {f.time}, but tasks {[t.id for t in only]} can only be done in time by it "
                f"and take {load} time units together"
            )
    return None


__all__ = [
    "TemporalBounds",
    "explain_infeasibility",
    "failure_infeasibility",
    "greedy_cliques",
    "heuristic_horizon",
    "presolve_infeasible",
    "proximity_cliques",
    "remaining",
    "safe_horizon",
    "temporal_bounds",
    "usable_robots",
    "with_setup_time",
]
