"""Method ``cpsat-lns``: a start method's schedule, then the neighbourhood search on CP-SAT
sub-models (:mod:`robosched.formulations.cpsat.temporal_lns`).

Why above the formulations: the start is another registered method, run by name, and
choosing a method by name is the registry's job (:mod:`robosched.solve`); the search
itself only ever receives a schedule. Why a start heuristic: at warehouse sizes the full
model needs most of a minute for a first schedule, while a list scheduler has one in
seconds, and every round of the search keeps a complete, validated schedule.

The result is ``feasible`` with the bound of
:func:`robosched.analysis.temporal_bounds.makespan_lower_bound`, ``optimal`` only where
the schedule meets that bound. Where the start has no schedule, a small instance goes to
the full CP-SAT model for the time left; a large one is ``unknown`` with the reason.
"""

from __future__ import annotations

import contextlib
import time
from dataclasses import replace
from typing import Any

from robosched.analysis.temporal_bounds import makespan_lower_bound
from robosched.docstrings import shared
from robosched.errors import InputError
from robosched.formulations.cpsat.temporal_lns import DEFAULT_SIZE, SUB_LIMIT_S, improve
from robosched.formulations.cpsat.temporal_lns.engine import Choose, LnsOutcome
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status, TracePoint
from robosched.settings import SolveSettings

METHOD = "cpsat-lns"
#: the start method by default: the fastest list scheduler with a complete schedule at
#: 1,000 tasks (see docs/studies/temporal-lns.md)
DEFAULT_START = "priority"
#: list schedulers tried in turn where the start gives no schedule: one rule's dead end is
#: not another's (on t1k-r50-0008 of seed 3400 ``priority`` is stuck after 997 of 1,000
#: tasks and ``edf`` schedules all of them; docs/studies/temporal-warehouse.md)
FALLBACK_STARTS = ("priority", "edf")
#: the most of the limit the start may take, and the bound's LP
START_SHARE = 0.5
BOUND_SHARE = 0.05
#: where the start has no schedule, instances up to this many tasks go to the full model
FULL_MODEL_MAX_TASKS = 200
#: the search ends this long before the limit, for the result's own checks
MARGIN_S = 0.1


def _start(problem: TemporalProblem, settings: SolveSettings, start: str, share: float) -> tuple[Result | None, str]:
    """The start's result (``None`` when the user's warm start is used) and its name."""
    from robosched.solve import solve
    from robosched.validate import validate

    if settings.warm_start is not None and not validate(problem, settings.warm_start):
        return None, "warm_start"
    end = min(settings.left(), share * float(settings.time_limit))
    t_start = time.perf_counter()
    first = solve(problem, start, time_limit=max(0.05, end), seed=settings.seed, threads=1)
    if (first.schedule is not None and first.status.has_schedule) or first.status is Status.INFEASIBLE:
        return first, start
    tried = [start]
    for name in (n for n in FALLBACK_STARTS if n != start):
        budget = end - (time.perf_counter() - t_start)
        if budget < 0.05:
            break
        res = solve(problem, name, time_limit=budget, seed=settings.seed, threads=1)
        if res.schedule is not None and res.status.has_schedule:
            why = f"{', '.join(tried)} gave no schedule ({first.message or first.status}), so {name} started the search"
            return replace(res, message="; ".join(x for x in (why, res.message) if x)), f"{name} ({start} gave none)"
        tried.append(name)
    return first, start


def _fallback(problem: TemporalProblem, settings: SolveSettings, start: str, first: Result) -> Result:
    """No start schedule: the full model on a small instance, else ``unknown`` with the reason."""
    reason = f"the start method {start!r} gave no schedule ({first.status}: {first.message or 'no reason given'})"
    if len(problem.tasks) <= FULL_MODEL_MAX_TASKS and settings.left() > 0.05:
        from robosched.solve import solve

        full = solve(problem, "cpsat", time_limit=settings.left(), seed=settings.seed, threads=settings.threads)
        return replace(full, method=METHOD, message="; ".join(x for x in (reason + ", so the full model ran",
                                                                            full.message) if x),
                       metrics={**dict(full.metrics), "start": "cpsat (full model)"})
    if first.status is Status.INFEASIBLE:
        return replace(first, method=METHOD)
    return Result(method=METHOD, status=Status.UNKNOWN, kind="temporal", instance=problem.name,
                  runtime_s=time.perf_counter() - settings.started, solver_status=first.solver_status,
                  message=f"{reason}; the neighbourhood search needs one to start from", metrics={"start": start})


