"""Per kind: a plan as activities, the realised instance, and the residual re-planning job.

Each kind has an adapter object (:data:`TEMPORAL`, :data:`COALITION`, :data:`TRANSPORT`)
that its :class:`robosched.kinds.Kind` record names; the functions here ask the
problem's record for it, so a new kind is a new adapter, not a branch in each function.

Why here and not in the simulator: the executor (:mod:`.simulator`) knows only
activities, robots and time lags. What a plan's rows mean (a temporal wait, a coalition
precedence, the proximity rule), what a realised instance is, and how the rest of the
work becomes a problem a solver can take are the kinds' own business.

Temporal (one robot per task): an activity per task; it follows its robot's previous
task, every wait constraint (``second`` after ``first`` ends + wait), the proximity rule
(a nearby task planned earlier must end first) and every STN edge that is a lower bound
satisfied in the plan's order; release times hold. Deadlines and upper-bound STN edges
cannot be enforced by dispatching; the validator reports them when noise breaks them.

Coalition (a team per task): an activity per task, all team members at once; it follows
each member's previous task and its precedence predecessors.

The realised instance is the planned one with every duration multiplied by its task's
noise factor (rounded as :func:`~.disturbances.realised` does; for temporal tasks, on
every robot), plus the failures that happened (coalition); an executed schedule is
checked against it.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

from robosched.errors import InputError
from robosched.execution import transport
from robosched.execution.disturbances import MachineDown, RobotDown, realised
from robosched.execution.simulator import Activity, Execution
from robosched.problems import Schedule, TemporalProblem, TransportProblem
from robosched.problems.coalition import RobotFailure
from robosched.problems.schedule import Assignment
from robosched.problems.temporal import TemporalTask, Wait

SUPPORTED = ("temporal", "coalition", "transport")


class TaskKind:
    """The adapter of a kind whose plan rows are tasks (coalition here; temporal
    overrides what differs): one activity per task, all its robots at once."""

    def task_ids(self, problem: Any) -> list[str]:
        return [t.id for t in problem.tasks]

    def robots_of(self, problem: Any) -> list[str]:
        return [r.id for r in problem.robots]

    def machines_of(self, problem: Any) -> list[str]:
        return []

    def plan_rows(self, problem: Any, plan: Schedule) -> dict[str, Any]:
        rows = {a.task: a for a in plan.assignments}
        missing = [t for t in self.task_ids(problem) if t not in rows]
        if missing:
            raise InputError("result", f"the plan has no row for task {missing[0]!r}: simulate a complete schedule")
        return rows

    def planned_duration(self, problem: Any, task: str, robots: tuple[str, ...]) -> int:
        return int(problem.task(task).duration)

    def with_arrival(self, problem: Any, arrival: Any) -> Any:
        like = problem.task(arrival.like)
        new = replace(like, id=arrival.id, release=arrival.time)  # the kind's ``release`` (its validator checks it)
        return replace(problem, tasks=(*problem.tasks, new))

    def realised_problem(self, problem: Any, factors: dict[str, float], failures: tuple[RobotDown, ...],
                         downs: tuple[MachineDown, ...]) -> Any:
        tasks = tuple(replace(t, duration=realised(t.duration, factors.get(t.id, 1.0))) for t in problem.tasks)
        return replace(problem, tasks=tasks, failures=_failures_added(problem, failures))

    def lost_deadlines(self, problem: Any, factors: dict[str, float]) -> list[str]:
        return []

    def activities(
        self, problem: Any, plan: dict[str, Any], factors: dict[str, float], fixed: dict[str, tuple[int, int]] | None,
        downs: tuple[MachineDown, ...],
    ) -> tuple[list[Activity], dict[str, list[str]]]:
        fixed = fixed or {}
        # what has run first, then the plan (a plan row's time may lie before an executed one's)
        rows = sorted(plan.values(), key=lambda a: (a.task not in fixed, a.start, a.end, a.task))
        pos = {a.task: a for a in rows}
        acts: dict[str, Activity] = {}
        queues: dict[str, list[str]] = {}
        last: dict[str, str] = {}
        for a in rows:
            robots = tuple(dict.fromkeys(a.robots))
            dur = realised(self.planned_duration(problem, a.task, robots), factors.get(a.task, 1.0))
            act = Activity(a.task, robots, dur, fixed=fixed.get(a.task))
            for r in robots:
                queues.setdefault(r, []).append(a.task)
                if r in last:
                    act.after.append((last[r], 0))
                last[r] = a.task
            acts[a.task] = act
        self.edges(problem, pos, acts)
        return list(acts.values()), queues

    def edges(self, problem: Any, pos: dict[str, Assignment], acts: dict[str, Activity]) -> None:
        """The kind's own time lags between planned tasks (coalition: precedence) and release
        times: a task whose predecessors and robots are done early still waits for its release."""
        for t in problem.tasks:
            if t.id in acts and getattr(t, "release", 0):
                acts[t.id].release = max(acts[t.id].release, int(t.release))
        for first, second in problem.precedence:
            if first in acts and second in acts:
                acts[second].after.append((first, 0))

    def executed_schedule(self, problem: Any, plan_rows: dict[str, Any], run: Execution) -> Schedule:
        rows = [
            Assignment(tid, tuple(plan_rows[tid].robots), run.start[tid], run.end[tid])
            for tid in self.task_ids(problem)
            if tid in run.end
        ]
        return Schedule(tuple(sorted(rows, key=lambda a: (a.start, a.task))))

    def replan(
        self, problem: Any, plan_rows: dict[str, Any], run: Execution, t: int, method: str, budget: float,
        factors: dict[str, float], seed: int, failed: dict[str, int] | None, downs: tuple[MachineDown, ...],
    ) -> tuple[dict[str, Any] | None, str, Any]:
        new, why, res = self.replan_tasks(problem, plan_rows, run, t, method, budget, seed)
        return (None if new is None else {a.task: a for a in new}), why, res

    def replan_tasks(
        self, problem: Any, plan_rows: dict[str, Assignment], run: Execution, t: int, method: str, budget: float,
        seed: int,
    ) -> tuple[list[Assignment] | None, str, Any]:
        """New rows for the tasks not done or running (coalition: through
        :func:`robosched.adapt.replan_state`, done tasks as they ran, running ones as expected)."""
        from robosched.adapt import replan_state

        done = {tid: run.end[tid] for tid in run.end if run.end[tid] <= t}
        running = {tid: run.start[tid] for tid in run.running}
        dur: dict[str, int] = {}
        frozen: dict[str, tuple[tuple[str, ...], int]] = {}
        for tid in [*done, *running]:
            robots = tuple(plan_rows[tid].robots)
            s = run.start[tid]
            if tid in done:
                dur[tid] = run.end[tid] - s
            else:
                dur[tid] = max(s + self.planned_duration(problem, tid, robots), t + 1) - s
            frozen[tid] = (robots, s)
        tasks = tuple(replace(x, duration=dur.get(x.id, x.duration)) if x.id in dur else x for x in problem.tasks)
        have = {f.robot for f in problem.failures}
        fails = (*problem.failures, *(RobotFailure(r, ft) for r, ft in run.failed.items() if r not in have))
        state = replace(problem, tasks=tasks, failures=fails)
        replanned = [x.id for x in problem.tasks if x.id not in frozen]
        if not replanned:
            return [], "", None
        res = replan_state(state, frozen, replanned, max(t, 0), method=method, time_limit=budget, seed=seed, threads=1)
        if res.schedule is None:
            return None, res.message or f"{method} found no re-plan ({res.status})", res
        rows = [a for a in res.schedule.assignments if a.task in set(replanned)]
        return rows, "", res


class TemporalKind(TaskKind):
    """One robot per task; waits, the proximity rule and STN edges as time lags, and
    deadlines that noise can make impossible."""

    def robots_of(self, problem: Any) -> list[str]:
        return list(problem.robots)

    def planned_duration(self, problem: Any, task: str, robots: tuple[str, ...]) -> int:
        return int(problem.task(task).durations[robots[0]])

    def with_arrival(self, problem: Any, arrival: Any) -> Any:
        like = problem.task(arrival.like)
        new = TemporalTask(arrival.id, dict(like.durations), deadline=None, release=arrival.time, location=like.location)
        return replace(problem, tasks=(*problem.tasks, new))

    def realised_problem(self, problem: Any, factors: dict[str, float], failures: tuple[RobotDown, ...],
                         downs: tuple[MachineDown, ...]) -> Any:
        tasks = []
        for t in problem.tasks:
            durations = {r: realised(d, factors.get(t.id, 1.0)) for r, d in t.durations.items()}
            deadline = t.deadline
            if deadline is not None and deadline < (t.release or 0) + min(durations.values()):
                deadline = None
            tasks.append(replace(t, durations=durations, deadline=deadline))
        return replace(problem, tasks=tuple(tasks), failures=_failures_added(problem, failures))

    def lost_deadlines(self, problem: Any, factors: dict[str, float]) -> list[str]:
        out = []
        for t in problem.tasks:
            if t.deadline is None:
                continue
            shortest = min(realised(d, factors.get(t.id, 1.0)) for d in t.durations.values())
            if t.deadline < (t.release or 0) + shortest:
                out.append(f"[deadline] task {t.id!r} cannot meet its deadline {t.deadline}: it took {shortest} or more")
        return out

    def edges(self, problem: Any, pos: dict[str, Assignment], acts: dict[str, Activity]) -> None:
        _temporal_edges(problem, pos, acts)

    def replan_tasks(
        self, problem: Any, plan_rows: dict[str, Assignment], run: Execution, t: int, method: str, budget: float,
        seed: int,
    ) -> tuple[list[Assignment] | None, str, Any]:
        """New rows for the residual temporal problem (:func:`residual_temporal`), its
        deadlines and then STN edges dropped where no re-plan meets them."""
        from robosched.solve import solve

        done = {tid: run.end[tid] for tid in run.end if run.end[tid] <= t}
        running = {tid: run.start[tid] for tid in run.running}
        failed = set(run.failed)

        def expected_end(tid: str) -> int:
            r = plan_rows[tid].robots[0]
            return max(run.start[tid] + self.planned_duration(problem, tid, (r,)), t + 1)

        d = {tid: (plan_rows[tid].robots[0], run.start[tid], run.end[tid]) for tid in done}
        rn = {tid: (plan_rows[tid].robots[0], s, expected_end(tid)) for tid, s in running.items()}
        try:
            residual, busy = residual_temporal(problem, d, rn, failed, t)
        except InputError as exc:  # e.g. a task only failed robots could do
            return None, f"no re-planning problem: {exc.message}", None
        if not [x for x in residual.tasks if x.id not in busy]:
            return [], "", None
        t0 = time.perf_counter()
        res = solve(residual, method, time_limit=budget, threads=1, seed=seed)
        for relaxed in _relaxations(residual, busy):
            if res.schedule is not None:
                break
            # Deadlines the disruption made impossible together: finish the work late rather
            # than stop (the validator then reports each miss), as a cell would.
            left = max(0.05, budget - (time.perf_counter() - t0))
            res = solve(relaxed, method, time_limit=left, threads=1, seed=seed)
        if res.schedule is None:
            return None, res.message or f"{method} found no re-plan ({res.status})", res
        rows = [a for a in res.schedule.assignments if a.task not in busy]
        return rows, "", res


class TransportKind:
    """Operations and moves as activities: :mod:`robosched.execution.transport`."""

    def task_ids(self, problem: TransportProblem) -> list[str]:
        return transport.task_ids(problem)

    def robots_of(self, problem: TransportProblem) -> list[str]:
        return [r.id for r in problem.robots]

    def machines_of(self, problem: TransportProblem) -> list[str]:
        return [m.id for m in problem.machines]

    def plan_rows(self, problem: TransportProblem, plan: Schedule) -> dict[str, Any]:
        return transport.plan_rows(problem, plan)

    def planned_duration(self, problem: Any, task: str, robots: tuple[str, ...]) -> int:
        return int(problem.task(task).duration)

    def with_arrival(self, problem: Any, arrival: Any) -> Any:
        return TaskKind.with_arrival(COALITION, problem, arrival)

    def realised_problem(self, problem: TransportProblem, factors: dict[str, float], failures: tuple[RobotDown, ...],
                         downs: tuple[MachineDown, ...]) -> Any:
        return transport.realised_problem(problem, factors, failures, downs)

    def lost_deadlines(self, problem: Any, factors: dict[str, float]) -> list[str]:
        return []

    def activities(
        self, problem: TransportProblem, plan: dict[str, Any], factors: dict[str, float],
        fixed: dict[str, tuple[int, int]] | None, downs: tuple[MachineDown, ...],
    ) -> tuple[list[Activity], dict[str, list[str]]]:
        return transport.activities(problem, plan, factors, fixed, downs)

    def executed_schedule(self, problem: Any, plan_rows: dict[str, Any], run: Execution) -> Schedule:
        return transport.executed_schedule(plan_rows, run)

    def replan(
        self, problem: TransportProblem, plan_rows: dict[str, Any], run: Execution, t: int, method: str, budget: float,
        factors: dict[str, float], seed: int, failed: dict[str, int] | None, downs: tuple[MachineDown, ...],
    ) -> tuple[dict[str, Any] | None, str, Any]:
        return transport.replan(problem, plan_rows, run, t, method, budget, factors, dict(failed or run.failed),
                                downs, seed=seed)


TEMPORAL = TemporalKind()
COALITION = TaskKind()
TRANSPORT = TransportKind()


def _adapter(problem: Any) -> Any:
    """The execution adapter the problem's kind record names."""
    from robosched.kinds import kind_of

    return kind_of(problem).load("execution")


