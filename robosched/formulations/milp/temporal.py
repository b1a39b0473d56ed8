"""MILP (Pyomo) model of the temporal kind, solved by HiGHS through highspy by default.

Why this shape: an assignment binary ``x[t, r]`` per eligible robot, continuous start/end
``s[t]``/``e[t]``, one ordering binary ``y[t, u]`` (1: t before u) per pair of tasks that
may clash (they share an eligible robot, or the proximity rule applies) and whose order is
not already forced by the STN, and a continuous "same robot" indicator ``z[t, u]``
(>= x[t, r] + x[u, r] - 1) so each pair needs two big-M rows instead of two per robot.
Big-Ms are per pair from the STN windows inside a tight horizon (a valid warm start's
makespan when given). Redundant rows (total work <= |robots| Cmax, per-robot load, per-
clique work, STN windows) tighten the LP bound. A robot failing at ``T`` bounds the end
of each task it does: ``e[t] <= T + (lf[t] - T)(1 - x[t, r])``, with ``x[t, r]`` fixed to 0
where even the earliest start cannot end by ``T``, and its load is at most ``T``.

Components: ``x``, ``s``, ``e``, ``y`` (``m.Y_PAIRS``), ``z`` (``m.Z_PAIRS``), ``Cmax``,
``makespan_obj``. Custom formulation example (robot "2" may not do task "7", minimise
makespan plus total finish time)::

    import pyomo.environ as pyo
    from robosched.formulations.milp.temporal import build, solve_model

    m = build(problem)
    m.x["7", "2"].fix(0)
    m.makespan_obj.deactivate()
    m.custom = pyo.Objective(expr=10 * m.Cmax + sum(m.e[t] for t in m.TASKS))
    result = solve_model(m, problem, time_limit=10)

The constraint families (:data:`FAMILIES`) are in :mod:`.temporal_families`.

Solvers: ``solver="highs"`` (default; Pyomo's appsi HiGHS interface: MIP start, best
bound, highspy callbacks for the anytime trace) or any Pyomo ``SolverFactory`` name
(``"cbc"``, ``"gurobi"``, ...) where installed.
"""

from __future__ import annotations

import math
import time
from typing import Any

import pyomo.environ as pyo

from robosched.analysis.temporal import (
    heuristic_horizon,
    presolve_infeasible,
    safe_horizon,
    with_setup_time,
)
from robosched.docstrings import shared
from robosched.errors import InputError
from robosched.formulations.deadline import BuildTimeout, Deadline, deadline_of, timeout_result
from robosched.formulations.milp.common import (
    check_highs_options,
    maximizing,
    model_fingerprint,
    quiet_rule_errors,
    solve_pyomo,
)
from robosched.formulations.milp.temporal_families import (
    FAMILIES,
    ROW_COST_S,
    _Build,
    _check_fits,
    _pairs,
    _windows,
    _z_rows,
)
from robosched.problems.schedule import Assignment, Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status, TracePoint
from robosched.settings import SolveSettings, run_settings
from robosched.stn import TemporalSTN

METHOD = "milp"
#: the options of :func:`solve` that are not HiGHS's
OWN_OPTIONS = ("solver", "horizon")


