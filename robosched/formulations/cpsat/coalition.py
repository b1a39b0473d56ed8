"""CP-SAT model for the coalition kind (DBGM Eq. 7-14, made exact and linear).

Variables: one master interval per task; one presence literal per (task, team) for every
minimal covering team (``problem.feasible_teams``; a restricted set of offered teams where
they cannot all be listed, see :mod:`robosched.formulations.coalition_teams`: then no
proof over all teams is claimed), so capability and payload hold by construction; a busy literal per (task, robot) equal to the sum of the presences of the
teams containing that robot (exactly one team is present, so the sum is 0 or 1); an
optional interval per (task, robot) sharing the master's start and end, present when the
robot is busy, in one ``AddNoOverlap`` per robot. A robot failing at ``t`` makes every
task it does end by ``t`` (enforced on its busy literal). A task's release is the lower
bound of its start's domain. Objective per
``problem.objective``; ``weighted`` is scaled to integers exactly (see
:func:`robosched.analysis.coalition.objective_scale`) and reported unscaled.

``build`` returns the model with all its variables so users can add constraints or
change the objective before calling :func:`solve_model`, e.g. "robot R2 may not do T5"::

    cm = build(problem)
    cm.model.add(cm.busy[("T5", "R2")] == 0)
    result = solve_model(cm, time_limit=10)

``solve_model`` reads build()'s objective as integers over ``cm.scale.divisor`` (the
weighted objective is scaled to integers); a replaced objective (``cm.model.minimize(...)``
or ``maximize``) is reported as written, in your units.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ortools.sat.python import cp_model

from robosched.analysis.coalition import (
    ObjectiveScale,
    Team,
    explain_infeasible,
    failure_times,
    make_schedule,
    objective_scale,
    presolve_infeasible,
    solution_from_schedule,
)
from robosched.analysis.temporal import with_setup_time
from robosched.docstrings import shared
from robosched.errors import InputError
from robosched.formulations.coalition_teams import model_teams, restricted_result, valid_bound
from robosched.formulations.cpsat.record import MakespanRecord
from robosched.formulations.cpsat.run import (
    is_maximization,
    model_fingerprint,
    model_run,
    objective_changed,
    objective_fingerprint,
    objective_on_solution,
    run,
)
from robosched.formulations.deadline import BuildTimeout, Deadline, deadline_of, families, timeout_result
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Schedule
from robosched.result import Result, Status
from robosched.settings import SolveSettings

# Full linearisation (no-overlap precedences, team literals in the LP) gives the bound
# that proves these optima: 6r-18t instances 10-20x faster than CP-SAT's default.
DEFAULT_PARAMETERS = {"linearization_level": 2}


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
    # the objective build() set, to tell a user's replaced objective (see solve_model)
    objective_fingerprint: str = ""
    # build()'s model (run.model_fingerprint) and whether it was given the horizon: an
    # infeasibility proof of a model changed after build() holds within the internal
    # horizon only (see solve_model)
    baseline: str = ""
    horizon_given: bool = False
    # the team choices are a restricted set (robosched.formulations.coalition_teams): no
    # proof over all teams, and the bound is valid_bound's, computed on first solve
    restricted: str = ""
    valid_bound: float | None = None

    def changed(self) -> bool:
        """Whether the model has variables, rows or domains build() did not make."""
        return bool(self.baseline) and model_fingerprint(self.model) != self.baseline

    def teams(self, task: str) -> list[Team]:
        return [team for (t, team) in self.presence if t == task]


@dataclass
class _Build(MakespanRecord):
    """What the constraint families share while building: the model, its horizon, the
    failure times, the given robots and the variables made so far (filled in order)."""

    problem: CoalitionProblem
    m: cp_model.CpModel
    h: int
    fail: dict[str, int]
    fixed: dict[str, tuple[str, ...]]
    start: dict[str, cp_model.IntVar] = field(default_factory=dict)
    end: dict[str, cp_model.IntVar] = field(default_factory=dict)
    interval: dict[str, cp_model.IntervalVar] = field(default_factory=dict)
    presence: dict[tuple[str, Team], cp_model.IntVar] = field(default_factory=dict)
    busy: dict[tuple[str, str], cp_model.IntVar] = field(default_factory=dict)
    robot_interval: dict[tuple[str, str], cp_model.IntervalVar] = field(default_factory=dict)
    per_robot: dict[str, list[cp_model.IntervalVar]] = field(default_factory=dict)
    rc_terms: list[tuple[int, cp_model.IntVar]] = field(default_factory=list)
    makespan: cp_model.IntVar | None = None
    deadline: Deadline = field(default_factory=lambda: Deadline(None))
    teams: dict[str, tuple[Team, ...]] = field(default_factory=dict)  # the choices per task (model_teams)


def tasks(b: _Build) -> None:
    """Each task: its interval from its release, exactly one minimal covering team (with
    the team's excess payload priced), a busy literal and optional interval per robot that
    may do it, and the end before a busy robot's failure."""
    problem, m, h, fail = b.problem, b.m, b.h, b.fail
    b.per_robot = {r.id: [] for r in problem.robots}
    for t in problem.tasks:
        b.deadline.check()  # a task has a literal per team: one check per task
        d, rel = t.duration, t.release
        s = m.new_int_var(rel, max(rel, h - d), f"start[{t.id}]")
        e = m.new_int_var(rel + d, max(rel + d, h), f"end[{t.id}]")
        b.start[t.id], b.end[t.id] = s, e
        b.interval[t.id] = m.new_interval_var(s, d, e, f"task[{t.id}]")
        lits = []
        given = b.fixed.get(t.id)
        fixed_team = None if given is None else tuple(dict.fromkeys(given))
        teams = b.teams[t.id] if t.id in b.teams else problem.feasible_teams(t.id)
        of_robot: dict[str, list[cp_model.IntVar]] = {}  # robot -> the literals of its teams, in team order
        for team in teams:
            lit = m.new_bool_var(f"team[{t.id},{'+'.join(team)}]")
            b.presence[(t.id, team)] = lit
            lits.append(lit)
            for r in team:
                of_robot.setdefault(r, []).append(lit)
            excess = problem.team_excess(fixed_team if fixed_team is not None else team, t.id)
            if excess:
                b.rc_terms.append((excess, lit))
        m.add_exactly_one(lits)
        for r in sorted(of_robot):
            busy = m.new_bool_var(f"busy[{t.id},{r}]")
            b.busy[(t.id, r)] = busy
            m.add(busy == sum(of_robot[r]))
            iv = m.new_optional_interval_var(s, d, e, busy, f"on[{t.id},{r}]")
            b.robot_interval[(t.id, r)] = iv
            b.per_robot[r].append(iv)
            if r in fail:
                if rel + d > fail[r]:  # it cannot end by the failure even started at its release
                    m.add(busy == 0)
                else:
                    m.add(e <= fail[r]).only_enforce_if(busy)


def robot_no_overlap(b: _Build) -> None:
    """A robot works on one task at a time: ``NoOverlap`` over its optional intervals."""
    for ivs in b.per_robot.values():
        if len(ivs) > 1:
            b.m.add_no_overlap(ivs)


def precedence(b: _Build) -> None:
    """A precedence pair: the later task starts after the earlier one ends."""
    for before, after in b.problem.precedence:
        b.m.add(b.start[after] >= b.end[before])


def makespan(b: _Build) -> None:
    """The makespan: the last end, within the horizon."""
    b.makespan = b.m.new_int_var(0, max(0, b.h), "makespan")
    b.m.add_max_equality(b.makespan, list(b.end.values()))


def robot_loads(b: _Build) -> None:
    """Redundant: a robot's total work fits before the makespan (and before it fails), which
    gives the LP relaxation, hence the bound, the machine-load argument."""
    for r in b.problem.robots:
        b.deadline.check()
        work = [(t.duration, b.busy[(t.id, r.id)]) for t in b.problem.tasks if (t.id, r.id) in b.busy and t.duration]
        if len(work) > 1:
            load = cp_model.LinearExpr.weighted_sum([lit for _, lit in work], [d for d, _ in work])
            b.m.add(load <= b.cmax)
            if r.id in b.fail:
                b.m.add(load <= b.fail[r.id])


Family = Callable[[_Build], None]

#: (name, function) of every constraint family, in the order :func:`build` adds them:
#: later families use the variables of earlier ones
FAMILIES: tuple[tuple[str, Family], ...] = families(tasks, robot_no_overlap, precedence, makespan, robot_loads)


def build(
    problem: CoalitionProblem,
    horizon: int | None = None,
    fixed_robots: Mapping[str, tuple[str, ...]] | None = None,
    *,
    deadline: Deadline | float | None = None,
) -> CoalitionCpModel:
    """The CP-SAT model of ``problem`` (objective set per ``problem.objective``): the
    constraint families of :data:`FAMILIES`, in that order.

    ``fixed_robots`` gives tasks whose robots are given, not chosen (failure
    adaptation's kept part). Such a row may list more robots than a minimal team needs
    (valid, and then every listed robot's payload counts): its resource cost is priced
    from the listed robots whichever team literal the model sets, so the model's
    objective equals the validator's objective of the returned schedule. The caller
    fixes the team and start; ``cm.fixed_robots`` makes the schedule list the robots.

    Parameters
    ----------
    problem
        The coalition instance.
    horizon
        The latest time any variable may take; ``None``: a provably safe one.
    fixed_robots
        Task id -> the robots that do it, for tasks whose team is given.
    deadline
        A ``time.perf_counter()`` time (or a
        :class:`~robosched.formulations.deadline.Deadline`) checked between the families
        and per task and robot inside them: past it the build raises
        :class:`~robosched.formulations.deadline.BuildTimeout` (a method's time limit
        counts the build). ``None``: the build runs to the end.

    Returns
    -------
    CoalitionCpModel
        The CP-SAT model and its variables, for a user to extend before
        :func:`solve_model`.
    """
    if not isinstance(problem, CoalitionProblem):
        raise InputError("problem", f"expected a coalition problem, got {type(problem).__name__}")
    m = cp_model.CpModel()
    # Any feasible instance has a left-justified optimum finishing by the sum of durations.
    h = problem.horizon() if horizon is None else horizon
    fixed = {tid: tuple(robots) for tid, robots in (fixed_robots or {}).items()}
    dl = deadline_of(deadline)
    dl.total = len(FAMILIES)
    dl.check()
    b = _Build(problem, m, h, failure_times(problem), fixed, deadline=dl)
    choice = model_teams(problem, dl)
    b.teams = choice.teams
    dl.run(FAMILIES, b)
    rc_terms = b.rc_terms
    resource_cost = cp_model.LinearExpr.weighted_sum([lit for _, lit in rc_terms], [c for c, _ in rc_terms])
    scale = objective_scale(problem)
    m.minimize(scale.ms * b.cmax + scale.rc * resource_cost)
    cm = CoalitionCpModel(
        problem, m, b.start, b.end, b.interval, b.presence, b.busy, b.robot_interval, b.cmax, resource_cost, scale, h
    )
    cm.fixed_robots.update(fixed)
    cm.restricted = choice.reason if choice.restricted else ""
    cm.objective_fingerprint = objective_fingerprint(m)
    cm.horizon_given = horizon is not None
    cm.baseline = model_fingerprint(m)
    return cm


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


@shared(passthrough="CP-SAT parameters over :data:`DEFAULT_PARAMETERS`", read="the teams and starts",
        source="CP-SAT's solution")
def solve_model(
    cm: CoalitionCpModel, settings: SolveSettings | None = None, *, method: str = "cpsat", **options: Any
) -> Result:
    """Solve a (possibly user-modified) built model through the shared CP-SAT run layer;
    extra keyword arguments are CP-SAT parameters (e.g. ``relative_gap_limit=0.01``).

    Objective and bound are the model's: build()'s objective over ``cm.scale.divisor``
    (the problem's units), a replaced one as it is written, in your units, minimised or
    maximised (``metrics["objective_source"] == "custom"``, and ``metrics["objective_sense"]
    == "maximize"`` for a maximisation). A model changed after
    build() (rows, variables, domains) that CP-SAT proves infeasible within the internal
    horizon is ``unknown``: that horizon is provably safe for the instance alone.

    Parameters
    ----------
    cm
        The model from :func:`build`, possibly extended (hinted by :func:`add_hint`).
    {settings}
    method
        The method name the result reports.
    {run_options}

    {solved}
    """
    from robosched.contract import enforce

    _, run_keywords = model_run(settings, options)
    custom = objective_changed(cm.model, cm.objective_fingerprint)
    out = run(
        cm.model, **run_keywords, divisor=1 if custom else cm.scale.divisor, defaults=DEFAULT_PARAMETERS,
        options=options, source=method,
    )
    schedule = None
    status, message, bound = out.status, out.message, out.bound
    metrics: dict[str, Any] = out.stats()
    if custom:
        metrics["objective_source"] = "custom"
        if is_maximization(cm.model):
            metrics["objective_sense"] = "maximize"
    if out.hint:
        metrics["warm_start"] = out.hint
    if out.has_solution:
        solver = out.solver
        teams: dict[str, Team] = {}
        for (tid, team), lit in cm.presence.items():
            if solver.boolean_value(lit):
                teams[tid] = team
        teams.update(cm.fixed_robots)
        starts = {tid: solver.value(v) for tid, v in cm.start.items()}
        schedule = make_schedule(cm.problem, teams, starts, method=method, solver_status=out.solver_status)
        if custom:
            metrics["custom_objective_on_schedule"] = objective_on_solution(cm.model, solver)
    elif out.status is Status.INFEASIBLE and cm.changed() and not cm.horizon_given:
        status = Status.UNKNOWN
        message = (
            f"infeasible within the internal horizon {cm.horizon}: the model has rows, variables or domains that "
            "build() did not make, and that horizon is provably safe for the instance alone, so this is no proof; "
            "pass a larger horizon=... to build()"
        )
    elif out.status is Status.INFEASIBLE:
        message = explain_infeasible(cm.problem) or "CP-SAT proved that no schedule meets every constraint"
    result = Result(
        method=method,
        status=status,
        kind=cm.problem.kind,
        instance=cm.problem.name,
        objective=out.objective,
        bound=bound,
        runtime_s=out.runtime_s,
        schedule=schedule,
        solver_status=out.solver_status,
        message="; ".join(x for x in [message, *cm.notes] if x),
        trace=out.trace,
        metrics=metrics,
    )
    if cm.restricted:
        if cm.valid_bound is None:
            cm.valid_bound = valid_bound(cm.problem, 1.0)
        result = restricted_result(result, cm.valid_bound, cm.restricted)
    return enforce(cm.problem, result)


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: CoalitionProblem,
    settings: SolveSettings,
    **options: Any,
) -> Result:
    """Build and solve; ``warm_start`` becomes a complete hint; ``options`` go to CP-SAT.

    Building the model counts towards ``time_limit``: a build that runs out of it gives
    ``unknown`` ("time limit reached while building the model"), and CP-SAT gets the rest.
    """
    t0 = settings.started
    presolved = presolve_infeasible(problem, "cpsat")
    if presolved is not None:
        return presolved
    try:
        cm = build(problem, deadline=settings.deadline())
    except BuildTimeout as exc:
        return timeout_result("cpsat", "coalition", problem.name, t0, exc)
    if settings.warm_start is not None:
        cm.notes.extend(add_hint(cm, settings.warm_start))
    if cm.restricted:  # the bound over all teams, before the solver gets the rest of the limit
        cm.valid_bound = valid_bound(problem, min(settings.left(), 0.1 * settings.time_limit))
    t_solver = time.perf_counter()
    result = solve_model(cm, settings.rest(), **options)
    return with_setup_time(result, t0, t_solver)