def task_ids(problem: Any) -> list[str]:
    """What duration noise draws one factor for: tasks, or (transport) operations."""
    ids: list[str] = _adapter(problem).task_ids(problem)
    return ids


def robots_of(problem: Any) -> list[str]:
    """The robots that can fail."""
    robots: list[str] = _adapter(problem).robots_of(problem)
    return robots


def machines_of(problem: Any) -> list[str]:
    """Machines that can break down (transport only)."""
    machines: list[str] = _adapter(problem).machines_of(problem)
    return machines


def plan_rows(problem: Any, plan: Schedule) -> dict[str, Any]:
    """The plan's rows by id (every task, or every operation and move)."""
    rows: dict[str, Any] = _adapter(problem).plan_rows(problem, plan)
    return rows


def planned_duration(problem: Any, task: str, robots: tuple[str, ...]) -> int:
    """The planned duration of ``task`` on ``robots``."""
    return int(_adapter(problem).planned_duration(problem, task, robots))


def with_arrival(problem: Any, arrival: Any) -> Any:
    """``problem`` with the task of ``arrival`` added (see :class:`~.disturbances.Arrival`)."""
    return _adapter(problem).with_arrival(problem, arrival)


def realised_problem(problem: Any, factors: dict[str, float], failures: tuple[RobotDown, ...] = (),
                     downs: tuple[MachineDown, ...] = ()) -> Any:
    """The instance as it happened: durations times their task's factor (and the failures).
    A temporal deadline that the realised durations make impossible (before release +
    shortest duration) is dropped here, since no instance can hold it; :func:`lost_deadlines`
    counts those misses."""
    return _adapter(problem).realised_problem(problem, factors, failures, downs)