@shared()
def build(
    problem: TemporalProblem, horizon: int | None = None, *, deadline: Deadline | float | None = None
) -> pyo.ConcreteModel:
    """Build the Pyomo model (see the module docstring for its components): the
    constraint families of :data:`FAMILIES`, in that order, minimising ``Cmax``.

    The deadline is checked while the STN's windows are computed, between the families
    and every few rows inside the pairwise ones, and the build stops at once where its
    row count times :data:`ROW_COST_S` exceeds the time left.

    Parameters
    ----------
    problem
        The temporal instance.
    horizon
        The big-M horizon; ``None``: :func:`safe_horizon`.
    {deadline}

    {pyomo_model}
    """
    if not isinstance(problem, TemporalProblem):
        raise InputError("problem", f"expected a temporal problem, got {getattr(problem, 'kind', type(problem).__name__)}")
    h = safe_horizon(problem) if horizon is None else int(horizon)
    if h < 0:
        raise InputError("horizon", f"must be >= 0, got {h}")
    dl = deadline_of(deadline)
    dl.total = len(FAMILIES)
    dl.check()
    stn, w = _windows(problem, h, dl)
    dl.check()
    dur = {(t.id, r): d for t in problem.tasks for r, d in t.durations.items()}
    pairs = _pairs(problem, w)
    _check_fits(problem, pairs, dl)
    ids = list(problem.task_ids)
    y_pairs = [(ids[i], ids[j]) for i, j in zip(pairs.y[0].tolist(), pairs.y[1].tolist())]
    z_pairs = [(ids[i], ids[j]) for i, j in zip(pairs.z[0].tolist(), pairs.z[1].tolist())]
    dl.check()
    m = pyo.ConcreteModel(name=problem.name)
    b = _Build(problem, m, h, stn, w.es, w.lf, ids, dur, y_pairs, z_pairs, _z_rows(problem, pairs, ids), dl)
    with quiet_rule_errors(dl):
        dl.run(FAMILIES, b)
    m.makespan_obj = pyo.Objective(expr=m.Cmax, sense=pyo.minimize)
    m.horizon_given = horizon is not None
    m.baseline = model_fingerprint(m)  # to tell a model the user changed (see solve_model)
    return m


def _check_model_of(m: pyo.ConcreteModel, problem: TemporalProblem) -> None:
    """Refuse a model that :func:`build` made for another instance than ``problem``."""
    if not isinstance(problem, TemporalProblem):
        raise InputError("problem", f"expected a temporal problem, got {getattr(problem, 'kind', type(problem).__name__)}")
    eligible = {(t.id, r) for t in problem.tasks for r in t.durations}
    if set(m.TASKS) != set(problem.task_ids) or set(m.ELIGIBLE) != eligible:
        raise InputError(
            "problem",
            f"the model was built for another instance ({m.name!r}) than {problem.name!r}: its tasks or robots differ",
        )


def changed(m: pyo.ConcreteModel) -> bool:
    """Whether ``m`` has rows, variables or bounds that :func:`build` did not make."""
    baseline = getattr(m, "baseline", "")
    return bool(baseline) and model_fingerprint(m) != baseline


def first_of_pair(start: dict[str, float], end: dict[str, float], a: str, b: str) -> int:
    """The ordering binary ``y[a, b]`` of a schedule: 1 when ``a`` ends before ``b``
    starts, 0 when ``b`` ends before ``a`` starts; when they overlap (allowed on
    different robots without proximity), 1 when ``a`` starts no later."""
    if end[a] <= start[b]:
        return 1
    if end[b] <= start[a]:
        return 0
    return int(start[a] <= start[b])


def set_start(m: pyo.ConcreteModel, problem: TemporalProblem, schedule: Schedule) -> bool:
    """Set every variable from ``schedule`` (a complete MIP start); False if it is incomplete.

    Ordering binaries come from the schedule's order (y = 1 when a starts no later than b
    and ends before b starts, or when a ends first); "same robot" indicators from x.
    """
    rows = schedule.by_task()
    if any(t not in rows or len(rows[t].robots) != 1 or rows[t].robots[0] not in problem.task(t).durations for t in problem.task_ids):
        return False
    robot = {t: rows[t].robots[0] for t in problem.task_ids}
    start = {t: rows[t].start for t in problem.task_ids}
    end = {t: rows[t].start + problem.task(t).durations[robot[t]] for t in problem.task_ids}
    for t, r in m.ELIGIBLE:
        m.x[t, r].set_value(1 if robot[t] == r else 0)
    for t in m.TASKS:
        m.s[t].set_value(start[t])
        m.e[t].set_value(end[t])
    for a, b in m.Y_PAIRS:
        m.y[a, b].set_value(first_of_pair(start, end, a, b))
    for a, b in m.Z_PAIRS:
        m.z[a, b].set_value(1 if robot[a] == robot[b] else 0)
    m.Cmax.set_value(max(end.values()))
    return True


