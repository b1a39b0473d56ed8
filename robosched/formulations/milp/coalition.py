"""MILP (Pyomo) for the coalition kind: DBGM Eq. 7-14 with teams and a linear objective.

Variables: ``z[t, k]`` binary, task ``t`` done by its ``k``-th minimal covering team
(``problem.feasible_teams(t)[k]``, so capability and payload hold by construction; a
restricted set of offered teams where they cannot all be listed, see
:mod:`robosched.formulations.coalition_teams`: then no proof over all teams is claimed);
``s[t]`` start; ``cmax``; ``y[i, j]`` binary ordering (1: ``i`` before ``j``) for each
pair of tasks that could share a robot and are not ordered by precedence already. The
expression ``b[t, r]`` (sum of ``z`` over the teams with robot ``r``) says whether ``r``
works on ``t``. For each such pair and each shared robot ``r``:

    s_j >= s_i + d_i - M (1 - y_ij) - M (2 - b_ir - b_jr)
    s_i >= s_j + d_j - M y_ij       - M (2 - b_ir - b_jr)

A robot failing at ``f`` bounds ``s_t + d_t <= f + (M - f)(1 - b_tr)``; a task's release
is the lower bound of its start. ``M`` is a
horizon that some optimum respects: the sum of durations, tightened for the makespan
and weighted objectives by a greedy schedule's value. Each robot's total work is also
bounded by ``cmax`` (a valid cut that strengthens the LP relaxation).

Starts are continuous; the solution is re-timed to integral earliest starts along the
chosen teams and robot orders (never later, so never worse; see ``left_shift``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pyomo.environ as pyo

from robosched.analysis.coalition import (
    Team,
    explain_infeasible,
    failure_times,
    greedy,
    left_shift,
    make_schedule,
    objective_scale,
    objective_value,
    presolve_infeasible,
    solution_from_schedule,
)
from robosched.docstrings import shared
from robosched.errors import InputError
from robosched.formulations.coalition_teams import model_teams, restricted_result, valid_bound
from robosched.formulations.deadline import BuildTimeout, Deadline, deadline_of, families, timeout_result
from robosched.formulations.milp.common import (
    check_highs_options,
    maximizing,
    model_fingerprint,
    quiet_rule_errors,
    solve_pyomo,
    ticking,
)
from robosched.problems.coalition import CoalitionProblem
from robosched.result import Result, Status, TracePoint
from robosched.settings import SolveSettings, run_settings


def _precedence_closure(problem: CoalitionProblem) -> set[tuple[str, str]]:
    succ: dict[str, set[str]] = {t.id: set() for t in problem.tasks}
    for a, b in problem.precedence:
        succ[a].add(b)
    closure: set[tuple[str, str]] = set()
    for root in succ:
        stack = list(succ[root])
        seen: set[str] = set()
        while stack:
            n = stack.pop()
            if n in seen:
                continue
            seen.add(n)
            closure.add((root, n))
            stack.extend(succ[n])
    return closure


def horizon(problem: CoalitionProblem) -> int:
    """An upper bound on the makespan of some optimal schedule (the big-M)."""
    h = problem.horizon()
    if problem.objective == "resource_cost":
        return h
    g = greedy(problem)
    if g is None:
        return h
    teams, starts = g
    ms = max(starts[t.id] + t.duration for t in problem.tasks)
    sc = objective_scale(problem)
    rc = sum(problem.team_excess(teams[t.id], t.id) for t in problem.tasks)
    rc_min = sum(min(problem.team_excess(tm, t.id) for tm in problem.feasible_teams(t.id)) for t in problem.tasks)
    # ms_opt * a + rc_opt * b <= ms_g * a + rc_g * b and rc_opt >= rc_min
    bound = (sc.ms * ms + sc.rc * (rc - rc_min)) // sc.ms
    return max(0, min(h, bound))


@dataclass
class _Build:
    """What the constraint families share while building (the model is ``m``): the
    big-M horizon, durations and releases, and the robots that may do each task."""

    problem: CoalitionProblem
    m: pyo.ConcreteModel
    H: int
    ids: list[str]
    dur: dict[str, int]
    rel: dict[str, int]
    zidx: list[tuple[str, int]]
    robots_of: dict[str, list[str]] = field(default_factory=dict)
    bidx: list[tuple[str, str]] = field(default_factory=list)
    deadline: Deadline = field(default_factory=lambda: Deadline(None))


def _variables(b: _Build) -> None:
    """Team binaries ``z``, starts ``s`` from the releases, ``cmax``, and the expression
    ``b[t, r]``: whether robot ``r`` works on ``t``."""
    m, ids, dur, rel, H = b.m, b.ids, b.dur, b.rel, b.H
    m.T = pyo.Set(initialize=ids, ordered=True)
    m.Z = pyo.Set(initialize=b.zidx, dimen=2, ordered=True)
    m.z = pyo.Var(m.Z, within=pyo.Binary)
    m.s = pyo.Var(m.T, bounds=lambda _m, t: (rel[t], max(rel[t], H - dur[t])))
    m.cmax = pyo.Var(bounds=(0, H))
    b.robots_of = {t: sorted({r for team in m.teams[t] for r in team}) for t in ids}
    b.bidx = [(t, r) for t in ids for r in b.robots_of[t]]
    m.B = pyo.Set(initialize=b.bidx, dimen=2, ordered=True)
    m.b = pyo.Expression(
        m.B, rule=lambda _m, t, r: sum(_m.z[t, k] for k, team in enumerate(_m.teams[t]) if r in team)
    )


def _one_team(b: _Build) -> None:
    """Each task is done by exactly one of its minimal covering teams (a restricted model
    may offer a task none: then no schedule)."""
    b.m.one_team = pyo.Constraint(b.m.T, rule=lambda _m, t: sum(_m.z[t, k] for k in range(len(_m.teams[t]))) == 1
                                  if _m.teams[t] else pyo.Constraint.Infeasible)


def _precedence(b: _Build) -> None:
    """A precedence pair: the later task starts after the earlier one ends."""
    problem, dur = b.problem, b.dur
    b.m.prec = pyo.Constraint(
        range(len(problem.precedence)),
        rule=lambda _m, i: _m.s[problem.precedence[i][1]] >= _m.s[problem.precedence[i][0]] + dur[problem.precedence[i][0]],
    )


def _makespan(b: _Build) -> None:
    """``cmax`` is at least every task's end."""
    b.m.makespan = pyo.Constraint(b.m.T, rule=lambda _m, t: _m.cmax >= _m.s[t] + b.dur[t])