def _failures_added(problem: Any, failures: tuple[RobotDown, ...]) -> tuple[RobotFailure, ...]:
    """The instance's failures plus those that happened (a robot fails once: the first counts)."""
    known = {f.robot for f in problem.failures}
    return (*problem.failures, *(RobotFailure(f.robot, f.time) for f in failures if f.robot not in known))


def lost_deadlines(problem: Any, factors: dict[str, float]) -> list[str]:
    """Temporal deadlines that the realised durations alone make impossible (see
    :func:`realised_problem`), as violation lines."""
    lost: list[str] = _adapter(problem).lost_deadlines(problem, factors)
    return lost


def activities(
    problem: Any, plan: dict[str, Any], factors: dict[str, float], fixed: dict[str, tuple[int, int]] | None = None,
    downs: tuple[MachineDown, ...] = (),
) -> tuple[list[Activity], dict[str, list[str]]]:
    """The plan's rows by id (see :func:`plan_rows`) as activities, and each robot's (and
    machine's) queue in plan order. ``fixed``: tasks already running or done (start, end);
    ``downs``: machine breakdowns (transport)."""
    out: tuple[list[Activity], dict[str, list[str]]] = _adapter(problem).activities(problem, plan, factors, fixed, downs)
    return out


def _temporal_edges(problem: TemporalProblem, pos: dict[str, Assignment], acts: dict[str, Activity]) -> None:
    for t in problem.tasks:
        if t.id in acts and t.release:
            acts[t.id].release = max(acts[t.id].release, int(t.release))
    for w in problem.waits:
        if w.first in acts and w.second in acts:
            acts[w.second].after.append((w.first, int(w.wait)))
    for x, y in problem.conflicting_pairs():
        if x in pos and y in pos:
            first, second = (x, y) if (pos[x].start, x) <= (pos[y].start, y) else (y, x)
            acts[second].after.append((first, 0))
    for e in problem.stn_edges:
        # X_target - X_source <= bound  =>  X_source >= X_target - bound: a lower bound on the
        # source event, kept where the plan has the target's task finished before the source's starts
        s, t = e.source.task, e.target.task
        if s is None or t is None or s not in acts or t not in acts or s == t:
            continue
        if pos[t].end > pos[s].start:
            continue
        lag = -e.bound - (acts[s].duration if e.source.point == "end" else 0)
        lag -= acts[t].duration if e.target.point == "start" else 0
        acts[s].after.append((t, int(lag)))


