"""MILP (Pyomo) of the transport kind, solved by HiGHS by default.

The same semantics as the CP-SAT model (:mod:`robosched.formulations.cpsat.transport`),
as a disjunctive big-M model, so the two can check each other:

* ``x[j,o,m]``: operation ``(j, o)`` runs on machine ``m``; ``S[j,o]`` its processing start.
* machines: for every pair of operations of different jobs that may share machine ``m``,
  an ordering binary ``u`` and two big-M disjunctions on their occupancy intervals
  (non-blocking ``[S - setup, S + p]``, blocking arrival to pick-up), relaxed unless both
  run on ``m``.
* robots: ``w[i,r]`` assigns move ``i`` to robot ``r``; the robots' routes are successor
  arcs (``first[r,i]`` from robot ``r``'s start, ``succ[i,k]`` between moves) that carry
  the sequence-dependent empty travel, exactly like the CP-SAT circuit (pairwise ordering
  with the empty drive would cut routes through the moves in between where a loaded move
  is quicker than the empty drive; the travel times themselves are the quickest routes,
  :meth:`~robosched.problems.transport.TransportProblem.empty_time`).
* zones and move conflicts: pairwise ordering binaries on the move intervals.

Why a MILP at all: it is the formulation users can hand to Gurobi/CPLEX by name, and it
cross-checks CP-SAT's optima. Its LP bound is weak (big-M), so it falls far behind CP-SAT
beyond tiny instances; see ``benchmarks/transport_exact.py``.

The constraint families (:data:`FAMILIES`) are in :mod:`.transport_families`.
"""

from __future__ import annotations

import math
import time
from typing import Any

import pyomo.environ as pyo

from robosched.analysis.transport import (
    job_moves,
    restriction,
    serial_schedule,
    serial_upper_bound,
    trivial_lower_bound,
)
from robosched.contract import CUSTOM, enforce
from robosched.docstrings import shared
from robosched.formulations.deadline import BuildTimeout, Deadline, deadline_of
from robosched.formulations.milp.common import check_highs_options, maximizing, model_fingerprint, solve_pyomo
from robosched.formulations.milp.transport_families import FAMILIES, _Build
from robosched.formulations.milp.transport_solution import extract, set_start
from robosched.problems.transport import TransportProblem
from robosched.result import Result, Status, TracePoint
from robosched.settings import SolveSettings, run_settings
from robosched.validate import validate


@shared()
def build(
    problem: TransportProblem, horizon: int | None = None, *, deadline: Deadline | float | None = None
) -> pyo.ConcreteModel:
    """The Pyomo model (minimise ``m.makespan``); add constraints before :func:`solve_model`.

    ``horizon``: a makespan every schedule of interest stays within, when the serial plan's
    is not one (a re-plan with an executed prefix fixed: the prefix may end later than a
    serial plan of the whole instance from time 0).

    Components: ``x, S, D`` (operations; ``D`` departures for blocking without robots),
    ``P, Q`` (move pick-up / drop-off), ``w, first, last, succ`` (robot routes), ``u, v``
    (machine / zone-or-conflict ordering), ``touch`` (a move touches a zone or matches a
    conflict pattern), ``makespan``. ``m._meta`` keeps the index structures and the
    objective build() set (so a solve can tell a replaced one). The model is the
    constraint families of :data:`FAMILIES`, in that order. The deadline is checked
    between the families and every few rows inside the pairwise ones.

    Parameters
    ----------
    problem
        The transport instance.
    horizon
        The big-M horizon (see above); ``None``: the serial plan's makespan.
    {deadline}

    {pyomo_model}
    """
    p = problem
    H = serial_upper_bound(p)  # bounds every event of an optimal schedule (far below horizon())
    if (p.failures or p.breakdowns) and validate(p, serial_schedule(p)):
        H = p.horizon()  # the serial plan breaks under these disruptions: the structural bound
    if horizon is not None:
        H = max(H, int(horizon))
    M = H + max((max(r) for r in p.loaded), default=0) + max((max(r) for r in p.empty), default=0) + 1
    m = pyo.ConcreteModel(name=p.name)
    ops = [(j, o) for j, job in enumerate(p.jobs) for o in range(len(job.operations))]
    moves = job_moves(p)
    specs = [s for ss in moves for s in ss]
    b = _Build(
        p, m, H, M, ops,
        xidx=[(j, o, mach) for j, o in ops for mach in p.jobs[j].operations[o].machines],
        moves=moves, specs=specs, keys=[s.key for s in specs], spec_of={s.key: s for s in specs},
        R=list(range(len(p.robots))), deadline=deadline_of(deadline),
    )
    b.deadline.total = len(FAMILIES)
    b.deadline.run(FAMILIES, b)
    m._meta = {"problem": p, "moves": moves, "specs": specs, "dep": b.dep, **b.meta,
               "objective": m.obj, "objective_expr": m.obj.expr,
               "constraints": sum(1 for _ in m.component_data_objects(pyo.Constraint, active=True)),
               "horizon": H}
    m._meta["fingerprint"] = model_fingerprint(m)  # to tell a model the user changed (see solve_model)
    return m