def extract(m: pyo.ConcreteModel, problem: TemporalProblem) -> Schedule:
    """The model's solution as a schedule; times re-derived by the STN if rounding is off.

    A MIP solution's continuous times are only feasible within tolerances; the robot
    choice and pair orders are exact, so the earliest-time schedule of that STN is a
    valid schedule no longer than the MIP's.
    """
    robot = {}
    for t in problem.task_ids:
        robot[t] = max(problem.task(t).durations, key=lambda r: pyo.value(m.x[t, r]))
    rows = [
        Assignment(t, (robot[t],), round(pyo.value(m.s[t])), round(pyo.value(m.s[t])) + problem.task(t).durations[robot[t]])
        for t in problem.task_ids
    ]
    sched = Schedule(tuple(rows), metadata={"method": METHOD})
    from robosched.validate import validate

    if not validate(problem, sched):
        return sched
    return repair_times(problem, robot, {t: pyo.value(m.s[t]) for t in problem.task_ids}) or sched


def repair_times(problem: TemporalProblem, robot: dict[str, str], start: dict[str, float]) -> Schedule | None:
    """Earliest-time schedule keeping ``robot`` and the order implied by ``start``."""
    stn = TemporalSTN.from_problem(problem, robot)
    if not stn.is_consistent():
        return None
    prox = {frozenset(p) for p in problem.conflicting_pairs()}
    ids = sorted(problem.task_ids, key=lambda t: (start[t], start[t] + problem.task(t).durations[robot[t]], t))
    for i, a in enumerate(ids):
        for b in ids[i + 1 :]:
            if (robot[a] == robot[b] or frozenset((a, b)) in prox) and not stn.add_precedence(a, b):
                return None
    times = stn.earliest_times()
    rows = [
        Assignment(t, (robot[t],), round(times[f"{t}:start"]), round(times[f"{t}:finish"]))
        for t in problem.task_ids
    ]
    return Schedule(tuple(rows), metadata={"method": METHOD, "repaired": True})


