"""The exact re-planning models of coalition failure adaptation: CP-SAT or the MILP with
the executed prefix fixed (robots and starts) and every other task from the release on.

Why here and not with the choice of method (:mod:`robosched.adapt`): these are models, and
a formulation never imports the learned policy or the method registry.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from robosched.analysis.coalition import Team, team_for
from robosched.errors import InputError
from robosched.formulations.deadline import build_or_timeout
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Schedule
from robosched.result import Result

M = TypeVar("M")


def continue_plan(
    problem: CoalitionProblem,
    frozen: dict[str, tuple[tuple[str, ...], int]],
    release: int,
    *,
    hint: Schedule | None = None,
    **solve_kw: Any,
) -> Result:
    """CP-SAT's best completion of a partial schedule: the ``frozen`` tasks keep their
    robots and starts, every other task starts at ``release`` or later (``hint``: a
    complete schedule whose other rows seed the search, e.g. a policy's own completion).

    The same model as failure adaptation, without a failure: what DAgger asks the expert
    at a state the learned policy reached (:mod:`robosched.learning.coalition.dagger`)."""
    replanned = [t.id for t in problem.tasks if t.id not in frozen]
    seed = None
    if hint is not None:  # every row: the frozen ones agree with ``frozen``, so the hint is complete
        rows = hint.assignments
        seed = ({a.task: tuple(a.robots) for a in rows}, {a.task: int(a.start) for a in rows})
    job = replan_job(problem, frozen, replanned, release, seed)
    return replan_cpsat(job, **solve_kw)


def _model_team(problem: CoalitionProblem, task: str, robots: tuple[str, ...]) -> tuple[str, ...]:
    team = team_for(problem, task, robots)
    if team is None:  # the schedule was validated, so some minimal team lies inside
        raise InputError("schedule", f"robots {list(robots)} cannot do task {task!r}")
    return team


@dataclass(frozen=True)
class ReplanJob:
    """The re-planning job both backends turn into a model (see :func:`replan_job`)."""

    problem: CoalitionProblem  # with the failure added
    frozen: dict[str, tuple[tuple[str, ...], int]]
    replanned: list[str]
    release: int
    hint: tuple[dict, dict] | None
    horizon: int
    teams: dict[str, Team]  # each frozen task's minimal team
    # per frozen task: (re-planned task, robot, until) where that robot is still busy
    blocks: dict[str, list[tuple[str, str, int]]]

    @property
    def fixed_robots(self) -> dict[str, tuple[str, ...]]:
        """Each frozen task's robots, as both backends' ``build`` takes them."""
        return {t: robots for t, (robots, _) in self.frozen.items()}


def replan_job(
    problem: CoalitionProblem,
    frozen: dict[str, tuple[tuple[str, ...], int]],
    replanned: list[str],
    release: int,
    hint: tuple[dict, dict] | None,
) -> ReplanJob:
    """What both backends fix for the frozen part: the horizon, each frozen task's
    minimal team, and per frozen task the (re-planned task, robot, until) blocks.

    A frozen row may list robots beyond its minimal team; they are busy too, so a
    re-planned task that could use such a robot must start after that row ends when it
    does use it (only rows still running after ``release`` matter).
    """
    dur = {t.id: t.duration for t in problem.tasks}
    end_frozen = max((s + dur[t] for t, (_, s) in frozen.items()), default=0)
    # the re-planned tasks one after another, from when all of them may start
    arrive = max((problem.task(t).release for t in replanned), default=0)
    horizon = max(release, end_frozen, arrive) + sum(dur[t] for t in replanned)
    able = {t: {r for team in problem.feasible_teams(t) for r in team} for t in replanned}
    teams: dict[str, Team] = {}
    blocks: dict[str, list[tuple[str, str, int]]] = {}
    for tid, (robots, s) in frozen.items():
        team = teams[tid] = _model_team(problem, tid, robots)
        until = s + dur[tid]
        blocks[tid] = [
            (other, r, until)
            for r in set(robots) - set(team)
            for other in replanned
            if r in able[other] and until > release
        ]
    return ReplanJob(problem, frozen, replanned, release, hint, max(horizon, problem.horizon()), teams, blocks)


def replan_cpsat(job: ReplanJob, **solve_kw: Any) -> Result:
    from robosched.formulations.cpsat.coalition import add_hint, build, solve_model
    from robosched.problems.schedule import Assignment

    dur = {t.id: t.duration for t in job.problem.tasks}
    # Kept rows are priced from the robots they list, which may be more than a minimal
    # team (the model's team literal is only the minimal team inside them).
    t0 = time.perf_counter()
    cm = _build(job, build, "cpsat", t0, solve_kw)
    if isinstance(cm, Result):
        return cm
    m = cm.model
    for tid, (_robots, s) in job.frozen.items():
        m.add(cm.start[tid] == s)
        m.add(cm.presence[(tid, job.teams[tid])] == 1)
        for other, r, until in job.blocks[tid]:
            m.add(cm.start[other] >= until).only_enforce_if(cm.busy[(other, r)])
    for tid in job.replanned:
        m.add(cm.start[tid] >= job.release)
    if job.hint is not None:
        teams, starts = job.hint
        rows = [Assignment(t, teams[t], starts[t], starts[t] + dur[t]) for t in teams]
        cm.notes.extend(add_hint(cm, Schedule(tuple(rows))))
    return solve_model(cm, **_left(solve_kw, t0))


def replan_milp(job: ReplanJob, **solve_kw: Any) -> Result:
    import pyomo.environ as pyo

    from robosched.formulations.milp.coalition import build, solve_model

    t0 = time.perf_counter()
    m = _build(job, build, "milp", t0, solve_kw)
    if isinstance(m, Result):
        return m
    H = m.horizon
    m.fixed = job.frozen
    m.release = job.release
    extra = []
    for tid, (_, s) in job.frozen.items():
        for k, tm in enumerate(m.teams[tid]):
            m.z[tid, k].fix(int(tm == job.teams[tid]))
        m.s[tid].fix(s)
        extra.extend(job.blocks[tid])
    m.adapt_release = pyo.Constraint(job.replanned, rule=lambda _m, t: _m.s[t] >= job.release)
    m.adapt_extra = pyo.Constraint(
        range(len(extra)),
        rule=lambda _m, i: _m.s[extra[i][0]] >= extra[i][2] - H * (1 - _m.b[extra[i][0], extra[i][1]]),
    )
    start = None
    if job.hint is not None:
        teams, starts = job.hint
        start = ({t: _model_team(job.problem, t, teams[t]) for t in teams}, starts)
    return solve_model(m, start=start, **_left(solve_kw, t0))


def _build(job: ReplanJob, build: Callable[..., M], method: str, t0: float, solve_kw: dict[str, Any]) -> M | Result:
    """``build(problem, horizon, fixed_robots)`` of either backend under the re-plan's
    limit from ``t0``, or ``unknown`` where the build ran out of it."""
    return build_or_timeout(
        lambda at: build(job.problem, job.horizon, job.fixed_robots, deadline=at),
        t0 + _limit(solve_kw), method, "coalition", job.problem.name, t0,
    )


def _limit(solve_kw: dict[str, Any]) -> float:
    """The re-plan's time limit (``solve_model``'s default where none is given)."""
    return float(solve_kw.get("time_limit", 10.0))


def _left(solve_kw: dict[str, Any], t0: float) -> dict[str, Any]:
    """``solve_kw`` with the time limit less what building the model took since ``t0``."""
    return {**solve_kw, "time_limit": max(0.05, _limit(solve_kw) - (time.perf_counter() - t0))}