def objective_replaced(m: pyo.ConcreteModel) -> bool:
    """Whether the model's active objective is no longer the makespan build() set (a
    user replaced, re-expressed, added or deactivated objectives, or changed the sense)."""
    active = list(m.component_data_objects(pyo.Objective, active=True))
    meta = m._meta
    if len(active) != 1 or active[0] is not meta.get("objective"):
        return True
    obj = active[0]
    return obj.expr is not meta.get("objective_expr") or obj.sense != pyo.minimize


@shared(passthrough="the solver's options (HiGHS options by default)", read="the hops and operations",
        source="the MILP's values")
def solve_model(
    m: pyo.ConcreteModel,
    settings: SolveSettings | None = None,
    *,
    solver: str = "highs",
    warm_start: bool = False,
    lower_bound: int | None = None,
    **options: Any,
) -> Result:
    """Solve a built (possibly user-modified) model with ``solver`` (any Pyomo name).

    With build()'s objective (the integral makespan) an absolute gap below 1 proves
    optimality, the objective is the solver's incumbent on the integer lattice (float noise
    removed) and the bound the solver's bound rounded up to an integer. ``lower_bound``: a
    bound valid for the instance, reported where the model is a restriction (it is not
    added to the model: the MILP stays an independent check).

    A model whose objective was replaced: status, objective and bound are the solver's for
    that objective (no lattice assumed: ``optimal`` needs a gap of at most 1e-6),
    ``metrics["objective_source"] == "custom"`` and
    ``metrics["custom_objective_on_schedule"]`` is the objective at the returned values.

    Parameters
    ----------
    m
        The model from :func:`build`, possibly extended.
    {settings}
        A warm start is the model's own values here (see ``warm_start``).
    solver
        Any Pyomo solver name, as :func:`robosched.formulations.milp.common.solve_pyomo` takes it.
    warm_start
        Pass the variables' current values (:func:`set_start` sets them) to the solver as a MIP start.
    lower_bound
        A makespan bound valid for the instance (see above).
    {run_options}

    {solved}
    """
    run_with = run_settings(settings, options)
    time_limit = run_with.time_limit
    p: TransportProblem = m._meta["problem"]
    custom = objective_replaced(m)
    out = solve_pyomo(m, solver=solver, time_limit=time_limit, threads=run_with.threads, seed=run_with.seed,
                      warm_start=warm_start, log=run_with.log, abs_gap=None if custom else 1 - 1e-3, rel_gap=0.0,
                      options=options or None, divisor=None if custom else 1)
    status, bound, obj = out.status, out.bound, out.objective
    restricted = restriction(p)
    notes = [out.message]
    metrics: dict[str, Any] = {}
    points = list(out.points)
    if custom:
        metrics["objective_source"] = CUSTOM
        if maximizing(m):
            metrics["objective_sense"] = "maximize"
        if out.has_solution:
            metrics["custom_objective_on_schedule"] = float(pyo.value(next(m.component_data_objects(pyo.Objective, active=True))))
        notes.append("objective replaced by the user: objective and bound are the model's")
    else:
        if out.has_solution:
            obj = _tight_makespan(m, obj)
        obj = None if obj is None else _on_lattice(obj)
        # the makespan is integral, and at least the instance's bounds (valid for the model)
        floor = float(max(trivial_lower_bound(p), lower_bound or 0))
        if status is not Status.INFEASIBLE:
            bound = floor if bound is None else max(floor, float(math.ceil(bound - 1e-6)))
        if not restricted and out.has_solution and obj is not None and obj <= bound and status is not Status.OPTIMAL:
            status, notes = Status.OPTIMAL, []  # the schedule meets a valid bound: a proof
        if restricted:  # the model's bound is not valid for the instance: the instance's is
            bound = float(max(trivial_lower_bound(p), lower_bound or 0))
            points = [TracePoint(t.time, t.objective, bound, t.stage) for t in points]
            if out.has_solution and obj is not None:
                status = Status.OPTIMAL if obj <= bound else Status.FEASIBLE
                if status is Status.OPTIMAL:
                    notes = []
                else:
                    notes.append(f"{restricted}: its optimum is an upper bound only")
    if status == Status.INFEASIBLE:
        if restricted:
            status = Status.UNKNOWN
            notes = [f"no schedule found in the restricted model ({restricted})"]
        elif model_fingerprint(m) != m._meta.get("fingerprint", ""):
            status = Status.UNKNOWN
            notes = [
                f"infeasible within the internal horizon {m._meta.get('horizon')}: the model has rows, variables or "
                "bounds that build() did not make, and that horizon is provably safe for the instance alone, so "
                "this is no proof; pass a larger horizon=... to build()"
            ]
        elif not out.message:
            notes.append("proven infeasible by the MILP" + (" (blocking deadlock)" if p.blocking else ""))
    schedule = extract(m) if out.has_solution and status.has_schedule else None
    if status == Status.UNKNOWN and not any(notes):
        notes.append(f"no schedule found within {time_limit:g} s")
    trace = (*points, TracePoint(out.runtime_s, obj, bound, "milp-final"))
    result = Result("milp", status, objective=obj, bound=bound, runtime_s=out.runtime_s, schedule=schedule,
                    solver_status=out.solver_status, message="; ".join(x for x in notes if x), trace=trace,
                    metrics=metrics)
    return enforce(p, result)


