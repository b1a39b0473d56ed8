"""Methods ``cpsat-lns`` and ``dbgm+lns`` for the coalition kind: a start method's
schedule, then the neighbourhood search on CP-SAT sub-models
(:mod:`robosched.formulations.cpsat.coalition_lns`).

Why above the formulations: the start is another registered method, run by name (a list
scheduler, or DBGM for ``dbgm+lns``), and choosing a method by name is the registry's job
(:mod:`robosched.solve`); the search itself only ever receives a schedule. Why a start:
at 100 robots with teams of 4 the full model has tens of thousands of team literals per
task and is never built, while a list scheduler has a schedule in seconds and every
round of the search keeps a complete, validated one.

The bound is :func:`robosched.analysis.coalition_bounds.objective_lower_bound` (all teams
implicit); the result is ``optimal`` only where the schedule meets it, else ``feasible``.
Where the start has no schedule, a small instance goes to the full CP-SAT model for the
time left; a large one is ``unknown`` with the reason.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

from robosched.analysis.coalition_bounds import objective_lower_bound
from robosched.contract import proves_optimal
from robosched.errors import InputError
from robosched.formulations.cpsat.coalition_lns import DEFAULT_SIZE, SUB_LIMIT_S, LnsOutcome, improve
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Schedule
from robosched.result import Result, Status, TracePoint
from robosched.settings import SolveSettings

METHOD = "cpsat-lns"
DBGM_METHOD = "dbgm+lns"
#: the starts by default: both list schedulers, the better schedule kept (GRP is the better
#: on resource cost, the priority rule on makespan; see docs/studies/coalition-fleet.md)
DEFAULT_START = "grp,priority"
#: the most of the limit the start may take, and the bound
START_SHARE = 0.5
BOUND_SHARE = 0.1
#: where the start has no schedule, instances up to this many tasks go to the full model
FULL_MODEL_MAX_TASKS = 200
#: the search ends this long before the limit, for the result's own checks
MARGIN_S = 0.2
#: the DBGM options ``dbgm+lns`` passes on to its start
DBGM_KEYS = ("matching", "subteams", "checkpoint", "portfolio", "samples", "noise")


def _start(problem: CoalitionProblem, settings: SolveSettings, start: str, share: float,
           options: dict[str, Any]) -> tuple[Result | None, str, dict[str, float | None]]:
    """The start's result (``None`` when the user's warm start is used), its name, and each
    start method's objective. ``start`` may name several methods (comma-separated): each
    runs in what is left of the start's share, and the best schedule starts the search,
    because no one list rule is best on every objective (GRP on resource cost, the priority
    rule on makespan; docs/studies/coalition-fleet.md)."""
    from robosched.solve import solve
    from robosched.validate import validate

    if settings.warm_start is not None and not validate(problem, settings.warm_start):
        return None, "warm_start", {}
    names = start_names(start)
    end = min(settings.left(), share * float(settings.time_limit))
    t_start = time.perf_counter()
    best: tuple[Result, str] | None = None
    failed: Result | None = None
    seen: dict[str, float | None] = {}
    for i, name in enumerate(names):
        budget = end - (time.perf_counter() - t_start)
        if i and budget < 0.05:
            break
        res = solve(problem, name, time_limit=max(0.05, budget), seed=settings.seed, threads=1, **options)
        ok = res.schedule is not None and res.status.has_schedule
        seen[name] = res.objective if ok else None
        if not ok:
            if failed is None or res.status is Status.INFEASIBLE:
                failed = res
            if res.status is Status.INFEASIBLE:  # a proof: no other start can have a schedule
                break
        elif best is None or res.objective < best[0].objective:  # type: ignore[operator]
            best = (res, name)
    if best is not None:
        return best[0], best[1], seen
    return failed, ",".join(names), seen  # type: ignore[return-value]


def start_names(start: str) -> list[str]:
    """The start methods named in ``start`` (comma-separated), in order, without repeats."""
    return list(dict.fromkeys(n.strip() for n in start.split(",") if n.strip()))


def _fallback(problem: CoalitionProblem, settings: SolveSettings, method: str, start: str, first: Result) -> Result:
    """No start schedule: the full model on a small instance, else ``unknown`` with the reason."""
    reason = f"the start method {start!r} gave no schedule ({first.status}: {first.message or 'no reason given'})"
    if first.status is Status.INFEASIBLE:  # the list schedulers say infeasible only with a presolve proof
        return replace(first, method=method)
    if len(problem.tasks) <= FULL_MODEL_MAX_TASKS and settings.left() > 0.05:
        from robosched.solve import solve

        full = solve(problem, "cpsat", time_limit=settings.left(), seed=settings.seed, threads=settings.threads)
        return replace(full, method=method, message="; ".join(x for x in (reason + ", so the full model ran",
                                                                            full.message) if x),
                       metrics={**dict(full.metrics), "start": "cpsat (full model)"})
    return Result(method=method, status=Status.UNKNOWN, kind="coalition", instance=problem.name,
                  runtime_s=time.perf_counter() - settings.started, solver_status=first.solver_status,
                  message=f"{reason}; the neighbourhood search needs one to start from", metrics={"start": start})


def _witness(problem: CoalitionProblem) -> Schedule | None:
    """The fleet generator's list schedule (each task on the earliest-free robots that cover
    it), where it is valid for ``problem``: a start of last resort when the start method ran
    out of its share of the limit (it assumes one capability per task and no failures)."""
    from robosched.generators.coalition_scale import witness_schedule
    from robosched.validate import validate

    if problem.failures or any(len(t.capabilities) != 1 for t in problem.tasks):
        return None
    schedule = witness_schedule(problem)
    return None if validate(problem, schedule) else schedule


def _check(start: str, neighbourhood_size: int, sub_time_limit: float, start_share: float) -> None:
    from robosched.methods.registry import methods_for

    own = (METHOD, DBGM_METHOD)
    names = start_names(start)
    bad = [n for n in names if n in own or n not in methods_for("coalition")]
    if bad or not names:
        known = ", ".join(m for m in methods_for("coalition") if m not in own)
        raise InputError("start", f"expected other registered coalition methods, comma-separated ({known}), "
                         f"got {start!r}")
    if neighbourhood_size < 2 or not sub_time_limit > 0 or not 0 < start_share <= 1:
        raise InputError("options", "neighbourhood_size >= 2, sub_time_limit > 0 and 0 < start_share <= 1 are needed")


def run(problem: CoalitionProblem, settings: SolveSettings, *, method: str, start: str, start_share: float,
        neighbourhood_size: int, sub_time_limit: float, start_options: dict[str, Any]) -> Result:
    """The start, the bound, then the search for the rest of the limit (both methods)."""
    t0 = settings.started
    first, start_name, starts = _start(problem, settings, start, start_share, start_options)
    if first is not None and (first.schedule is None or not first.status.has_schedule):
        witness = None if first.status is Status.INFEASIBLE else _witness(problem)
        if witness is None:
            return _fallback(problem, settings, method, start, first)
        first, start_name = replace(first, schedule=witness), f"witness ({start} gave none)"
    schedule: Schedule = settings.warm_start if first is None else first.schedule  # type: ignore[assignment]
    start_s = time.perf_counter() - t0
    bound = objective_lower_bound(problem, time_limit=max(0.05, min(settings.left(), BOUND_SHARE * settings.time_limit)))
    left = max(0.0, settings.left() - MARGIN_S)
    out = improve(problem, schedule, time_limit=left, seed=settings.seed, bound=bound.value,
                  size=neighbourhood_size, sub_time_limit=sub_time_limit, started=t0)
    result = _result(problem, method, start_name, start_s, first, bound.value, dict(bound.parts), out, t0)
    if len(starts) > 1:
        result = replace(result, metrics={**result.metrics, "start_objectives": starts})
    return result


def _result(problem: CoalitionProblem, method: str, start_name: str, start_s: float, first: Result | None,
            bound: float, parts: dict[str, float], out: LnsOutcome, t0: float) -> Result:
    start_obj = out.trace[0][1]
    trace = [TracePoint(start_s, start_obj, bound, f"start:{start_name}")]
    trace += [TracePoint(s, obj, bound, "lns") for s, obj in out.trace[1:]]
    optimal = proves_optimal(Result(method, Status.FEASIBLE, objective=out.objective, bound=bound))
    metrics: dict[str, Any] = {
        "start": start_name, "start_s": start_s, "start_objective": start_obj, "bound_parts": parts,
        "lns_s": out.seconds, "lns_rounds": out.rounds, "lns_accepted": out.accepted, "lns_improved": out.improved,
        "lns_closed": out.closed, "lns_by_kind": out.by_kind, "lns_stopped": out.stopped,
        "lns_teams_offered": out.teams_offered,
    }
    if first is not None:
        metrics["start_message"] = first.message
    return Result(
        method=method, status=Status.OPTIMAL if optimal else Status.FEASIBLE, kind="coalition", instance=problem.name,
        objective=out.objective, bound=bound, runtime_s=time.perf_counter() - t0,
        schedule=Schedule(out.schedule.assignments, metadata={"method": method}),
        solver_status="BOUND" if optimal else "TIME_LIMIT", trace=tuple(trace), metrics=metrics,
    )


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: CoalitionProblem,
    settings: SolveSettings,
    *,
    start: str = DEFAULT_START,
    start_share: float = START_SHARE,
    neighbourhood_size: int = DEFAULT_SIZE,
    sub_time_limit: float = SUB_LIMIT_S,
) -> Result:
    """The ``cpsat-lns`` method: ``start``'s schedule (or a valid ``warm_start``), then
    :func:`~robosched.formulations.cpsat.coalition_lns.improve` for the rest of the limit.

    Parameters
    ----------
    problem
        The coalition instance.
    settings
        The common settings; the start runs on one thread, and so does each sub-model.
    start
        The registered coalition method whose schedule starts the search, or several
        (comma-separated), each run in turn and the best schedule kept
        (``metrics.start_objectives``); together they may take up to ``start_share`` of
        the limit.
    neighbourhood_size, sub_time_limit
        The neighbourhoods' first size in tasks (it adapts) and CP-SAT's seconds per sub-model.

    Returns
    -------
    Result
        ``feasible`` (``optimal`` at the bound); the trace holds the start's point, then
        one per lower objective of the search.
    """
    _check(start, neighbourhood_size, sub_time_limit, start_share)
    return run(problem, settings, method=METHOD, start=start, start_share=start_share,
               neighbourhood_size=neighbourhood_size, sub_time_limit=sub_time_limit, start_options={})


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve_dbgm(
    problem: CoalitionProblem,
    settings: SolveSettings,
    *,
    start_share: float = START_SHARE,
    neighbourhood_size: int = DEFAULT_SIZE,
    sub_time_limit: float = SUB_LIMIT_S,
    **dbgm: Any,
) -> Result:
    """The ``dbgm+lns`` method: DBGM's schedule (its options ``matching``, ``subteams``,
    ``checkpoint``, ``portfolio``, ``samples``, ``noise``), then the search of
    ``cpsat-lns`` from it for the rest of the limit.

    Parameters
    ----------
    problem, settings
        As for :func:`solve`.
    start_share, neighbourhood_size, sub_time_limit
        As for :func:`solve`; DBGM may take up to ``start_share`` of the limit.
    **dbgm
        DBGM's own options, passed to the ``dbgm`` method.

    Returns
    -------
    Result
        As for :func:`solve`, the start named ``dbgm``.
    """
    unknown = sorted(set(dbgm) - set(DBGM_KEYS))
    if unknown:
        raise InputError("options", f"unknown option(s) {unknown} for {DBGM_METHOD}")
    _check("dbgm", neighbourhood_size, sub_time_limit, start_share)
    return run(problem, settings, method=DBGM_METHOD, start="dbgm", start_share=start_share,
               neighbourhood_size=neighbourhood_size, sub_time_limit=sub_time_limit, start_options=dbgm)


__all__ = ["DBGM_METHOD", "DEFAULT_START", "METHOD", "solve", "solve_dbgm"]