def _robot_load(b: _Build) -> None:
    """Redundant: a robot's total work fits before ``cmax`` (a valid cut that strengthens
    the LP relaxation)."""
    ids, dur = b.ids, b.dur
    bidx = set(b.bidx)  # a set: membership per (task, robot) was a scan of the list
    robots = [r.id for r in b.problem.robots]
    b.m.robot_load = pyo.Constraint(
        robots,
        rule=lambda _m, r: sum(dur[t] * _m.b[t, r] for t in ids if (t, r) in bidx) <= _m.cmax
        if any((t, r) in bidx for t in ids)
        else pyo.Constraint.Skip,
    )


def _failures(b: _Build) -> None:
    """A robot failing at ``f`` bounds the end of each task it does by ``f`` (big-M ``H``),
    and rules it out of the tasks it cannot end by then."""
    dur, rel, H = b.dur, b.rel, b.H
    fail = failure_times(b.problem)
    fidx = [(t, r) for (t, r) in b.bidx if r in fail]

    def fail_rule(_m: Any, t: str, r: str) -> Any:
        f = fail[r]
        if rel[t] + dur[t] > f:  # it cannot end by the failure even started at its release
            return _m.b[t, r] == 0
        if f >= H:
            return pyo.Constraint.Skip
        return _m.s[t] + dur[t] <= f + (H - f) * (1 - _m.b[t, r])

    b.m.failure = pyo.Constraint(pyo.Set(initialize=fidx, dimen=2), rule=fail_rule)