def _check(start: str, workers: int, neighbourhood_size: int, sub_time_limit: float) -> None:
    from robosched.methods.registry import methods_for

    if start == METHOD or start not in methods_for("temporal"):
        known = ", ".join(m for m in methods_for("temporal") if m != METHOD)
        raise InputError("start", f"expected another registered temporal method ({known}), got {start!r}")
    if workers < 1 or neighbourhood_size < 2 or not sub_time_limit > 0:
        raise InputError("options", "workers >= 1, neighbourhood_size >= 2 and sub_time_limit > 0 are needed")


# registered in robosched.methods; the call is robosched.methods.registry.Method
@shared(note="the start runs on one thread")
def solve(
    problem: TemporalProblem,
    settings: SolveSettings,
    *,
    start: str = DEFAULT_START,
    workers: int = 1,
    cluster: str | None = None,
    neighbourhood_size: int = DEFAULT_SIZE,
    sub_time_limit: float = SUB_LIMIT_S,
    start_share: float = START_SHARE,
    choose: Choose | None = None,
) -> Result:
    """The ``cpsat-lns`` method: ``start``'s schedule (or a valid ``warm_start``), then
    :func:`~robosched.formulations.cpsat.temporal_lns.improve` for the rest of the limit.

    {method}
    start
        A registered temporal method whose schedule starts the search; it may take up to
        ``start_share`` of the limit. Where it gives no schedule, the list schedulers of
        :data:`FALLBACK_STARTS` are tried in turn in what is left of that share.
    workers, cluster
        Neighbourhoods solved at once; more than one (or a ``cluster``: a Dask scheduler
        address or ``local:N``) runs them as jobs on :mod:`robosched.executors`.
    neighbourhood_size, sub_time_limit
        The neighbourhoods' first size in tasks (it adapts) and CP-SAT's seconds per sub-model.
    choose
        A neighbourhood proposer (see :mod:`robosched.formulations.cpsat.temporal_lns.engine`).

    Returns
    -------
    Result
        ``feasible`` (``optimal`` at the bound); the trace holds the start's point, then
        one per lower makespan of the search.
    """
    _check(start, workers, neighbourhood_size, sub_time_limit)
    t0 = settings.started
    first, start_name = _start(problem, settings, start, start_share)
    if first is not None and (first.schedule is None or not first.status.has_schedule):
        return _fallback(problem, settings, start, first)
    # where a fallback started the search, its result's message says why
    message = first.message if first is not None and start_name != start else ""
    schedule: Schedule = settings.warm_start if first is None else first.schedule  # type: ignore[assignment]
    start_s = time.perf_counter() - t0
    bound = makespan_lower_bound(problem, time_limit=max(0.05, min(settings.left(), BOUND_SHARE * settings.time_limit)))
    out = _search(problem, settings, schedule, bound.value, workers, cluster, neighbourhood_size, sub_time_limit,
                  choose)
    start_obj = max(a.end for a in schedule.assignments)
    trace = [TracePoint(start_s, float(start_obj), bound.value, f"start:{start_name}")]
    trace += [TracePoint(s, float(m), bound.value, "lns") for s, m in out.trace[1:]]
    optimal = out.makespan <= bound.value
    metrics: dict[str, Any] = {
        "start": start_name, "start_s": start_s, "start_makespan": start_obj, "bound_parts": dict(bound.parts),
        "lns_s": out.seconds, "lns_rounds": out.rounds, "lns_accepted": out.accepted, "lns_improved": out.improved,
        "lns_closed": out.closed, "lns_conflicts": out.conflicts, "lns_by_kind": out.by_kind,
        "lns_stopped": out.stopped, "workers": workers, "cluster": cluster or "",
    }
    return Result(
        method=METHOD, status=Status.OPTIMAL if optimal else Status.FEASIBLE, kind="temporal", instance=problem.name,
        objective=float(out.makespan), bound=bound.value, runtime_s=time.perf_counter() - t0, message=message,
        schedule=Schedule(out.schedule.assignments, metadata={"method": METHOD}),
        solver_status="BOUND" if optimal else "TIME_LIMIT", trace=tuple(trace), metrics=metrics,
    )


def _search(problem: TemporalProblem, settings: SolveSettings, schedule: Schedule, bound: float, workers: int,
            cluster: str | None, size: int, sub_limit: float, choose: Choose | None) -> LnsOutcome:
    """The neighbourhood search for the time left, on an executor when asked for one."""
    from robosched.executors import open_engine

    left = max(0.0, settings.left() - MARGIN_S)
    with contextlib.ExitStack() as stack:
        engine = None
        if workers > 1 or cluster:
            engine = open_engine(workers, cluster)
            stack.callback(engine.close)
            slots, _ = engine.slots()
            workers = max(workers, slots or workers)
        return improve(problem, schedule, time_limit=left, seed=settings.seed, bound=bound, choose=choose,
                       engine=engine, workers=workers, size=size, sub_time_limit=sub_limit, started=settings.started)


__all__ = ["DEFAULT_START", "METHOD", "solve"]
