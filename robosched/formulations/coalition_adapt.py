"""Failure adaptation for coalition schedules (DBGM section III-C / IV-C), done exactly.

When robot ``failure.robot`` fails at ``failure.time`` while ``schedule`` is executing:

* tasks that finished by then (end <= time) stay as they were;
* tasks running at that time (start < time < end) on other robots keep running, with
  the same robots and times;
* a task running on the failed robot at that time is lost and **restarted from scratch**
  (its partial work is not credited: DBGM tasks such as carrying a box are not
  divisible), re-planned like a task not yet started;
* every task not yet started (start >= time), and the restarted one, is re-planned by
  the exact model (CP-SAT by default, or the MILP) with start >= time, on the problem
  with the failure added, so the failed robot cannot take any task ending after it
  fails. Where no remaining robot can do a task alone the model forms a subteam, as in
  the paper's Table II.

The returned :class:`~robosched.result.Result` holds a full schedule (frozen + re-planned)
for ``problem`` *with the failure added*, checked by the validator against that problem;
``schedule.metadata`` lists the frozen, restarted and re-planned tasks.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

from robosched.errors import InputError
from robosched.formulations.coalition_common import failure_times, greedy, team_for
from robosched.problems.coalition import CoalitionProblem, RobotFailure
from robosched.problems.schedule import Schedule
from robosched.result import Result, Status


def with_failure(problem: CoalitionProblem, failure: RobotFailure) -> CoalitionProblem:
    """``problem`` with ``failure`` added (the problem the adapted schedule is for)."""
    return replace(problem, failures=(*problem.failures, failure))


def split(
    problem: CoalitionProblem, schedule: Schedule, failure: RobotFailure
) -> tuple[dict[str, tuple[tuple[str, ...], int]], list[str], list[str]]:
    """(frozen tasks -> (robots, start), restarted task ids, re-planned task ids)."""
    t = failure.time
    frozen: dict[str, tuple[tuple[str, ...], int]] = {}
    restarted: list[str] = []
    replanned: list[str] = []
    rows = schedule.by_task()
    for task in problem.tasks:
        a = rows[task.id]
        robots = tuple(dict.fromkeys(a.robots))
        if a.end <= t:
            frozen[task.id] = (robots, a.start)
        elif a.start < t:
            if failure.robot in robots:
                restarted.append(task.id)
                replanned.append(task.id)
            else:
                frozen[task.id] = (robots, a.start)
        else:
            replanned.append(task.id)
    return frozen, restarted, replanned


def _check_inputs(problem: CoalitionProblem, schedule: Schedule, failure: RobotFailure) -> None:
    from robosched.validate import validate

    if not isinstance(problem, CoalitionProblem):
        raise InputError("problem", f"expected a coalition problem, got {type(problem).__name__}")
    if failure.robot not in {r.id for r in problem.robots}:
        raise InputError("failure.robot", f"unknown robot id {failure.robot!r}")
    if not isinstance(failure.time, int) or isinstance(failure.time, bool) or failure.time < 0:
        raise InputError("failure.time", f"must be an integer >= 0, got {failure.time!r}")
    violations = validate(problem, schedule)
    if violations:
        raise InputError("schedule", f"the schedule being executed is not valid: {violations[0]}")


def _replan_reason(problem: CoalitionProblem, replanned: list[str], release: int) -> str | None:
    fail = failure_times(problem)
    for tid in replanned:
        d = problem.task(tid).duration
        if not any(all(release + d <= fail.get(r, release + d) for r in team) for team in problem.feasible_teams(tid)):
            t = problem.task(tid)
            return (
                f"after the failure no robot or subteam can do task {tid!r} (capabilities {sorted(t.capabilities)}, "
                f"payload {t.payload}) starting at {release} or later: every team able to do it includes a robot "
                f"that has failed or fails before it could finish"
            )
    return None


def adapt(
    problem: CoalitionProblem,
    schedule: Schedule,
    failure: RobotFailure,
    method: str = "cpsat",
    time_limit: float = 10.0,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    **options: Any,
) -> Result:
    """Re-plan ``schedule`` after ``failure`` (see the module docstring)."""
    t0 = time.perf_counter()
    _check_inputs(problem, schedule, failure)
    if method not in ("cpsat", "milp"):
        raise InputError("method", f"unknown adaptation method {method!r} (cpsat or milp)")
    new = with_failure(problem, failure)
    frozen, restarted, replanned = split(problem, schedule, failure)
    release = failure.time
    meta = {
        "failure": {"robot": failure.robot, "time": failure.time},
        "frozen": sorted(frozen),
        "restarted": restarted,
        "replanned": replanned,
    }
    label = f"adapt:{method}"
    reason = _replan_reason(new, replanned, release)
    if reason is not None:
        return _finish(new, Result(label, Status.INFEASIBLE, solver_status="presolve", message=reason), t0)
    hint = greedy(new, fixed=frozen, release=release)
    if method == "cpsat":
        result = _adapt_cpsat(new, frozen, replanned, release, hint, time_limit, seed, threads, log, options)
    else:
        result = _adapt_milp(new, frozen, replanned, release, hint, time_limit, seed, threads, log, options)
    result = replace(result, method=label)
    if result.schedule is not None:
        result = replace(result, schedule=replace(result.schedule, metadata={**result.schedule.metadata, **meta}))
    if result.status is Status.INFEASIBLE and not result.message:
        result = replace(result, message="no re-plan of the remaining tasks meets every constraint")
    return _finish(new, result, t0)


def _finish(problem: CoalitionProblem, result: Result, t0: float) -> Result:
    from robosched.solve import checked

    result = replace(result, kind=problem.kind, instance=problem.name, runtime_s=time.perf_counter() - t0)
    return checked(problem, result)


def _model_team(problem: CoalitionProblem, task: str, robots: tuple[str, ...]) -> tuple[str, ...]:
    team = team_for(problem, task, robots)
    if team is None:  # the schedule was validated, so some minimal team lies inside
        raise InputError("schedule", f"robots {list(robots)} cannot do task {task!r}")
    return team


def _adapt_cpsat(
    problem: CoalitionProblem,
    frozen: dict[str, tuple[tuple[str, ...], int]],
    replanned: list[str],
    release: int,
    hint: tuple[dict, dict] | None,
    time_limit: float,
    seed: int,
    threads: int | None,
    log: bool,
    options: dict[str, Any],
) -> Result:
    from robosched.formulations.cpsat.coalition import build, solve_model
    from robosched.problems.schedule import Assignment

    dur = {t.id: t.duration for t in problem.tasks}
    end_frozen = max((s + dur[t] for t, (_, s) in frozen.items()), default=0)
    horizon = max(release, end_frozen) + sum(dur[t] for t in replanned)
    cm = build(problem, horizon=max(horizon, problem.horizon()))
    m = cm.model
    for tid, (robots, s) in frozen.items():
        team = _model_team(problem, tid, robots)
        m.add(cm.start[tid] == s)
        m.add(cm.presence[(tid, team)] == 1)
        cm.fixed_robots[tid] = robots
        # Robots beyond the minimal team are busy too: keep re-planned tasks off them.
        for r in set(robots) - set(team):
            for other in replanned:
                if (other, r) in cm.busy and s + dur[tid] > release:
                    m.add(cm.start[other] >= s + dur[tid]).only_enforce_if(cm.busy[(other, r)])
    for tid in replanned:
        m.add(cm.start[tid] >= release)
    if hint is not None:
        from robosched.formulations.cpsat.coalition import add_hint

        teams, starts = hint
        rows = [Assignment(t, teams[t], starts[t], starts[t] + dur[t]) for t in teams]
        cm.notes.extend(add_hint(cm, Schedule(tuple(rows))))
    return solve_model(cm, time_limit=time_limit, seed=seed, threads=threads, log=log, **options)


def _adapt_milp(
    problem: CoalitionProblem,
    frozen: dict[str, tuple[tuple[str, ...], int]],
    replanned: list[str],
    release: int,
    hint: tuple[dict, dict] | None,
    time_limit: float,
    seed: int,
    threads: int | None,
    log: bool,
    options: dict[str, Any],
) -> Result:
    import pyomo.environ as pyo

    from robosched.formulations.milp.coalition import build, solve_model

    dur = {t.id: t.duration for t in problem.tasks}
    end_frozen = max((s + dur[t] for t, (_, s) in frozen.items()), default=0)
    horizon = max(release, end_frozen) + sum(dur[t] for t in replanned)
    m = build(problem, horizon_=max(horizon, problem.horizon()))
    H = m.horizon
    m.fixed = frozen
    m.release = release
    extra = []
    for tid, (robots, s) in frozen.items():
        team = _model_team(problem, tid, robots)
        for k, tm in enumerate(m.teams[tid]):
            m.z[tid, k].fix(int(tm == team))
        m.s[tid].fix(s)
        for r in set(robots) - set(team):
            for other in replanned:
                if (other, r) in m.B and s + dur[tid] > release:
                    extra.append((other, r, s + dur[tid]))
    m.adapt_release = pyo.Constraint(replanned, rule=lambda _m, t: _m.s[t] >= release)
    m.adapt_extra = pyo.Constraint(
        range(len(extra)),
        rule=lambda _m, i: _m.s[extra[i][0]] >= extra[i][2] - H * (1 - _m.b[extra[i][0], extra[i][1]]),
    )
    start = None
    if hint is not None:
        teams, starts = hint
        start = ({t: _model_team(problem, t, teams[t]) for t in teams}, starts)
    return solve_model(m, start=start, time_limit=time_limit, seed=seed, threads=threads, log=log, **options)