def _disjunctions(b: _Build) -> None:
    """Two tasks that share a robot and are not ordered by precedence already: one before
    the other on that robot (binary ``y``, two big-M rows per shared robot)."""
    m, ids, dur, H, dl = b.m, b.ids, b.dur, b.H, b.deadline
    pairs, counts, eligible, robots = _pairs(b)
    rows = 2 * int(counts[pairs].sum())  # two big-M rows per shared robot of each pair
    need, left = rows * ROW_COST_S, dl.left()
    if dl.active and need > left:
        dl.give_up(
            f"time limit reached while building the model ({dl.built} of {dl.total} constraint families built): "
            f"its {rows} disjunction rows take at least {need:.1f} s to build and hand to HiGHS "
            f"({ROW_COST_S * 1e6:g} us a row), more than the {max(left, 0.0):.1f} s left"
        )
    first, second = np.nonzero(pairs)
    m.P = pyo.Set(initialize=[(ids[i], ids[j]) for i, j in zip(first.tolist(), second.tolist())], dimen=2, ordered=True)
    m.y = pyo.Var(m.P, within=pyo.Binary)
    didx = [
        (ids[i], ids[j], robots[k])
        for i, j in zip(first.tolist(), second.tolist())
        for k in np.flatnonzero(eligible[i] & eligible[j]).tolist()
    ]
    m.D = pyo.Set(initialize=didx, dimen=3, ordered=True)
    m.i_before_j = pyo.Constraint(
        m.D,
        rule=ticking(dl, lambda _m, i, j, r: _m.s[j]
                     >= _m.s[i] + dur[i] - H * (1 - _m.y[i, j]) - H * (2 - _m.b[i, r] - _m.b[j, r])),
    )
    m.j_before_i = pyo.Constraint(
        m.D,
        rule=ticking(dl, lambda _m, i, j, r: _m.s[i]
                     >= _m.s[j] + dur[j] - H * _m.y[i, j] - H * (2 - _m.b[i, r] - _m.b[j, r])),
    )


#: a lower bound on the seconds one Pyomo row costs to build and hand to HiGHS (as the
#: temporal MILP's :data:`~robosched.formulations.milp.temporal.ROW_COST_S`; 14 s for
#: 336,000 disjunction rows at 200 tasks, 40 us a row, before the hand-off)
ROW_COST_S = 20e-6


def _pairs(b: _Build) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """The task pairs to order (a boolean upper triangle, in task order: they share a
    robot and no precedence orders them), how many robots each pair shares, the task x
    robot eligibility and the robot ids of its columns (sorted). As arrays: pair by pair
    with set intersections in Python it was quadratic before any row was built."""
    ids = b.ids
    robots = sorted({r for t in ids for r in b.robots_of[t]})
    col = {r: k for k, r in enumerate(robots)}
    pos = {t: k for k, t in enumerate(ids)}
    eligible = np.zeros((len(ids), len(robots)), dtype=bool)
    for t in ids:
        eligible[pos[t], [col[r] for r in b.robots_of[t]]] = True
    ordered = np.zeros((len(ids), len(ids)), dtype=bool)
    for i, j in _precedence_closure(b.problem):
        ordered[pos[i], pos[j]] = True
    b.deadline.check()
    counts = eligible.astype(np.int32) @ eligible.T.astype(np.int32)
    pairs = np.triu((counts > 0) & ~ordered & ~ordered.T, k=1)
    return pairs, counts, eligible, robots


#: (name, function) of every constraint family, in the order :func:`build` adds them (as
#: PyJobShop's ortools Constraints): later families use the components of earlier ones
FAMILIES: tuple[tuple[str, Callable[[_Build], None]], ...] = families(
    _variables, _one_team, _precedence, _makespan, _robot_load, _failures, _disjunctions,
)