def _tight_makespan(m: pyo.ConcreteModel, obj: float | None) -> float | None:
    """The incumbent's makespan with its slack removed: ``m.makespan`` only needs to be at
    least every job's end, so a solver's incumbent (not yet optimal) may carry it higher
    than the schedule it holds. Lowering it keeps the solution feasible unless a
    constraint the user added forbids it (then the solver's value stays)."""
    p: TransportProblem = m._meta["problem"]
    ends = [pyo.value(m.S[j, len(job.operations) - 1]) + job.operations[-1].processing for j, job in enumerate(p.jobs)]
    if p.has_transport and p.return_to_end:
        ends += [pyo.value(m.Q[j, len(job.operations)]) for j, job in enumerate(p.jobs)]
    tight = max([*ends, trivial_lower_bound(p)])
    if obj is None or tight >= obj - 1e-9:
        return obj
    was = m.makespan.value
    m.makespan.set_value(tight)
    if all(_satisfied(c) for c in m.component_data_objects(pyo.Constraint, active=True)):
        return float(tight)
    m.makespan.set_value(was)
    return obj


def _satisfied(c: Any, tol: float = 1e-6) -> bool:
    body = pyo.value(c.body)
    lo, hi = pyo.value(c.lower), pyo.value(c.upper)
    return (lo is None or body >= lo - tol) and (hi is None or body <= hi + tol)


def _on_lattice(x: float) -> float:
    """An incumbent makespan without the solver's float noise (within a thousandth of an
    integer: the variables' tolerances times big-M); anything farther is kept as it is,
    and the contract check then reports the mismatch with the schedule."""
    r = round(x)
    return float(r) if abs(x - r) <= 1e-3 else float(x)


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TransportProblem,
    settings: SolveSettings,
    *,
    solver: str = "highs",
    **options: Any,
) -> Result:
    """Build, set a complete MIP start from ``warm_start`` (default, or when it does not
    fit: the serial plan), solve with ``solver``.

    Building the model counts towards ``time_limit``: where the build runs out of it, the
    warm start (where valid) or the serial plan comes back, the message saying how far
    the build got, and HiGHS gets what is left."""
    from dataclasses import replace

    t0 = settings.started
    check_highs_options(options, ("solver",), solver)  # before any work
    lb = None
    if restriction(problem):  # the model's own bound is not valid for the instance then
        from robosched.formulations.cpsat.transport.bounds import instance_lower_bound

        lb = instance_lower_bound(
            problem, time_limit=min(2.0, 0.1 * settings.time_limit), threads=settings.threads, seed=settings.seed
        )
    try:
        m = build(problem, deadline=settings.deadline())
    except BuildTimeout as exc:
        from robosched.formulations.cpsat.transport.method import without_model

        return without_model(problem, settings.warm_start, t0, exc, lb, {}, method="milp")
    note = set_start(m, settings.warm_start) if settings.warm_start is not None else ""
    if settings.warm_start is None or note:  # start from the always-feasible serial plan
        set_start(m, serial_schedule(problem))
    # the limit covers building the model
    res = solve_model(m, settings.rest(), solver=solver, warm_start=True, lower_bound=lb, **options)
    res = replace(res, runtime_s=time.perf_counter() - t0)
    if note:
        res = replace(res, message="; ".join(x for x in (res.message, note) if x))
    return res


__all__ = ["FAMILIES", "build", "extract", "objective_replaced", "set_start", "solve", "solve_model"]
