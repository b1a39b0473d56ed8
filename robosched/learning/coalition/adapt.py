"""DBGM failure adaptation: the learned policy re-plans what a failure leaves open.

:mod:`robosched.adapt` decides what is kept (tasks finished, or
running on other robots), what restarts (the task running on the failed robot) and the
release time; this module re-plans the rest with the DBGM rollout, forming subteams
where a task became individually uncompletable.

The rollout runs inside the coalition event core, which starts at time 0 with every
robot free; the re-planning job is handed to it as an equivalent *shifted* problem:

* the re-planned tasks, with times measured from the release time (a task's own
  release too: one arriving after the re-plan time keeps arriving that much later);
* each robot still busy at the release time with a kept task gets a private capability
  and a "busy" task needing it, as long as the kept task still runs; the policy takes
  these first (they are forced, and urgent by a failure time beyond any schedule's end);
  a re-planned successor of a kept task waits for the busy task;
* failure times shifted by the release time.

The rollout is bounded (``time_limit`` seconds from its start, :data:`REPLAN_S` by
default): a re-plan is for a cell that is waiting. Past it, the rows the policy started by then (the core hands them
back, precedence-closed) are kept, and the greedy list scheduler
(:func:`~robosched.analysis.coalition.greedy`: each task, in precedence order, the team
finishing it earliest) completes the rest after them; the message and
``metrics.dbgm_tasks`` say how many tasks the policy placed. At fleet scale (100 robots,
1,000 tasks, 400-860 of them re-planned) the rollout's first decision alone takes longer
than that, so the re-plan is the greedy one.

The shifted schedule, moved back and joined with the kept rows, is checked by the
validator on the problem with the failure added; should it fail (a robot that failed
*before* the release time can still do zero-duration work in the shifted problem), the
exact adaptation's greedy hint is returned instead, with a message saying so.
"""

from __future__ import annotations

import time
from dataclasses import replace

from robosched.analysis.coalition import objective_value
from robosched.learning.coalition import policy  # torch with the module: imported before a re-plan's clock
from robosched.problems.coalition import CoalitionProblem, CoalitionRobot, CoalitionTask, RobotFailure
from robosched.problems.schedule import Assignment, Schedule
from robosched.result import Result, Status, TracePoint

#: Seconds the DBGM rollout of a re-plan may take by default before the greedy list
#: scheduler completes what it placed: a 6-robot re-plan takes milliseconds, a process's
#: first one up to a few tenths of a second more (the policy's set-up), which must not
#: cut it short.
REPLAN_S = 1.0


def _fresh(prefix: str, taken: set[str]) -> str:
    name, k = prefix, 0
    while name in taken:
        k += 1
        name = f"{prefix}_{k}"
    taken.add(name)
    return name


def shifted_problem(
    problem: CoalitionProblem,
    frozen: dict[str, tuple[tuple[str, ...], int]],
    replanned: list[str],
    release: int,
) -> tuple[CoalitionProblem, frozenset[str]]:
    """The re-planning job as a problem starting at 0, and its busy tasks' ids."""
    taken_t = {t.id for t in problem.tasks}
    taken_c = set(problem.capabilities)
    dur = {t.id: t.duration for t in problem.tasks}
    keep = set(replanned)
    busy_cap: dict[str, str] = {}
    busy_tasks: list[CoalitionTask] = []
    busy_of: dict[str, str] = {}  # kept task still running -> one of its busy tasks
    for tid, (robots, s) in sorted(frozen.items()):
        until = s + dur[tid]
        if until <= release:
            continue
        for r in robots:
            cap = busy_cap.get(r) or busy_cap.setdefault(r, _fresh(f"_busy_{r}", taken_c))
            bid = _fresh(f"_busy_{tid}_{r}", taken_t)
            busy_tasks.append(CoalitionTask(bid, until - release, frozenset({cap}), 0))
            busy_of.setdefault(tid, bid)
    tasks = [replace(t, release=max(0, t.release - release)) for t in problem.tasks if t.id in keep] + busy_tasks
    precedence = [(a, b) for a, b in problem.precedence if a in keep and b in keep]
    precedence += [(busy_of[a], b) for a, b in problem.precedence if b in keep and a in busy_of]
    robots = [
        CoalitionRobot(r.id, r.capabilities | ({busy_cap[r.id]} if r.id in busy_cap else set()), r.payload)
        for r in problem.robots
    ]
    beyond = sum(t.duration for t in tasks) + 1  # after the end of any list schedule
    failures = []
    for r in problem.robots:
        f = problem.failure_time(r.id)
        if f is not None:
            failures.append(RobotFailure(r.id, max(0, f - release)))
        elif r.id in busy_cap:
            failures.append(RobotFailure(r.id, beyond))
    shifted = CoalitionProblem(
        capabilities=(*problem.capabilities, *busy_cap.values()),
        robots=tuple(robots),
        tasks=tuple(tasks),
        precedence=tuple(precedence),
        max_team_size=problem.max_team_size,
        failures=tuple(failures),
        objective=problem.objective,
        resource_weight=problem.resource_weight,
        name=f"{problem.name}-replan",
    )
    return shifted, frozenset(t.id for t in busy_tasks)