@shared()
def build(
    problem: CoalitionProblem,
    horizon_: int | None = None,
    fixed_robots: Mapping[str, tuple[str, ...]] | None = None,
    *,
    deadline: Deadline | float | None = None,
) -> pyo.ConcreteModel:
    """The Pyomo model; ``model.teams[t]`` lists task ``t``'s teams in ``z`` index order.
    The model is the constraint families of :data:`FAMILIES`, in that order, and the
    objective per ``problem.objective``.

    ``fixed_robots`` gives tasks whose robots are given, not chosen (failure
    adaptation's kept part). Such a row may list more robots than a minimal team needs
    (valid): its resource cost is priced from the listed robots whichever ``z`` is set,
    so the model's objective equals the validator's objective of the schedule. The caller
    fixes the team and start (and sets ``model.fixed``).

    The deadline is checked between the families and every few rows of the
    disjunctions, and the build stops at once where their row count times
    :data:`ROW_COST_S` exceeds the time left.

    Parameters
    ----------
    problem
        The coalition instance.
    horizon_
        The big-M horizon; ``None``: a provably safe one.
    fixed_robots
        Task id -> the robots that do it, for tasks whose team is given.
    {deadline}

    {pyomo_model}
    """
    if not isinstance(problem, CoalitionProblem):
        raise InputError("problem", f"expected a coalition problem, got {type(problem).__name__}")
    dl = deadline_of(deadline)
    choice = model_teams(problem, dl)
    # a restricted model claims no proof, and its greedy big-M would need every team: the safe horizon
    H = (problem.horizon() if choice.restricted else horizon(problem)) if horizon_ is None else horizon_
    m = pyo.ConcreteModel(name=problem.name)
    m.problem = problem
    m.horizon = H
    ids = [t.id for t in problem.tasks]
    m.teams = {t: list(choice.teams[t]) for t in ids}
    m.restricted = choice.reason if choice.restricted else ""
    zidx = [(t, k) for t in ids for k in range(len(m.teams[t]))]
    dl.total = len(FAMILIES)
    b = _Build(
        problem, m, H, ids, {t.id: t.duration for t in problem.tasks}, {t.id: t.release for t in problem.tasks}, zidx,
        deadline=dl,
    )
    with quiet_rule_errors(dl):
        dl.run(FAMILIES, b)
    given = {t: tuple(dict.fromkeys(robots)) for t, robots in (fixed_robots or {}).items()}
    excess = {(t, k): problem.team_excess(given.get(t, team), t) for t in ids for k, team in enumerate(m.teams[t])}
    m.resource_cost = pyo.Expression(expr=sum(excess[tk] * m.z[tk] for tk in zidx))
    sc = objective_scale(problem)
    m.scale = sc
    m.obj = pyo.Objective(expr=(sc.ms * m.cmax + sc.rc * m.resource_cost) / sc.divisor, sense=pyo.minimize)
    m.standard_objective_expr = m.obj.expr  # to tell a user's replaced objective
    m.horizon_given = horizon_ is not None
    m.baseline = model_fingerprint(m)  # to tell a model the user changed (see solve_model)
    return m


def set_start(m: pyo.ConcreteModel, teams: dict[str, Team], starts: dict[str, int]) -> None:
    """Set every variable from a solution (a MIP start); teams/starts must cover all tasks."""
    problem: CoalitionProblem = m.problem
    dur = {t.id: t.duration for t in problem.tasks}
    for t, k in m.Z:
        m.z[t, k].set_value(int(m.teams[t][k] == teams.get(t)))
    for t in m.T:
        m.s[t].set_value(min(max(m.s[t].lb, starts[t]), m.s[t].ub))
    m.cmax.set_value(min(m.horizon, max(starts[t] + dur[t] for t in m.T)))
    for i, j in m.P:
        key_i = (starts[i], starts[i] + dur[i])
        key_j = (starts[j], starts[j] + dur[j])
        m.y[i, j].set_value(int(key_i <= key_j))


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: CoalitionProblem,
    settings: SolveSettings,
    *,
    solver: str = "highs",
    **options: Any,
) -> Result:
    """Build, MIP-start (from ``warm_start``, else a greedy schedule) and solve.

    ``time_limit`` covers building the Pyomo model too. ``solver`` names any Pyomo solver; ``options`` are passed to it as solver options.
    """
    t0 = settings.started
    check_highs_options(options, ("solver",), solver)  # before any work
    presolved = presolve_infeasible(problem, "milp")
    if presolved is not None:
        return presolved
    try:
        m = build(problem, deadline=settings.deadline())
    except BuildTimeout as exc:
        return timeout_result("milp", "coalition", problem.name, t0, exc)
    notes: list[str] = []
    start = None
    if settings.warm_start is not None:
        teams, starts, notes = solution_from_schedule(problem, settings.warm_start)
        if len(teams) == len(problem.tasks) and len(starts) == len(problem.tasks):
            start = (teams, starts)
        else:
            notes.append("warm start incomplete; greedy MIP start used instead")
    if start is None:
        start = greedy(problem, choices=m.teams if m.restricted else None)
    if m.restricted:  # the bound over all teams, before the solver gets the rest of the limit
        m.valid_bound = valid_bound(problem, min(settings.left(), 0.1 * settings.time_limit))
    result = solve_model(m, settings.rest(), start=start, solver=solver, **options)  # the limit covers the build
    return replace(
        result,
        runtime_s=time.perf_counter() - t0,
        message="; ".join(x for x in [result.message, *notes] if x),
    )