def executed_schedule(problem: Any, plan_rows: dict[str, Any], run: Execution) -> Schedule:
    """The rows of every finished task, with the robots its (last) plan gave it."""
    schedule: Schedule = _adapter(problem).executed_schedule(problem, plan_rows, run)
    return schedule


# ---------------------------------------------------------------------------- re-planning
def residual_temporal(
    problem: TemporalProblem, done: dict[str, tuple[str, int, int]], running: dict[str, tuple[str, int, int]],
    failed: set[str], t: int,
) -> tuple[TemporalProblem, set[str]]:
    """The rest of the work as a temporal problem a solver can take, and its busy tasks.

    ``done`` / ``running``: task -> (robot, start, end; the *expected* end for running
    ones, as a planner would know it). Kept: every task not done or running, released at
    ``t`` or later (later by waits and lower-bound STN edges from kept tasks); each robot
    still busy gets a *busy* task only it can do, released at ``t`` and due when its
    running task is expected to end (so a solver must leave it there), at that task's
    location (so the proximity rule still sees it). Failed robots are gone."""
    known = {**done, **running}
    robots = tuple(r for r in problem.robots if r not in failed)
    rest: list[TemporalTask] = []
    for task in problem.tasks:
        if task.id in known:
            continue
        release = max(t, int(task.release or 0))
        for w in problem.waits:
            if w.second == task.id and w.first in known:
                release = max(release, known[w.first][2] + int(w.wait))
        for e in problem.stn_edges:
            if e.source.task == task.id and e.target.task in known and e.source.point == "start":
                other = known[e.target.task]
                release = max(release, (other[2] if e.target.point == "end" else other[1]) - e.bound)
        durations = {r: d for r, d in task.durations.items() if r not in failed}
        deadline = task.deadline
        if deadline is not None and durations and deadline < release + min(durations.values()):
            deadline = None  # already lost: the re-plan minimises the rest, the validator reports the miss
        rest.append(replace(task, durations=durations, release=release, deadline=deadline))
    busy: set[str] = set()
    for tid, (robot, _s, end) in running.items():
        if robot in failed:
            continue
        bid = f"_busy_{tid}"
        busy.add(bid)
        rest.append(TemporalTask(bid, {robot: max(1, end - t)}, deadline=max(end, t + 1), release=t,
                                 location=problem.task(tid).location))
    ids = {x.id for x in rest}
    waits = tuple(Wait(w.first, w.second, w.wait) for w in problem.waits if w.first in ids and w.second in ids)
    edges = tuple(e for e in problem.stn_edges if e.source.task in ids and e.target.task in ids)
    fails = tuple(f for f in problem.failures if f.robot in robots)  # failures still to come
    return replace(problem, robots=robots, tasks=tuple(rest), waits=waits, stn_edges=edges, failures=fails,
                   name=f"{problem.name}-replan@{t}"), busy


def _relaxations(residual: TemporalProblem, busy: set[str]) -> list[TemporalProblem]:
    """The residual problem with its deadlines dropped, then also its STN edges (both can
    only be missed after a disruption: the re-plan minimises the rest, the validator
    reports what was missed); busy placeholders keep theirs (they pin running tasks)."""
    free = tuple(t if t.id in busy else replace(t, deadline=None) for t in residual.tasks)
    first = replace(residual, tasks=free)
    return [first, replace(first, stn_edges=())] if residual.stn_edges else [first]


def replan(
    problem: Any, plan_rows: dict[str, Any], run: Execution, t: int, method: str, budget: float,
    factors: dict[str, float], seed: int = 0, failed: dict[str, int] | None = None,
    downs: tuple[MachineDown, ...] = (),
) -> tuple[dict[str, Any] | None, str, Any]:
    """(new rows for what is not done or running, why not if None, the solver's result)
    for the state of ``run`` at ``t``. Running tasks keep going; a task lost to a failure
    is re-planned from scratch."""
    out: tuple[dict[str, Any] | None, str, Any] = _adapter(problem).replan(
        problem, plan_rows, run, t, method, budget, factors, seed, failed, downs
    )
    return out
