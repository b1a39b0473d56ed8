"""Failure adaptation for coalition schedules (DBGM section III-C / IV-C): the choice of
re-planning method, above the exact models and the learned policy it chooses between.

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

``method="dbgm"`` re-plans the same job with the learned DBGM policy instead
(:mod:`robosched.learning.coalition.adapt`): milliseconds instead of seconds, not exact.

The returned :class:`~robosched.result.Result` holds a full schedule (frozen + re-planned)
for ``problem`` *with the failure added*, checked by the validator against that problem;
``schedule.metadata`` lists the frozen, restarted and re-planned tasks. Its status and
bound hold *given the executed prefix* (the frozen tasks where they ran): the problem with
the failure alone may have a better schedule, so the message says so and
``metrics.conditional_on_prefix`` is true (see :func:`given_prefix`).
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

from robosched.analysis.coalition import failure_times, greedy, objective_value
from robosched.errors import InputError
from robosched.formulations.coalition_adapt import replan_cpsat, replan_job, replan_milp
from robosched.problems.coalition import CoalitionProblem, RobotFailure
from robosched.problems.coalition_offers import has_team
from robosched.problems.schedule import Schedule
from robosched.result import Result, Status


def with_failure(problem: CoalitionProblem, failure: RobotFailure) -> CoalitionProblem:
    """``problem`` with ``failure`` added (the problem the adapted schedule is for); a
    robot the instance already has failing later now fails at ``failure.time`` instead
    (a robot fails once: the earlier time is the one that counts)."""
    known = problem.failure_time(failure.robot)
    if known is not None and known <= failure.time:
        return problem
    kept = tuple(f for f in problem.failures if f.robot != failure.robot)
    return replace(problem, failures=(*kept, failure))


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
    from robosched.problems.common import check_int
    from robosched.validate import validate

    if not isinstance(problem, CoalitionProblem):
        raise InputError("problem", f"expected a coalition problem, got {type(problem).__name__}")
    if failure.robot not in {r.id for r in problem.robots}:
        raise InputError("failure.robot", f"unknown robot id {failure.robot!r}")
    check_int(failure.time, "failure.time")  # >= 0 and at most MAX_TIME, like an instance's times
    violations = validate(problem, schedule)
    if violations:
        raise InputError("schedule", f"the schedule being executed is not valid: {violations[0]}")


def _replan_reason(problem: CoalitionProblem, replanned: list[str], release: int) -> str | None:
    fail = failure_times(problem)
    for tid in replanned:
        d = problem.task(tid).duration
        first = max(release, problem.task(tid).release)  # neither before the re-plan nor before the task arrives
        lasting = [r.id for r in problem.robots if first + d <= fail.get(r.id, first + d)]
        if has_team(problem, tid, lasting) is False:  # a bounded search; undecided proves nothing
            t = problem.task(tid)
            return (
                f"after the failure no robot or subteam can do task {tid!r} (capabilities {sorted(t.capabilities)}, "
                f"payload {t.payload}) starting at {first} or later: every team able to do it includes a robot "
                f"that has failed or fails before it could finish"
            )
    return None


def adapt(
    problem: CoalitionProblem,
    schedule: Schedule,
    failure: RobotFailure,
    method: str = "cpsat",
    **settings: Any,
) -> Result:
    """Re-plan ``schedule`` after ``failure`` (see the module docstring).

    Parameters
    ----------
    problem, schedule, failure
        The coalition instance, the schedule being executed and the robot failure.
    method
        One of :data:`REPLAN_METHODS`.
    **settings
        :func:`replan_state`'s run settings and options (``time_limit``, ``seed``,
        ``threads``, ``log`` and the method's own), passed on unchanged: the one-failure
        case is that function on the executed schedule's split.

    Returns
    -------
    Result
        The full schedule (kept and re-planned) for ``problem`` with the failure added,
        marked as conditional on the executed prefix.
    """
    if method == "dbgm":  # torch is imported with the method, not on its clock (as ortools for cpsat)
        import robosched.learning.coalition.adapt  # noqa: F401
    t0 = time.perf_counter()
    _check_inputs(problem, schedule, failure)
    if method not in REPLAN_METHODS:
        raise InputError("method", f"unknown adaptation method {method!r} (one of {', '.join(REPLAN_METHODS)})")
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
    # the one-disruption case of the execution simulator's re-planning (robosched.execution)
    result = replan_state(new, frozen, replanned, release, method, **settings)
    result = replace(result, method=label)
    if result.schedule is not None:
        result = replace(result, schedule=replace(result.schedule, metadata={**result.schedule.metadata, **meta}))
    if result.status is Status.INFEASIBLE and not result.message:
        result = replace(result, message="no re-plan of the remaining tasks meets every constraint")
    return _finish(new, given_prefix(result, failure.time, len(frozen)), t0)


def given_prefix(result: Result, time_: int, kept: int) -> Result:
    """``result`` marked as conditional on the executed prefix: ``metrics.conditional_on_prefix``
    and, where it claims something, a message saying what it is conditional on.

    Why: the kept tasks are fixed at the robots and starts they were executed with, so
    ``optimal``, ``infeasible`` and the bound are proofs for the instance with the failure
    *and* that prefix. The instance with the failure alone (what ``adapt --save-instance``
    writes; the coalition format has no fixed rows to encode a prefix) may admit a better
    schedule that moves the kept tasks, so the bare claim would be false for it."""
    prefix = f"the executed prefix ({kept} task{'s' * (kept != 1)} started before {time_} kept)"
    claim = {
        Status.OPTIMAL: f"optimal given {prefix}",
        Status.INFEASIBLE: f"infeasible given {prefix}",
    }.get(result.status)
    if claim is None and result.bound is not None:
        claim = f"bound holds given {prefix}"
    if claim is not None:
        claim += "; the instance alone may admit a better schedule"
    message = "; ".join(x for x in (claim, result.message) if x)
    return replace(result, message=message, metrics={**dict(result.metrics), "conditional_on_prefix": True})


REPLAN_METHODS = ("cpsat", "milp", "dbgm", "dbgm+cpsat", "greedy")


def replan_state(
    problem: CoalitionProblem,
    frozen: dict[str, tuple[tuple[str, ...], int]],
    replanned: list[str],
    release: int,
    method: str = "cpsat",
    time_limit: float = 10.0,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    **options: Any,
) -> Result:
    """Re-plan ``replanned`` from ``release`` on, the ``frozen`` tasks kept (robots, start).

    The core of :func:`adapt`, for any executed state (the execution simulator's
    re-planning, :mod:`robosched.execution`): ``problem`` carries the failures so far and,
    for frozen tasks, the durations they really took (or are expected to take). Methods:
    ``cpsat`` and ``milp`` (the exact re-planning model), ``dbgm`` (the learned policy),
    ``dbgm+cpsat`` (the policy's re-plan as CP-SAT's hint, in the same budget), ``greedy`` (the list scheduler that seeds the exact models: each task, in precedence
    order, takes the team that finishes it earliest)."""
    if method not in REPLAN_METHODS:
        raise InputError("method", f"unknown re-planning method {method!r} (one of {', '.join(REPLAN_METHODS)})")
    label = f"replan:{method}"
    t_start = time.perf_counter()
    reason = _replan_reason(problem, replanned, release)
    if reason is not None:
        return Result(label, Status.INFEASIBLE, solver_status="presolve", message=reason)
    hint = greedy(problem, fixed=frozen, release=release)
    if method == "greedy":
        if hint is None:
            return Result(label, Status.UNKNOWN, message="the list scheduler found no team for some task")
        teams, starts = hint
        from robosched.problems.schedule import Assignment

        dur = {t.id: t.duration for t in problem.tasks}
        rows = tuple(sorted((Assignment(t, teams[t], starts[t], starts[t] + dur[t]) for t in teams),
                            key=lambda a: (a.start, a.task)))
        schedule = Schedule(rows)
        # the objective too: adapt() passes the result through the contract, which compares them
        return Result(label, Status.FEASIBLE, objective=objective_value(problem, schedule), schedule=schedule,
                      source="greedy")
    if method in ("dbgm", "dbgm+cpsat"):
        from robosched.learning.coalition.adapt import REPLAN_S
        from robosched.learning.coalition.adapt import replan as dbgm_replan

        t0 = time.perf_counter()
        # the rollout within the re-plan's own limit (what the checks and the greedy hint left
        # of it), and at most REPLAN_S: a re-plan is for a cell that is waiting
        rollout_s = max(0.0, min(REPLAN_S, time_limit - (t0 - t_start)))
        learned = dbgm_replan(problem, frozen, replanned, release, hint=hint, label=label,
                              time_limit=rollout_s, **options)
        if method == "dbgm" or learned.schedule is None:
            return learned
        rows = learned.schedule.assignments  # the policy's plan seeds CP-SAT for the time left
        hint = ({a.task: tuple(a.robots) for a in rows}, {a.task: int(a.start) for a in rows})
        time_limit = max(0.05, time_limit - (time.perf_counter() - t0))
        method = "cpsat"
    job = replan_job(problem, frozen, replanned, release, hint)
    backend = replan_cpsat if method == "cpsat" else replan_milp
    return replace(backend(job, time_limit=time_limit, seed=seed, threads=threads, log=log, **options), method=label)


def _finish(problem: CoalitionProblem, result: Result, t0: float) -> Result:
    from robosched.solve import checked

    result = replace(result, kind=problem.kind, instance=problem.name, runtime_s=time.perf_counter() - t0)
    return checked(problem, result)