def _complete(
    problem: CoalitionProblem, frozen: dict[str, tuple[tuple[str, ...], int]], rows: list[Assignment],
    release: int, total: int,
) -> tuple[list[Assignment] | None, str]:
    """The rollout's ``rows`` (it timed out) and the greedy list scheduler's rows for the
    re-planned tasks it did not reach, after them; ``None`` where greedy finds no team."""
    from robosched.analysis.coalition import greedy

    fixed = {**frozen, **{a.task: (tuple(a.robots), a.start) for a in rows}}
    got = greedy(problem, fixed=fixed, release=release)
    if got is None:
        return None, f"the dbgm rollout ran out of time after {len(rows)} of {total} tasks and greedy found no team"
    teams, starts = got
    dur = {t.id: t.duration for t in problem.tasks}
    rest = [Assignment(t, tuple(teams[t]), starts[t], starts[t] + dur[t]) for t in teams if t not in fixed]
    return rows + rest, (f"the dbgm rollout placed {len(rows)} of {total} re-planned tasks in its time; "
                         "the greedy list scheduler placed the rest after them")


def _sampled(
    problem: CoalitionProblem, shifted: CoalitionProblem, busy: frozenset[str], kept: list[Assignment],
    frozen: dict[str, tuple[tuple[str, ...], int]], release: int, replanned: list[str], model: object,
    matching: str, subteams: str, deadline: float, hint: tuple[dict, dict] | None,
) -> tuple[Schedule | None, str, int, object, int]:
    """The best re-plan of the policy's rollouts until ``deadline``: the first as the network
    was trained (completed by the greedy list scheduler where it ran out of time), then the
    samples of the ``dbgm`` method's default sampling (:func:`~robosched.learning.coalition.policy.rollout_plan`,
    :data:`~robosched.learning.coalition.policy.DEFAULT_NOISE`), each kept only where it is
    complete, valid and better. Why the samples: one greedy rollout of the objective-aware
    checkpoint is 1.16x the optimum on held-out 6r-18t instances, its default sampling 1.04x
    (docs/studies/dbgm.md), and a re-plan of a few robots has the time for them.
    Returns (schedule, message, tasks the policy placed, stats, rollouts)."""
    from robosched.learning.coalition.rollout import RolloutStats, Shared, rollout
    from robosched.validate import validate

    samples = policy.resolve_samples(policy.DEFAULT_SAMPLES, len(replanned))
    shared = Shared(shifted, model)
    total = RolloutStats()
    best: tuple[float, Schedule] | None = None
    message, by_dbgm, runs = "", 0, 0
    for k in range(samples + 1):
        if k and time.perf_counter() >= deadline:
            break
        wait, noisy = policy.rollout_plan(model, k, len(shifted.tasks), len(shifted.robots))
        out, stats = rollout(shifted, model, matching=matching, subteams=subteams, capabilities=problem.capabilities,
                             forced=busy, noise=policy.DEFAULT_NOISE if noisy else 0.0, seed=k,
                             wait=None if k == 0 else wait, deadline=deadline, shared=shared)
        runs += 1
        total.decisions += stats.decisions
        total.pairs_scored += stats.pairs_scored
        if k and out.schedule is None:
            continue  # a sample cut short by the deadline is not completed: the first rollout was
        placed = out.schedule if out.schedule is not None else out.partial if out.timed_out else None
        if placed is None:
            message = out.message
            break
        rows: list[Assignment] | None = [
            Assignment(a.task, a.robots, a.start + release, a.end + release)
            for a in placed.assignments if a.task not in busy
        ]
        own, why = len(rows), ""  # the rows the policy placed, before any greedy completion
        if out.schedule is None and not rows and hint is not None:  # greedy from the same state: the hint
            rows, why = None, f"the dbgm rollout placed none of {len(replanned)} re-planned tasks in its time"
        elif out.schedule is None:
            rows, why = _complete(problem, frozen, rows, release, len(replanned))  # type: ignore[arg-type]
        if rows is None:
            message = why
            break
        schedule = Schedule(tuple(sorted(kept + rows, key=lambda a: (a.start, a.task))))
        if validate(problem, schedule):
            if k == 0:
                message = "the dbgm re-plan broke a constraint of the kept part"
            continue
        value = objective_value(problem, schedule)
        if best is None or value < best[0] - 1e-9:
            best, message, by_dbgm = (value, schedule), why, own
        if out.schedule is None:
            break  # the first rollout ran out of time: no time for samples
    return (None if best is None else best[1]), message, by_dbgm, total, runs