@shared(passthrough="the solver's options", read="the teams and starts", source="the MILP's values")
def solve_model(
    m: pyo.ConcreteModel,
    settings: SolveSettings | None = None,
    *,
    start: tuple[dict[str, Team], dict[str, int]] | None = None,
    solver: str = "highs",
    method: str = "milp",
    trace_bounds: bool = True,
    **options: Any,
) -> Result:
    """Solve a (possibly user-modified) built model; ``start`` (teams, starts for every
    task) becomes a MIP start setting every variable. The objective's lattice step
    (``m.scale``) sets the absolute gap that proves optimality; a user objective that
    leaves the lattice should set ``m.scale`` to ``ObjectiveScale(1, 0, 10**6)`` or so.
    ``trace_bounds`` also records dual-bound improvements in the trace (HiGHS).

    Parameters
    ----------
    m
        The model from :func:`build`, possibly extended.
    {settings}
    start
        ``(teams, starts)`` for every task, as a MIP start; ``None``: none.
    solver, trace_bounds
        The Pyomo solver's name and the bound tracing, as
        :func:`robosched.formulations.milp.common.solve_pyomo` documents them.
    method
        The method name the result reports.
    {run_options}

    {solved}
    """
    run_with = run_settings(settings, options)
    time_limit = run_with.time_limit
    problem: CoalitionProblem = m.problem
    t0 = time.perf_counter()
    if start is not None:
        set_start(m, *start)
    sc = m.scale
    custom = not is_standard_objective(m)
    out = solve_pyomo(
        m,
        solver=solver,
        time_limit=time_limit,
        threads=run_with.threads,
        seed=run_with.seed,
        warm_start=start is not None,
        log=run_with.log,
        # the standard objective lies on a lattice of step 1/divisor: a gap below half a
        # step is a proof; a user's objective gets no such assumption
        abs_gap=None if custom else 0.5 / sc.divisor,
        rel_gap=0.0,
        options=options,
        trace_bounds=trace_bounds,
        divisor=None if custom else sc.divisor,
    )

    def on_lattice(b: float | None) -> float | None:
        """The objective is a multiple of 1/divisor, so a bound rounds up to the lattice."""
        if b is None or custom:
            return b
        return math.ceil(b * sc.divisor - 1e-6) / sc.divisor

    bound = on_lattice(out.bound)
    status = out.status
    schedule = None
    objective = None
    message = out.message
    metrics: dict[str, Any] = {}
    if custom:
        metrics["objective_source"] = "custom"
        if maximizing(m):
            metrics["objective_sense"] = "maximize"
    if out.has_solution:
        teams: dict[str, Team] = {}
        for t, k in m.Z:
            if pyo.value(m.z[t, k]) > 0.5:
                teams[t] = m.teams[t][k]
        fixed: dict[str, tuple[tuple[str, ...], int]] = getattr(m, "fixed", {})
        teams.update({t: robots for t, (robots, _) in fixed.items()})
        keys = {t: float(pyo.value(m.s[t])) for t in m.T}
        if custom:
            # the user's objective may price start times: report the model's own values
            objective = out.objective
            metrics["custom_objective_on_schedule"] = float(pyo.value(active_objective(m)))
        starts = left_shift(
            problem, teams, keys, fixed={t: s for t, (_, s) in fixed.items()}, release=getattr(m, "release", 0)
        )
        schedule = make_schedule(problem, teams, starts, method=method, solver_status=out.solver_status)
        if not custom:
            # re-timed earliest starts: never worse than the model's incumbent
            objective = objective_value(problem, schedule)
    elif out.status is Status.INFEASIBLE and _changed(m) and not getattr(m, "horizon_given", True):
        status = Status.UNKNOWN
        message = (
            f"infeasible within the internal horizon {m.horizon}: the model has rows, variables or bounds that "
            "build() did not make, and that horizon is provably safe for the instance alone, so this is no proof; "
            "pass a larger horizon_=... to build()"
        )
    elif out.status is Status.INFEASIBLE:
        message = explain_infeasible(problem) or "the MILP solver proved that no schedule meets every constraint"
    else:
        message = message or f"no schedule found within {time_limit:g} s"
    if status is Status.FEASIBLE and not message:
        message = f"time limit ({time_limit:g} s) reached before optimality was proved"
    if status is Status.OPTIMAL and (objective is None or bound is None or abs(objective - bound) > 1e-9):
        status = Status.FEASIBLE  # the lattice bound and the re-timed objective must meet
        message = "; ".join(x for x in (message, (
            f"not proved optimal: the objective of the re-timed schedule {objective} and the bound {bound} on the "
            "objective's lattice differ"
        )) if x)
    # horizon() bounds an optimum of problem.objective (from a greedy schedule): for
    # another objective, or with the user's rows, a better schedule may end later
    short = not getattr(m, "horizon_given", True) and m.horizon < problem.horizon()
    if short and (custom or _changed(m)) and (status is Status.OPTIMAL or bound is not None):
        status = Status.FEASIBLE if status is Status.OPTIMAL else status
        bound = None
        out = replace(out, points=tuple(replace(p, bound=None) for p in out.points))
        message = "; ".join(x for x in (message, (
            f"no bound claimed: the internal horizon {m.horizon} bounds an optimum of the problem's own "
            "objective only, and a better schedule for this objective or these rows may end later; pass "
            f"horizon_={problem.horizon()} to build() for a proof"
        )) if x)
    runtime = time.perf_counter() - t0
    from robosched.contract import enforce

    result = Result(
        method=method,
        status=status,
        kind=problem.kind,
        instance=problem.name,
        objective=objective,
        bound=bound,
        runtime_s=runtime,
        schedule=schedule,
        solver_status=out.solver_status,
        message=message,
        trace=(
            *(replace(p, bound=on_lattice(p.bound)) for p in out.points),
            TracePoint(runtime, objective, bound, "final"),
        ),
        metrics=metrics,
    )
    if getattr(m, "restricted", ""):
        if getattr(m, "valid_bound", None) is None:
            m.valid_bound = valid_bound(problem, 1.0)
        result = restricted_result(result, m.valid_bound, m.restricted)
    return enforce(problem, result)


def _changed(m: pyo.ConcreteModel) -> bool:
    """Whether ``m`` has rows, variables or bounds that :func:`build` did not make."""
    baseline = getattr(m, "baseline", "")
    return bool(baseline) and model_fingerprint(m) != baseline


def active_objective(m: pyo.ConcreteModel) -> Any:
    """The model's one active objective (a user may have deactivated ``m.obj`` for theirs)."""
    active = list(m.component_data_objects(pyo.Objective, active=True))
    if len(active) != 1:
        raise InputError("objective", f"the model must have exactly one active objective, found {len(active)}")
    return active[0]


def is_standard_objective(m: pyo.ConcreteModel) -> bool:
    """Whether the objective solved is the one :func:`build` made (``problem.objective``)."""
    return active_objective(m) is m.obj and m.obj.expr is m.standard_objective_expr
