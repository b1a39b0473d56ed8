"""CP-SAT model for the coalition kind (DBGM Eq. 7-14, made exact and linear).

Variables: one master interval per task; one presence literal per (task, team) for every
minimal covering team (``problem.feasible_teams``), so capability and payload hold by
construction; a busy literal per (task, robot) equal to the sum of the presences of the
teams containing that robot (exactly one team is present, so the sum is 0 or 1); an
optional interval per (task, robot) sharing the master's start and end, present when the
robot is busy, in one ``AddNoOverlap`` per robot. A robot failing at ``t`` makes every
task it does end by ``t`` (enforced on its busy literal). Objective per
``problem.objective``; ``weighted`` is scaled to integers exactly (see
:func:`robosched.formulations.coalition_common.objective_scale`) and reported unscaled.

``build`` returns the model with all its variables so users can add constraints or
change the objective before calling :func:`solve_model`, e.g. "robot R2 may not do T5"::

    cm = build(problem)
    cm.model.add(cm.busy[("T5", "R2")] == 0)
    result = solve_model(cm, time_limit=10)

``solve_model`` reads objective values as integers over ``cm.scale.divisor``; a changed
objective should keep integral coefficients (and set ``cm.scale`` if it rescales).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

from ortools.sat.python import cp_model

from robosched.errors import InputError
from robosched.formulations.coalition_common import (
    ObjectiveScale,
    Team,
    explain_infeasible,
    failure_times,
    make_schedule,
    objective_scale,
    presolve_infeasible,
    solution_from_schedule,
)
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Schedule
from robosched.result import Result, Status, TracePoint


@dataclass
class CoalitionCpModel:
    """A built model and handles to every variable (keys are task / robot ids)."""

    problem: CoalitionProblem
    model: cp_model.CpModel
    start: dict[str, cp_model.IntVar]
    end: dict[str, cp_model.IntVar]
    interval: dict[str, cp_model.IntervalVar]
    presence: dict[tuple[str, Team], cp_model.IntVar]
    busy: dict[tuple[str, str], cp_model.IntVar]
    robot_interval: dict[tuple[str, str], cp_model.IntervalVar]
    makespan: cp_model.IntVar
    resource_cost: cp_model.LinearExpr
    scale: ObjectiveScale
    horizon: int
    notes: list[str] = field(default_factory=list)
    # Tasks whose robots are given, not chosen (failure adaptation's frozen part); their
    # schedule rows list these robots even where they are not a minimal team.
    fixed_robots: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def teams(self, task: str) -> list[Team]:
        return [team for (t, team) in self.presence if t == task]


def build(problem: CoalitionProblem, horizon: int | None = None) -> CoalitionCpModel:
    """The CP-SAT model of ``problem`` (objective set per ``problem.objective``)."""
    if not isinstance(problem, CoalitionProblem):
        raise InputError("problem", f"expected a coalition problem, got {type(problem).__name__}")
    m = cp_model.CpModel()
    # Any feasible instance has a left-justified optimum finishing by the sum of durations.
    h = problem.horizon() if horizon is None else horizon
    fail = failure_times(problem)
    start: dict[str, cp_model.IntVar] = {}
    end: dict[str, cp_model.IntVar] = {}
    interval: dict[str, cp_model.IntervalVar] = {}
    presence: dict[tuple[str, Team], cp_model.IntVar] = {}
    busy: dict[tuple[str, str], cp_model.IntVar] = {}
    robot_interval: dict[tuple[str, str], cp_model.IntervalVar] = {}
    per_robot: dict[str, list[cp_model.IntervalVar]] = {r.id: [] for r in problem.robots}
    rc_terms: list[tuple[int, cp_model.IntVar]] = []

    for t in problem.tasks:
        d = t.duration
        s = m.new_int_var(0, max(0, h - d), f"start[{t.id}]")
        e = m.new_int_var(d, max(d, h), f"end[{t.id}]")
        start[t.id], end[t.id] = s, e
        interval[t.id] = m.new_interval_var(s, d, e, f"task[{t.id}]")
        lits = []
        for team in problem.feasible_teams(t.id):
            lit = m.new_bool_var(f"team[{t.id},{'+'.join(team)}]")
            presence[(t.id, team)] = lit
            lits.append(lit)
            excess = problem.team_excess(team, t.id)
            if excess:
                rc_terms.append((excess, lit))
        m.add_exactly_one(lits)
        members = sorted({r for team in problem.feasible_teams(t.id) for r in team})
        for r in members:
            b = m.new_bool_var(f"busy[{t.id},{r}]")
            busy[(t.id, r)] = b
            m.add(b == sum(presence[(t.id, team)] for team in problem.feasible_teams(t.id) if r in team))
            iv = m.new_optional_interval_var(s, d, e, b, f"on[{t.id},{r}]")
            robot_interval[(t.id, r)] = iv
            per_robot[r].append(iv)
            if r in fail:
                if d > fail[r]:
                    m.add(b == 0)
                else:
                    m.add(e <= fail[r]).only_enforce_if(b)

    for ivs in per_robot.values():
        if len(ivs) > 1:
            m.add_no_overlap(ivs)
    for before, after in problem.precedence:
        m.add(start[after] >= end[before])

    makespan = m.new_int_var(0, max(0, h), "makespan")
    m.add_max_equality(makespan, list(end.values()))
    # Redundant: a robot's total work fits before the makespan (and before it fails).
    # It gives the LP relaxation, hence the bound, the machine-load argument.
    for r in problem.robots:
        work = [(t.duration, busy[(t.id, r.id)]) for t in problem.tasks if (t.id, r.id) in busy and t.duration]
        if len(work) > 1:
            load = cp_model.LinearExpr.weighted_sum([b for _, b in work], [d for d, _ in work])
            m.add(load <= makespan)
            if r.id in fail:
                m.add(load <= fail[r.id])
    resource_cost = cp_model.LinearExpr.weighted_sum([lit for _, lit in rc_terms], [c for c, _ in rc_terms])
    scale = objective_scale(problem)
    m.minimize(scale.ms * makespan + scale.rc * resource_cost)
    return CoalitionCpModel(
        problem, m, start, end, interval, presence, busy, robot_interval, makespan, resource_cost, scale, h
    )


def add_hint(cm: CoalitionCpModel, schedule: Schedule) -> list[str]:
    """Turn ``schedule`` into a complete hint (every variable), after ``clear_hints``.

    Returns notes on parts of the schedule that could not be used (e.g. a team that
    cannot do its task); variables those parts would set are left unhinted.
    """
    m = cm.model
    m.clear_hints()
    teams, starts, notes = solution_from_schedule(cm.problem, schedule)
    dur = {t.id: t.duration for t in cm.problem.tasks}
    for tid, s in starts.items():
        m.add_hint(cm.start[tid], s)
        m.add_hint(cm.end[tid], s + dur[tid])
    for (tid, team), lit in cm.presence.items():
        if tid in teams:
            m.add_hint(lit, int(teams[tid] == team))
    for (tid, r), lit in cm.busy.items():
        if tid in teams:
            m.add_hint(lit, int(r in teams[tid]))
    if len(starts) == len(cm.start):
        m.add_hint(cm.makespan, max(s + dur[t] for t, s in starts.items()))
    return notes


class _Trace(cp_model.CpSolverSolutionCallback):
    """Records (time, objective, bound) at every improving solution."""

    def __init__(self, divisor: int, t0: float) -> None:
        super().__init__()
        self.divisor = divisor
        self.t0 = t0
        self.points: list[TracePoint] = []

    def on_solution_callback(self) -> None:
        self.points.append(
            TracePoint(
                time.perf_counter() - self.t0,
                _lattice_value(self.objective_value, self.divisor),
                _lattice_bound(self.best_objective_bound, self.divisor),
                "cpsat",
            )
        )


def _lattice_bound(raw: float, divisor: int) -> float:
    """The scaled objective is integral, so a fractional bound rounds up."""
    return math.ceil(raw - 1e-6) / divisor


def _lattice_value(raw: float, divisor: int) -> float:
    """Remove float noise from an integral scaled objective (a user objective with
    fractional coefficients is left as it is)."""
    r = round(raw)
    return (r if abs(raw - r) < 1e-6 else raw) / divisor


_STATUS = {
    cp_model.OPTIMAL: Status.OPTIMAL,
    cp_model.FEASIBLE: Status.FEASIBLE,
    cp_model.INFEASIBLE: Status.INFEASIBLE,
    cp_model.MODEL_INVALID: Status.UNKNOWN,
    cp_model.UNKNOWN: Status.UNKNOWN,
}


def solve_model(
    cm: CoalitionCpModel,
    *,
    time_limit: float = 10.0,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    log_callback: Any = None,
    method: str = "cpsat",
    **params: Any,
) -> Result:
    """Solve a (possibly user-modified) built model; extra keyword arguments are
    CP-SAT parameters (e.g. ``relative_gap_limit=0.01``)."""
    solver = cp_model.CpSolver()
    p = solver.parameters
    p.max_time_in_seconds = float(time_limit)
    p.random_seed = int(seed)
    if threads is not None:
        p.num_workers = int(threads)
    # Full linearisation (no-overlap precedences, team literals in the LP) gives the
    # bound that proves these optima: 6r-18t instances 10-20x faster than the default.
    p.linearization_level = 2
    p.log_search_progress = bool(log or log_callback)
    if log_callback is not None:
        p.log_to_stdout = False
        solver.log_callback = log_callback
    for key, value in params.items():
        if not hasattr(p, key):
            raise InputError(key, f"unknown option {key!r} (not a CP-SAT parameter)")
        try:
            setattr(p, key, value)
        except (TypeError, ValueError) as exc:
            raise InputError(key, f"bad value {value!r} for CP-SAT parameter: {exc}") from exc
    t0 = time.perf_counter()
    trace = _Trace(cm.scale.divisor, t0)
    code = solver.solve(cm.model, trace)
    runtime = time.perf_counter() - t0
    status = _STATUS.get(code, Status.UNKNOWN)
    name = solver.status_name(code)
    bound = _lattice_bound(solver.best_objective_bound, cm.scale.divisor) if status is not Status.INFEASIBLE else None
    schedule = None
    objective = None
    message = ""
    if status.has_schedule:
        objective = _lattice_value(solver.objective_value, cm.scale.divisor)
        teams: dict[str, Team] = {}
        for (tid, team), lit in cm.presence.items():
            if solver.boolean_value(lit):
                teams[tid] = team
        teams.update(cm.fixed_robots)
        starts = {tid: solver.value(v) for tid, v in cm.start.items()}
        schedule = make_schedule(cm.problem, teams, starts, method=method, solver_status=name)
        if status is Status.OPTIMAL:
            bound = objective
    elif status is Status.INFEASIBLE:
        message = explain_infeasible(cm.problem) or "CP-SAT proved that no schedule meets every constraint"
    elif code == cp_model.MODEL_INVALID:
        message = f"CP-SAT rejected the model: {cm.model.validate()}"
    else:
        message = f"CP-SAT stopped ({name}) without a schedule (time limit {time_limit:g} s)"
    points = list(trace.points)
    points.append(TracePoint(runtime, objective, bound, "final"))
    return Result(
        method=method,
        status=status,
        kind=cm.problem.kind,
        instance=cm.problem.name,
        objective=objective,
        bound=bound,
        runtime_s=runtime,
        schedule=schedule,
        solver_status=name,
        message="; ".join(x for x in [message, *cm.notes] if x),
        trace=tuple(points),
    )


def solve(
    problem: CoalitionProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    **options: Any,
) -> Result:
    """Build and solve; ``warm_start`` becomes a complete hint; ``options`` go to CP-SAT."""
    presolved = presolve_infeasible(problem, "cpsat")
    if presolved is not None:
        return presolved
    cm = build(problem)
    if warm_start is not None:
        cm.notes.extend(add_hint(cm, warm_start))
    return solve_model(cm, time_limit=time_limit, seed=seed, threads=threads, log=log, **options)