def replan(
    problem: CoalitionProblem,
    frozen: dict[str, tuple[tuple[str, ...], int]],
    replanned: list[str],
    release: int,
    *,
    hint: tuple[dict, dict] | None = None,
    matching: str | None = None,
    subteams: str | None = None,
    checkpoint: str | None = None,
    label: str = "adapt:dbgm",
    time_limit: float | None = None,
) -> Result:
    """The DBGM re-plan of ``replanned`` after ``release`` on ``problem`` (failure added);
    the rollout stops after ``time_limit`` seconds (:data:`REPLAN_S` if ``None``) and the
    greedy list scheduler completes it (see the module docstring)."""

    matching = matching or policy.DEFAULT_MATCHING
    subteams = subteams or policy.DEFAULT_SUBTEAMS
    policy.check_options(matching, subteams)
    t0 = time.perf_counter()
    dur = {t.id: t.duration for t in problem.tasks}
    kept = [Assignment(t, robots, s, s + dur[t]) for t, (robots, s) in frozen.items()]
    message = ""
    schedule: Schedule | None = None
    stats = None
    rollouts = 0
    by_dbgm = 0  # re-planned tasks the rollout placed (the greedy list scheduler the rest)
    if replanned:
        model, _ = policy.load_model(checkpoint)
        shifted, busy = shifted_problem(problem, frozen, replanned, release)
        # from the rollout's start: loading the network (once per process, cached by the OS
        # after) and building the shifted job are not the policy's time
        deadline = time.perf_counter() + (REPLAN_S if time_limit is None else time_limit)
        schedule, message, by_dbgm, stats, rollouts = _sampled(
            problem, shifted, busy, kept, frozen, release, replanned, model, matching, subteams, deadline, hint)
    else:
        schedule = Schedule(tuple(sorted(kept, key=lambda a: (a.start, a.task))))
    elapsed = time.perf_counter() - t0
    metrics = {"matching": matching, "subteams": subteams, "replan_s": elapsed,
               "rollout_limit_s": REPLAN_S if time_limit is None else time_limit}
    if stats is not None:
        metrics.update(decisions=stats.decisions, pairs_scored=stats.pairs_scored, rollouts=rollouts)
    if replanned:
        metrics["dbgm_tasks"] = by_dbgm
    if schedule is None and hint is not None:
        teams, starts = hint
        schedule = Schedule(tuple(sorted(
            (Assignment(t, tuple(teams[t]), starts[t], starts[t] + dur[t]) for t in teams),
            key=lambda a: (a.start, a.task),
        )))
        message = f"{message}; returned the greedy re-plan instead"
        metrics["dbgm_tasks"] = 0
    if schedule is None:
        return Result(label, Status.UNKNOWN, kind=problem.kind, instance=problem.name, runtime_s=elapsed,
                      solver_status="no_schedule", message=message or "the dbgm re-plan got stuck",
                      trace=(TracePoint(elapsed, None, None, "dbgm"),), metrics=metrics)
    value = objective_value(problem, schedule)
    schedule = replace(schedule, metadata={**schedule.metadata, "method": label})
    return Result(
        label, Status.FEASIBLE, kind=problem.kind, instance=problem.name, objective=value, runtime_s=elapsed,
        schedule=schedule, solver_status="COMPLETE", message=message.lstrip("; "),
        trace=(TracePoint(elapsed, value, None, "dbgm"),), metrics=metrics,
    )
