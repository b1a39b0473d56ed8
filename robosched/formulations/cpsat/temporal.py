"""CP-SAT for the temporal kind (per-robot durations, waits, deadlines, STN, proximity):
solving the model of :mod:`~robosched.formulations.cpsat.temporal_model`.

Why a module apart from the model: how CP-SAT is run on it (a horizon that grows for a
changed model, a first schedule then LNS rounds on large instances, probing off where it
costs more than it gives, the deadlines that explain an infeasibility) is policy, while
the model is the formulation a user extends.

Custom formulations: :func:`build` returns every variable, so a user can add constraints
or change the objective before solving, e.g. "robot 2 may not do task 7 before time 10"
and "minimise makespan plus total finish time"::

    from ortools.sat.python import cp_model
    from robosched.formulations.cpsat.temporal import build, solve_model

    m = build(problem)
    m.model.add(m.start["7"] >= 10).only_enforce_if(m.presence["7", "2"])
    m.model.minimize(10 * m.makespan + sum(m.end.values()))
    result = solve_model(m, time_limit=10, threads=2)
    # a Result of the model that was solved: objective and bound are the custom objective's,
    # and result.metrics["objective_source"] == "custom"
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

from ortools.sat.python import cp_model

from robosched import errors, progress
from robosched.analysis.temporal import (
    heuristic_horizon,
    presolve_infeasible,
    remaining,
    safe_horizon,
    with_setup_time,
)
from robosched.docstrings import shared
from robosched.formulations.cpsat.run import (
    CpOutcome,
    is_maximization,
    model_run,
    objective_changed,
    objective_on_solution,
    run,
)
from robosched.formulations.cpsat.stage_join import join_stage
from robosched.formulations.cpsat.subsolvers import lns_alone_options
from robosched.formulations.cpsat.temporal_model import FAMILIES, METHOD, TemporalCpModel, build
from robosched.formulations.deadline import BuildTimeout, timeout_result
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status
from robosched.settings import SolveSettings
from robosched.threads import resolve_threads

#: a model changed after build() that CP-SAT proves infeasible within the internal
#: horizon is solved again with the horizon this many times larger, at most
#: HORIZON_GROWTHS times (see :func:`solve_model`)
HORIZON_GROWTH = 8
HORIZON_GROWTHS = 3
#: never beyond this (README "Supported magnitudes": CP-SAT's int64 sums stay exact)
MAX_GROWN_HORIZON = 2**40


@shared(passthrough="CP-SAT parameters (e.g. ``relative_gap_limit=0.01``)", read="the task starts",
        source="CP-SAT's solution")
def solve_model(built: TemporalCpModel, settings: SolveSettings | None = None, **options: Any) -> Result:
    """Solve a (possibly user-modified) built model through the shared CP-SAT run layer.

    Objective and bound are the *model's*: the makespan, unless the user replaced the
    objective, in which case ``metrics["objective_source"]`` is ``"custom"`` and
    ``metrics["custom_objective_on_schedule"]`` re-evaluates that objective on the
    returned values. ``infeasible`` is claimed only for the model build() made with a
    horizon of at least :func:`safe_horizon` (the proof then holds for the instance).
    For a model the user changed (rows, variables or domains), that horizon
    is safe for the instance only, not for the additions: a proof of infeasibility
    within it makes the horizon grow (:data:`HORIZON_GROWTH`) and CP-SAT run again in
    the time left, and where none is found the result is ``unknown`` with the reason.
    The warm start (``settings.warm_start``, or the keyword ``warm_start``) hints a model
    that has no hint yet (``metrics["warm_start"]`` says whether CP-SAT took it); if
    CP-SAT finds nothing and it is valid, it is returned with ``source="warm_start"``.

    Parameters
    ----------
    built
        The model from :func:`build`, possibly extended.
    {settings}
        Its warm start, or the run keyword ``warm_start``, is read as above.
    {run_options}

    {solved}
    """
    from robosched.contract import enforce

    run_with, run_keywords = model_run(settings, options, warm_start=True)
    time_limit, warm_start = run_with.time_limit, run_with.warm_start
    if warm_start is not None:
        from robosched.identity import check_warm_start

        check_warm_start(built.problem, warm_start)
        if not (built.model.proto.has_solution_hint() and len(built.model.proto.solution_hint.vars)):
            built.hint(warm_start)
    t0 = time.perf_counter()
    changed = built.changed()

    def solve_once(limit: float) -> CpOutcome:
        return run(built.model, **{**run_keywords, "time_limit": limit}, options=options, source=METHOD)

    out = solve_once(time_limit)
    grown = ""
    if out.status is Status.INFEASIBLE and changed and not built.horizon_given:
        out, grown = _grow_until_feasible(built, out, solve_once, time_limit, t0)
    problem = built.problem
    custom = objective_changed(built.model, built.objective_fingerprint)
    schedule = built.schedule(out.solver) if out.has_solution else None
    status, message, bound = out.status, out.message, out.bound
    objective = out.objective
    source = "solver"
    metrics: dict[str, Any] = out.stats()
    if custom:
        metrics["objective_source"] = "custom"
        if is_maximization(built.model):
            metrics["objective_sense"] = "maximize"
        if out.has_solution:
            metrics["custom_objective_on_schedule"] = objective_on_solution(built.model, out.solver)
    if status is Status.INFEASIBLE:
        if changed:
            # "nothing ends by the horizon" proves every schedule's makespan exceeds it
            status, bound = Status.UNKNOWN, (None if custom else float(built.horizon + 1))
            which = "given" if built.horizon_given else "internal"
            message = (
                f"infeasible within the {which} horizon {built.horizon}: the model has rows, variables or "
                "domains that build() did not make, and a horizon is provably safe for the instance alone, "
                "so this is no proof; pass a larger horizon=... to build()"
            )
        elif built.horizon < safe_horizon(problem):
            status, bound = Status.UNKNOWN, (None if custom else float(built.horizon + 1))
            message = (
                f"no schedule within the given horizon {built.horizon}; the instance may still be feasible "
                f"(a provably safe horizon is {safe_horizon(problem)})"
            )
        else:
            message = (
                "CP-SAT proved that no schedule satisfies all constraints (robot capacity, proximity and robot "
                "failures included)"
            )
    if schedule is None and warm_start is not None and status is Status.UNKNOWN and not custom:
        from robosched.validate import validate

        if not validate(problem, warm_start):
            schedule = warm_start
            objective = float(max(a.end for a in warm_start.assignments))
            status = Status.FEASIBLE
            source = "warm_start"
            message = f"{message}; returning the warm start (CP-SAT found no schedule in time)"
    if out.hint:
        metrics["warm_start"] = out.hint
    if grown:
        metrics["horizon"] = built.horizon
        message = "; ".join(x for x in (message, grown) if x)
    if out.interrupted:
        message = "; ".join(x for x in (message, "interrupted") if x and "interrupted" not in message)
    result = Result(
        method=METHOD,
        status=status,
        kind="temporal",
        instance=problem.name,
        objective=objective,
        bound=bound,
        runtime_s=time.perf_counter() - t0 if grown else out.runtime_s,
        schedule=schedule,
        solver_status=out.solver_status,
        message=message,
        trace=out.trace,
        metrics=metrics,
        source=source,
    )
    return enforce(problem, result)


def _grow_until_feasible(
    built: TemporalCpModel, out: CpOutcome, solve_once: Any, time_limit: float, t0: float
) -> tuple[CpOutcome, str]:
    """Solve a changed model again with a larger horizon while CP-SAT proves it infeasible
    and time is left; the last outcome and a note on the horizon it grew to ("" if none)."""
    first = built.horizon
    for _ in range(HORIZON_GROWTHS):
        left = time_limit - (time.perf_counter() - t0)
        grown = min(built.horizon * HORIZON_GROWTH, MAX_GROWN_HORIZON)
        if left < 0.05 or out.status is not Status.INFEASIBLE or grown <= built.horizon:
            break
        built.grow_horizon(grown)
        out = solve_once(left)
    if built.horizon == first:
        return out, ""
    return out, f"the internal horizon grew from {first} to {built.horizon} for the rows build() did not make"


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TemporalProblem,
    settings: SolveSettings,
    *,
    horizon: int | None = None,
    log_callback: Any = None,
    explain: bool = True,
    **solver_options: Any,
) -> Result:
    """Minimise the makespan with CP-SAT; ``solver_options`` are CP-SAT parameters.

    A cheap check first: an inconsistent STN (a deadline below a chain's earliest finish,
    a negative cycle) gives ``infeasible`` with the reason, without searching. When the
    search proves infeasibility instead (robots, proximity) and ``explain`` is on, the
    message names a small set of deadlines that cannot all be met (:func:`deadline_core`).
    Building the model counts towards ``time_limit``: a build that runs out of it gives
    ``unknown`` ("time limit reached while building the model"), and CP-SAT gets the rest.
    """
    t0 = settings.started
    presolved = presolve_infeasible(problem, METHOD, t0)
    if presolved is not None:
        return presolved
    if horizon is None and settings.warm_start is not None:
        horizon = heuristic_horizon(problem, settings.warm_start)
    share = errors.share(solver_options.pop("lns_share", LNS_SHARE), "lns_share", zero_ok=True)
    probing_off = probing_costs_more(problem, settings.time_limit) and "cp_model_probing_level" not in solver_options
    if probing_off:
        solver_options["cp_model_probing_level"] = 0
    try:
        built = build(problem, horizon, deadline=settings.deadline())
    except BuildTimeout as exc:
        return timeout_result(METHOD, "temporal", problem.name, t0, exc)
    if settings.warm_start is not None:
        built.hint(settings.warm_start)
    t_solver = time.perf_counter()
    staged = settings.warm_start is None and first_then_lns(
        problem, settings.threads, solver_options, settings.time_limit
    )
    interleaved = solver_options.get("interleave_search") is True
    # LNS alone first, unless the caller picked the subsolvers or more than one worker runs
    lns_alone = (share > 0 and resolve_threads(settings.threads) == 1
                 and not {"subsolvers", "ignore_subsolvers"} & set(solver_options))
    first_options: dict[str, Any] = {"stop_after_first_solution": True} if staged else {}
    lns_s = 0.0
    warm = settings.warm_start
    if lns_alone and interleaved and warm is not None and _complete_schedule(problem, warm):
        # LNS needs a schedule to start from: a partial or invalid warm start leaves it out
        lns_s = share * remaining(settings.time_limit, t0)
        first_options = lns_alone_options()
    result = solve_model(
        built,
        settings.stage(lns_s or remaining(settings.time_limit, t0), warm_start=settings.warm_start),
        log_callback=log_callback,
        **solver_options,
        **first_options,
    )
    if staged or interleaved:
        rest = {k: v for k, v in solver_options.items() if k != "interleave_search"}
        lns_left = share * remaining(settings.time_limit, t0) if lns_alone and staged else 0.0
        done = "first solution" if staged else "LNS alone" if lns_s > 0 else "interleaved"
        result = _lns_rounds(
            built, result, t_solver, settings.time_limit, t0, settings.seed, settings.threads, settings.log,
            log_callback, rest, done, lns_left,
        )
    else:
        result = replace(result, metrics={**dict(result.metrics), "cpsat_search": "tree"})
    if probing_off:
        result = replace(result, metrics={**dict(result.metrics), "cp_model_probing_level": 0})
    if result.status is not Status.INFEASIBLE and result.bound is not None and built.makespan_lb > result.bound:
        # a stop before presolve ends can leave CP-SAT's bound at 0; the model's own is valid
        result = replace(result, bound=float(built.makespan_lb))
    if result.status is Status.INFEASIBLE and horizon is None and explain:
        core = deadline_core(problem, time_limit=min(3.0, remaining(settings.time_limit, t0, floor=0.0)))
        if core:
            listed = ", ".join(f"{t} <= {problem.task(t).deadline}" for t in core)
            result = replace(
                result,
                message=f"{result.message}; already these deadlines cannot all be met together: {listed}",
            )
    return with_setup_time(result, t0, t_solver)


#: from this many tasks, on one worker, CP-SAT's interleaved search (LNS) follows a
#: complete schedule: its own first one (:func:`first_then_lns`) or a learned warm start
#: (``gnn+cpsat``); see :func:`lns_pays`
LNS_FROM_TASKS = 150
#: from this many tasks CP-SAT's probing is off (``cp_model_probing_level=0``) unless the
#: caller sets it; see :func:`probing_costs_more`. The staged search's threshold: probing
#: was measured from 200 tasks and at 100, not in between
NO_PROBING_FROM_TASKS = LNS_FROM_TASKS
#: with a time limit of at most this many seconds (a re-planning budget) probing is off
#: at every size; see :func:`probing_costs_more`
NO_PROBING_UP_TO_LIMIT_S = 1.0


def probing_costs_more(problem: TemporalProblem, time_limit: float = 60.0) -> bool:
    """Whether CP-SAT should skip probing on ``problem`` with ``time_limit``: from
    :data:`NO_PROBING_FROM_TASKS` tasks, and with a limit of at most
    :data:`NO_PROBING_UP_TO_LIMIT_S` seconds at any size.

    Why: on this model CP-SAT's probing costs far more wall time than its deterministic
    clock says, so its time limit does not cut it short and the first schedule comes late;
    on small instances with a longer limit some proofs need it, so it stays on there. The
    figures: see docs/studies/temporal-scale.md."""
    return len(problem.tasks) >= NO_PROBING_FROM_TASKS or time_limit <= NO_PROBING_UP_TO_LIMIT_S


#: at most this many interleaved rounds per solve (see :func:`_lns_rounds`)
MAX_LNS_ROUNDS = 4
#: the shortest limit the two stages are used with (measured at 60 s, not below)
LNS_MIN_LIMIT_S = 10.0
#: option ``lns_share``: the part of the interleaved stage's time (one worker) in which
#: CP-SAT runs its LNS neighbourhoods alone, before its tree searches join them (0: never).
#: Why: with one worker the interleaved search gives each full-problem subsolver (a tree
#: search, with or without the LP) its own slice of deterministic time, and on the
#: temporal model one tree-search slice takes many times its deterministic time in wall
#: time, so the neighbourhoods barely run; alone they reach the optimum far sooner. The
#: tree searches are still needed for proofs, hence a share, not all of the time (see
#: docs/studies/temporal-scale.md).
LNS_SHARE = 0.5
def _complete_schedule(problem: TemporalProblem, schedule: Schedule) -> bool:
    """Whether ``schedule`` passes the validator (every task placed, every constraint met)."""
    from robosched.validate import validate

    return not validate(problem, schedule)


def lns_pays(problem: TemporalProblem, threads: int | None) -> bool:
    """Whether CP-SAT's interleaved search should improve a complete schedule of
    ``problem`` rather than one tree search: from :data:`LNS_FROM_TASKS` tasks, on one
    worker (where it was measured; more workers run CP-SAT's own portfolio, LNS
    included). On ScheduleNet's sizes the tree search is better, both after a GNN hint
    and cold (see docs/studies/temporal-scale.md)."""
    return len(problem.tasks) >= LNS_FROM_TASKS and resolve_threads(threads) == 1


def first_then_lns(
    problem: TemporalProblem, threads: int | None, options: dict[str, Any], time_limit: float = 60.0
) -> bool:
    """Whether a cold solve runs in two stages: CP-SAT's tree search to its first schedule,
    then ``interleave_search`` (its LNS neighbourhoods and tree search in turn) hinted
    with it, for the rest of the limit.

    Why: on one worker CP-SAT's only search is a tree search, which improves a large
    schedule a unit at a time; LNS needs a schedule to start from, and interleaving from
    the start delays the first one; the two stages prove many more optima (see
    docs/studies/temporal-scale.md). Only where it was measured: from
    :data:`LNS_FROM_TASKS` tasks (below, the tree search alone is better), on one worker
    (more workers run CP-SAT's own
    portfolio, LNS included), with a limit of :data:`LNS_MIN_LIMIT_S` or more (a
    re-planning budget of a fraction of a second is better spent in one search), and
    never when the caller set the search themselves."""
    chosen = {"interleave_search", "stop_after_first_solution", "num_workers", "num_search_workers"}
    return lns_pays(problem, threads) and time_limit >= LNS_MIN_LIMIT_S and not chosen & set(options)


def _lns_rounds(
    built: TemporalCpModel, result: Result, t_solver: float, time_limit: float, t0: float, seed: int,
    threads: int | None, log: bool, log_callback: Any, options: dict[str, Any], done: str,
    lns_alone_s: float = 0.0,
) -> Result:
    """Run CP-SAT's interleaved search from ``result``'s schedule for the time left: after
    the first stage of :func:`first_then_lns` (``done="first solution"``), or again after an
    interleaved solve that stopped early (``done``: ``"interleaved"``, or ``"LNS alone"``
    when that solve ran the neighbourhoods alone). Each round hints ``built`` with the incumbent and caps the
    makespan at it; the result joins the rounds (trace on one clock, the best schedule,
    the highest bound; ``optimal`` only at the bound).

    Why rounds: with one worker, CP-SAT's interleaved search ends before its time limit
    without a proof, which would leave part of the caller's time unused (see
    docs/studies/temporal-scale.md).

    ``lns_alone_s`` > 0: the first round runs only the LNS neighbourhoods
    (:data:`LNS_SHARE`), for that many seconds. ``metrics.cpsat_search`` lists the stages
    that ran, ``done`` first ("tree" when the first solution's search was all)."""
    staged = done == "first solution"
    stages = [done]
    rounds = 0
    while rounds < MAX_LNS_ROUNDS + (lns_alone_s > 0):
        left = remaining(time_limit, t0)
        if progress.stop_requested():  # Ctrl-C or SIGTERM: no further round
            break
        if result.schedule is None or result.status is not Status.FEASIBLE or left < (0.5 if staged else 1.0):
            break
        built.hint(result.schedule)
        built.model.add(built.makespan <= round(result.objective))  # type: ignore[arg-type]
        built.keep_as_built()  # robosched's own cap, not a user's row
        t_round = time.perf_counter()
        alone = rounds == 0 and lns_alone_s > 0
        extra = lns_alone_options() if alone else {}
        second = solve_model(
            built, time_limit=min(left, lns_alone_s) if alone else left, seed=seed, threads=threads, log=log,
            log_callback=log_callback, warm_start=result.schedule, **{**options, "interleave_search": True, **extra},
        )
        rounds += 1
        if stages[-1] != (kind := "LNS alone" if alone else "interleaved"):
            stages.append(kind)
        joined = join_stage(result, second, t_round - t_solver)
        result = replace(joined, runtime_s=time.perf_counter() - t_solver,
                         metrics={**dict(result.metrics), **dict(second.metrics)})
    search = "tree" if stages == ["first solution"] else ", then ".join(stages)
    metrics = {**dict(result.metrics), "cpsat_search": search, "lns_rounds": rounds}
    return replace(result, metrics=metrics)


def deadline_core(problem: TemporalProblem, time_limit: float = 3.0) -> list[str] | None:
    """A small set of tasks whose deadlines alone make ``problem`` infeasible, or ``None``.

    Why: when robots or proximity (not the STN) make an instance infeasible, the question
    a user asks is "which deadlines must I relax?". Deadlines become assumption literals
    of a CP-SAT model built without them; the solver's sufficient assumptions are then
    shrunk by deletion while the time budget lasts (so the set is small, not always
    minimum). ``None`` if the instance is infeasible even without deadlines, or if
    nothing was proved in time.
    """
    deadlined = [t.id for t in problem.tasks if t.deadline is not None]
    if not deadlined:
        return None
    t0 = time.perf_counter()
    relaxed = TemporalProblem(
        problem.robots,
        tuple(replace(t, deadline=None) for t in problem.tasks),
        problem.waits,
        problem.stn_edges,
        problem.proximity,
        problem.name,
        problem.failures,
    )

    def infeasible_with(subset: list[str]) -> list[str] | None:
        """The sufficient subset of ``subset`` if infeasible, [] if feasible, None if unknown."""
        try:
            built = build(relaxed, deadline=t0 + time_limit)
        except BuildTimeout:
            return None
        lits = {}
        for t in subset:
            lit = built.model.new_bool_var(f"deadline[{t}]")
            built.model.add(built.end[t] <= problem.task(t).deadline).only_enforce_if(lit)  # type: ignore[operator]
            lits[t] = lit
        built.model.clear_objective()
        built.model.add_assumptions(list(lits.values()))
        solver = cp_model.CpSolver()
        solver.parameters.catch_sigint_signal = False  # robosched handles Ctrl-C (see cpsat/run.py)
        solver.parameters.num_workers = 1
        solver.parameters.max_time_in_seconds = max(0.05, time_limit - (time.perf_counter() - t0))
        code = solver.solve(built.model)
        if code == cp_model.INFEASIBLE:
            index = {lit.index: t for t, lit in lits.items()}
            # empty: infeasible even without these deadlines, so they explain nothing
            return [index[i] for i in solver.sufficient_assumptions_for_infeasibility() if i in index] or None
        return [] if code in (cp_model.FEASIBLE, cp_model.OPTIMAL) else None

    core = infeasible_with(deadlined)
    if not core:
        return None
    for t in list(core):  # deletion: drop every deadline the rest still cannot meet without
        if time.perf_counter() - t0 > time_limit or len(core) == 1:
            break
        rest = [x for x in core if x != t]
        smaller = infeasible_with(rest)
        if smaller:  # still infeasible without t's deadline: t is not needed
            core = [x for x in rest if x in smaller] or rest
    return core


__all__ = ["FAMILIES", "TemporalCpModel", "build", "deadline_core", "solve", "solve_model"]