@shared(passthrough="HiGHS options (or the named solver's)", read="the task starts", source="the MILP's values")
def solve_model(
    m: pyo.ConcreteModel,
    problem: TemporalProblem,
    settings: SolveSettings | None = None,
    *,
    solver: str = "highs",
    warm: bool = False,
    trace_bounds: bool = True,
    **options: Any,
) -> Result:
    """Solve a (possibly user-modified) model; objective and bound are the active objective's.

    ``trace_bounds`` records dual-bound improvements between solutions in the trace
    (through HiGHS's interrupt callback); ``options`` are HiGHS options (or the named
    solver's). The solve itself is :func:`robosched.formulations.milp.common.solve_pyomo`.

    ``infeasible`` is claimed only for the model :func:`build` made with a horizon of at
    least :func:`safe_horizon`: for a model the user changed (rows, variables, bounds or
    fixed values) that horizon is safe for the instance alone, so a proof
    within it gives ``unknown`` with the reason (pass a larger ``horizon`` to ``build``).

    Parameters
    ----------
    m
        The model from :func:`build`, possibly extended.
    problem
        The instance it was built for (to extract and check the schedule).
    {settings}
    solver
        The Pyomo solver's name, as :func:`robosched.formulations.milp.common.solve_pyomo` takes it.
    warm
        Pass the variables' current values to the solver as a MIP start (:func:`set_start` sets them).
    trace_bounds
        Record the dual-bound improvements between solutions in the trace (HiGHS).
    {run_options}

    {solved}
    """
    run_with = run_settings(settings, options)
    _check_model_of(m, problem)
    t0 = time.perf_counter()
    user_changed = changed(m)
    standard = m.makespan_obj.active
    # "optimal" must be a proof: no relative slack, and with the makespan objective an
    # absolute gap below 1 (makespans are integers), not HiGHS's default 0.01 %.
    out = solve_pyomo(
        m,
        solver=solver,
        time_limit=run_with.time_limit,
        threads=run_with.threads,
        seed=run_with.seed,
        warm_start=warm,
        log=run_with.log,
        abs_gap=0.999 if standard else 1e-6,
        rel_gap=0.0,
        options=options,
        trace_bounds=trace_bounds,
        divisor=1,
        min_time=0.05,
    )
    runtime = time.perf_counter() - t0
    schedule = extract(m, problem) if out.has_solution else None
    obj, bound, status, message = out.objective, out.bound, out.status, out.message
    if standard and bound is not None:
        bound = float(math.ceil(bound - 1e-6))  # the makespan is an integer
    if standard and schedule is not None:
        obj = float(max(a.end for a in schedule.assignments))  # after an exact re-timing
    if status is Status.OPTIMAL and (obj is None or bound is None or abs(obj - bound) >= 1e-6):
        status = Status.FEASIBLE  # the re-timed objective and rounded bound must still meet
        message = "; ".join(x for x in (message, (
            f"not proved optimal: the objective of the re-timed schedule {obj:g} and the rounded bound {bound} "
            "differ" if obj is not None and bound is not None else "not proved optimal: no objective or no bound"
        )) if x)
    if status is Status.INFEASIBLE and user_changed:
        status, bound = Status.UNKNOWN, (float(m.horizon + 1) if standard else None)
        which = "given" if getattr(m, "horizon_given", True) else "internal"
        message = (
            f"infeasible within the {which} horizon {m.horizon}: the model has rows, variables or "
            "bounds that build() did not make, and a horizon is provably safe for the instance alone, "
            "so this is no proof; pass a larger horizon=... to build()"
        )
    elif status is Status.INFEASIBLE and m.horizon < safe_horizon(problem):
        # the proof holds within the given horizon only: every schedule ends after it
        status, bound = Status.UNKNOWN, (float(m.horizon + 1) if standard else None)
        message = (
            f"no schedule within the given horizon {m.horizon}; the instance may still be feasible "
            f"(a provably safe horizon is {safe_horizon(problem)})"
        )
    message = message or {
        Status.OPTIMAL: "",
        Status.FEASIBLE: "time limit reached before optimality was proved",
        Status.INFEASIBLE: "the MILP proved that no schedule satisfies all constraints",
        Status.UNKNOWN: "no schedule found and infeasibility not proved within the time limit",
    }[status]
    metrics: dict[str, Any] = {"binaries": len(m.x) + len(m.y), "ordering_pairs": len(m.y)}
    if not standard:
        metrics["objective_source"] = "custom"
        if maximizing(m):
            metrics["objective_sense"] = "maximize"
        if out.has_solution:
            active = next(m.component_data_objects(pyo.Objective, active=True))
            metrics["custom_objective_on_schedule"] = float(pyo.value(active))
    trace = list(out.points)
    if not trace or trace[-1].objective != obj or trace[-1].bound != bound:
        trace.append(TracePoint(runtime, obj, bound, "final"))
    from robosched.contract import enforce

    return enforce(problem, Result(
        method=METHOD,
        status=status,
        kind="temporal",
        instance=problem.name,
        objective=obj,
        bound=bound,
        runtime_s=runtime,
        schedule=schedule,
        solver_status=out.solver_status,
        message=message,
        trace=tuple(trace),
        metrics=metrics,
    ))


def solve(
    problem: TemporalProblem,
    settings: SolveSettings,
    *,
    solver: str = "highs",
    horizon: int | None = None,
    **solver_options: Any,
) -> Result:
    """Minimise the makespan with the MILP; ``solver_options`` go to the solver (HiGHS options).

    The time limit counts from ``settings.started``, so a caller that spent part of it
    already (the ``start_heuristic`` of :func:`robosched.seeded.temporal_milp`) passes its
    own settings on.
    """
    t0 = settings.started
    check_highs_options(solver_options, OWN_OPTIONS, solver)  # before any work
    presolved = presolve_infeasible(problem, METHOD, t0)
    if presolved is not None:
        return presolved
    if horizon is None:
        horizon = heuristic_horizon(problem, settings.warm_start)
    try:
        m = build(problem, horizon, deadline=settings.deadline())
    except BuildTimeout as exc:
        return timeout_result(METHOD, "temporal", problem.name, t0, exc)
    warm = settings.warm_start is not None and set_start(m, problem, settings.warm_start)
    t_solver = time.perf_counter()
    result = solve_model(m, problem, settings.rest(), solver=solver, warm=warm, **solver_options)
    return with_setup_time(result, t0, t_solver)


__all__ = ["FAMILIES", "ROW_COST_S", "_windows", "build", "extract", "first_of_pair", "repair_times", "set_start", "solve", "solve_model"]
