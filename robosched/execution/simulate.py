"""Runs of a plan under disturbances, with or without re-planning, each run checked.

One run (:func:`simulate_run`): draw the run's duration factors and failures from its
seed; execute the plan (:mod:`.simulator`). Without a re-planning policy the plan's
assignment and order are kept to the end (dispatching). With one, at each robot failure
the run stops at the failure time, the executed state (tasks done, tasks running, which
finish as they are; the failed robot's running task is lost) goes to the policy
(:func:`~.kinds.replan`: cpsat, milp, a heuristic or a learned method, under a time
budget that includes building its model), and the rest runs on the new plan. Should the
policy find nothing, the old plan goes on (and breaks where it needs the failed robot).

What a run records: the executed schedule and, for a run in which every task finished,
the validator's verdict against the *realised* instance (durations as they happened,
failures added); the makespan; deadline misses; each re-plan (time, latency, status);
and, for a run that did not finish, why (the first lost or blocked task and its reason).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from robosched.errors import InputError
from robosched.execution import kinds
from robosched.execution.disturbances import Arrival, Disturbances, MachineDown, RobotDown
from robosched.execution.simulator import Execution, execute
from robosched.problems import Schedule

NO_REPLAN = "none"
MAX_DELAY_REPLANS = 10  # per run: a noisy run re-plans on delays at most this often
MAX_RETRIES = 20  # per run: a re-plan that found nothing is tried again at most this often


@dataclass
class Replan:
    time: int
    cause: str
    method: str
    latency_s: float
    ok: bool
    message: str = ""


@dataclass
class RunRecord:
    run: int
    seed: int
    policy: str
    completed: bool
    makespan: int | None
    schedule: Schedule
    valid: bool | None  # None: not every task finished
    violations: list[str] = field(default_factory=list)
    deadline_misses: int = 0
    broken: str = ""
    failures: tuple[RobotDown, ...] = ()
    replans: list[Replan] = field(default_factory=list)
    arrivals: tuple[Arrival, ...] = ()
    planned_makespan: int = 0
    breakdowns: tuple[MachineDown, ...] = ()
    factors: dict[str, float] = field(default_factory=dict)  # the run's duration factors (for a hindsight instance)
    # (task, robots, start, time lost): what a failure cut short, for the executed Gantt chart
    lost: list[tuple[str, tuple[str, ...], int, int]] = field(default_factory=list)

    def realised(self, problem: Any) -> Any:
        """The instance as this run met it: realised durations, failures and breakdowns
        (arrived tasks included), e.g. for a hindsight solve that knows it all from the start."""
        for a in self.arrivals:
            problem = kinds.with_arrival(problem, a)
        return kinds.realised_problem(problem, self.factors, self.failures, self.breakdowns)

    def row(self) -> dict[str, Any]:
        lat = [r.latency_s for r in self.replans]
        return {
            "run": self.run, "seed": self.seed, "policy": self.policy, "completed": self.completed,
            "makespan": self.makespan, "planned_makespan": self.planned_makespan, "valid": self.valid,
            "deadline_misses": self.deadline_misses, "replans": len(self.replans),
            "replan_latency_s": round(max(lat), 4) if lat else None,
            "failures": " ".join(f"{f.robot}@{f.time}" for f in self.failures),
            "arrivals": " ".join(f"{a.id}({a.like})@{a.time}" for a in self.arrivals),
            "breakdowns": " ".join(f"{b.machine}@{b.time}+{b.repair}" for b in self.breakdowns),
            "broken": self.broken, "violations": "; ".join(self.violations[:3]),
        }


def check_supported(problem: Any, disturbances: Disturbances | None = None) -> None:
    """Refuse what a kind cannot have: breakdowns outside transport, arrivals in transport."""
    if problem.kind not in kinds.SUPPORTED:
        raise InputError("instance", f"execution simulation supports {', '.join(kinds.SUPPORTED)} instances, not {problem.kind}")
    if disturbances is None:
        return
    check_options_for_kind(problem, bool(disturbances.breakdowns), disturbances.random_breakdowns,
                           disturbances.repair, disturbances.random_arrivals)


def check_options_for_kind(
    problem: Any, breakdowns: bool, random_breakdowns: int, repair_time: int | None, random_arrivals: int
) -> None:
    """Refuse, as such, an option the instance's kind has no use for (before any option is
    parsed against the instance: ``--breakdowns M1@3+4`` on a temporal instance is not an
    "unknown machine"). Machine breakdowns and their repair time are transport's; task
    arrivals are temporal's and coalition's."""
    kind = problem.kind
    if kind != "transport":
        for given, option in ((breakdowns, "--breakdowns"), (random_breakdowns, "--random-breakdowns"),
                              (repair_time is not None, "--repair-time")):
            if given:
                raise InputError(option, f"machine breakdowns are for transport instances, not {kind}")
    if kind == "transport" and random_arrivals:
        raise InputError("--random-arrivals", "task arrivals are for temporal and coalition instances, not transport")


def simulate_run(
    problem: Any, plan: Schedule, disturbances: Disturbances, run: int = 0, seed: int = 0,
    policy: str = NO_REPLAN, budget: float = 1.0,
) -> RunRecord:
    """One seeded run of ``plan`` (see the module docstring)."""
    from robosched.validate import makespan, validate

    check_supported(problem, disturbances)
    run_seed = int(np.random.SeedSequence([seed, run]).generate_state(1)[0])
    rng = np.random.default_rng(run_seed)
    ids = kinds.task_ids(problem)
    factors = dict(zip(ids, disturbances.factors(rng, len(ids)), strict=True))
    rows = kinds.plan_rows(problem, plan)
    planned = makespan(problem, plan)
    failures = disturbances.failures_for(rng, kinds.robots_of(problem), planned)
    failures = _with_instance_failures(problem, failures)
    arrivals = disturbances.arrivals_for(rng, ids, planned) if disturbances.random_arrivals else ()
    factors.update(zip([a.id for a in arrivals], disturbances.factors(rng, len(arrivals)), strict=True))
    downs = disturbances.breakdowns_for(rng, kinds.machines_of(problem), planned)
    record = RunRecord(run, run_seed, policy, False, None, Schedule(), None, failures=failures, planned_makespan=planned,
                       arrivals=arrivals, breakdowns=downs, factors=factors)
    fixed: dict[str, tuple[int, int]] = {}
    failed: dict[str, int] = {}
    t = 0
    # the disruptions in time order (a failure before an arrival at the same time)
    pending: list[Any] = sorted([*failures, *downs, *arrivals], key=lambda e: (e.time, isinstance(e, Arrival)))
    if policy == NO_REPLAN:
        pending = list(failures)  # nobody re-plans, so an arrived task is never scheduled
    late = None if disturbances.delay_threshold is None else disturbances.delay_threshold * max(1, planned)
    delay_replans = 0
    retries = 0  # re-plans that found nothing, tried again when the cell next changes
    while True:
        acts, queues = kinds.activities(problem, rows, factors, fixed, downs)
        watch = None
        if policy != NO_REPLAN and late is not None and delay_replans < MAX_DELAY_REPLANS:
            current = {tid: a.end for tid, a in rows.items() if tid not in fixed}

            def watch(tid: str, end: int, current: dict[str, int] = current) -> bool:
                return tid in current and end - current[tid] > late
        failed_last = bool(record.replans) and not record.replans[-1].ok
        if policy != NO_REPLAN and failed_last and retries < MAX_RETRIES:
            retries += 1

            def watch(tid: str, end: int) -> bool:  # the next activity to end: the state has changed
                return True

        if policy != NO_REPLAN and (pending or watch is not None):
            until = pending[0].time if pending else None
            seg = execute(acts, queues, (), start_time=t, until=until, already_failed=failed, watch=watch)
            if seg.stopped_by is not None and failed_last:  # try the failed re-plan again from here
                cause, at = f"retry after task {seg.stopped_by} ended (the last re-plan found nothing)", seg.now
            elif seg.stopped_by is not None:  # a task ended too late: re-plan the rest from here
                cause = f"task {seg.stopped_by} ended {seg.end[seg.stopped_by] - rows[seg.stopped_by].end} late"
                at = seg.now
                delay_replans += 1
            elif pending and isinstance(pending[0], Arrival):
                e = pending.pop(0)
                problem = kinds.with_arrival(problem, e)
                cause, at = f"task {e.id} (like {e.like}) arrived", e.time
            elif pending and isinstance(pending[0], MachineDown):
                b = pending.pop(0)
                _settle(seg, b.time, acts)
                cause, at = f"machine {b.machine} broke down (repair {b.repair})", b.time
            elif pending:
                f = pending.pop(0)
                record.lost += _fail(seg, f, acts)
                failed[f.robot] = f.time
                cause, at = f"robot {f.robot} failed", f.time
            else:  # every task done, none too late
                final = seg
                break
            dur = {a.id: a.duration for a in acts}
            fixed = {tid: (seg.start[tid], seg.end[tid]) for tid in seg.end}
            # running ones end as their realised duration says, or later (a move held at a full station)
            fixed.update({tid: (s, max(s + dur[tid], at)) for tid, s in seg.running.items()})
            # kept rows at their executed times, so that every queue orders them before the new ones
            kept = {tid: replace(rows[tid], start=fixed[tid][0], end=fixed[tid][1]) for tid in fixed}
            t0 = time.perf_counter()
            rest = {tid: r for tid, r in rows.items() if tid not in fixed}  # the current plan's rest
            keep = _predicted_makespan(problem, {**kept, **rest}, fixed, at, failed, downs)
            new, why, _res = kinds.replan(problem, rows, seg, at, policy, max(0.005, budget - (time.perf_counter() - t0)),
                                          factors, seed=seed, failed=failed, downs=downs)
            if new is not None and keep is not None:
                change = _predicted_makespan(problem, {**kept, **new}, fixed, at, failed, downs)
                if change is None or keep <= change:  # the current plan is predicted to finish no later: keep it
                    new, why = rest, ""
                    cause += f"; kept the current plan (predicted {keep} against {change})"
            latency = time.perf_counter() - t0
            record.replans.append(Replan(at, cause, policy, latency, new is not None, why))
            if new is not None:
                for tid in set(new) & set(fixed):  # a running move the re-plan redirected (transport)
                    fixed[tid] = (fixed[tid][0], max(new[tid].end, at))
                rows = {**kept, **new}
            t = at
            continue
        final = execute(acts, queues, pending, start_time=t, already_failed=failed)
        break
    missing = [a for a in arrivals if a.id not in rows]
    for a in missing:  # arrived, never planned (no policy, or every re-plan failed): not done
        problem = kinds.with_arrival(problem, a)
    ids = kinds.task_ids(problem)
    record.schedule = kinds.executed_schedule(problem, rows, final)
    record.lost += _lost_at_end(final, acts)
    record.completed = final.complete and all(i in final.end for i in ids)
    if final.end:
        record.makespan = _makespan(problem, rows, final)
    if record.completed:
        real = kinds.realised_problem(problem, factors, failures, downs)
        bad = [str(v) for v in validate(real, record.schedule)]  # failures, breakdowns, releases included
        lost = kinds.lost_deadlines(problem, factors)
        record.violations = lost + bad
        record.valid = not record.violations
        record.deadline_misses = len(lost) + sum(v.startswith("[deadline]") for v in bad)
        if record.violations:
            record.broken = f"{len(record.violations)} violation(s), first: {record.violations[0]}"
    elif missing:
        a = missing[0]
        record.broken = f"task {a.id} arrived at {a.time} and was never planned" + (
            " (no re-planning policy)" if policy == NO_REPLAN else "")
    else:
        record.broken = _why(final)
    failed_replans = [r for r in record.replans if not r.ok]
    if failed_replans and not record.completed:
        r = failed_replans[0]
        record.broken = f"re-plan at {r.time} found nothing ({r.message}); the old plan went on" + (
            f": {record.broken}" if record.broken else "")
    return record


def _with_instance_failures(problem: Any, failures: tuple[RobotDown, ...]) -> tuple[RobotDown, ...]:
    """The instance's own failures (coalition instances may announce them) happen too;
    per robot the earliest failure counts."""
    first: dict[str, RobotDown] = {}
    for f in [*(RobotDown(x.robot, x.time) for x in getattr(problem, "failures", ())), *failures]:
        if f.robot not in first or f.time < first[f.robot].time:
            first[f.robot] = f
    return tuple(sorted(first.values(), key=lambda f: (f.time, f.robot)))


def _predicted_makespan(problem: Any, rows: dict[str, Any], fixed: dict[str, tuple[int, int]], t: int,
                        failed: dict[str, int], downs: tuple[MachineDown, ...]) -> int | None:
    """The makespan ``rows`` would reach from ``t`` with planned durations (what a planner
    knows) and the breakdowns begun so far, or None if they would not finish every task.

    Why: every re-planning policy weighs its new plan against the current one, which a
    disruption may have delayed but not broken (a breakdown, a delay): a dispatching rule
    that re-plans a cell from scratch can be worse than the plan it replaces (see
    docs/studies/execution-robustness.md)."""
    acts, queues = kinds.activities(problem, rows, {}, fixed, tuple(b for b in downs if b.time <= t))
    run = execute(acts, queues, (), start_time=t, already_failed=failed)
    if not run.complete or any(i not in run.end for i in kinds.task_ids(problem)):
        return None
    return _makespan(problem, rows, run)


def _makespan(problem: Any, rows: dict[str, Any], run: Execution) -> int:
    """The makespan of what ``run`` executed: the latest end or, for transport, the
    validator's (a move to a tray after the last operation does not count)."""
    if problem.kind == "transport":
        from robosched.validate import makespan

        return int(makespan(problem, kinds.executed_schedule(problem, rows, run)))
    return max(run.end.values())


def _settle(seg: Execution, t: int, acts: list[Any]) -> None:
    """What finished exactly at the stop ``t`` is done, not running (one that holds on, a
    move waiting at a full station, is still running)."""
    dur = {a.id: a.duration for a in acts}
    holds = {a.id for a in acts if a.end_after}
    for tid, s in list(seg.running.items()):
        if s + dur[tid] == t and tid not in holds:
            seg.running.pop(tid)
            seg.end[tid] = s + dur[tid]


def _fail(seg: Execution, f: RobotDown, acts: list[Any]) -> list[tuple[str, tuple[str, ...], int, int]]:
    """Apply failure ``f`` to the segment's end state: the robot's running task is lost
    (a transport move in hand is finished: the problem module's rule). Returns the lost
    attempts (task, robots, start, failure time)."""
    robots = {a.id: a.robots for a in acts}
    keeps = {a.id for a in acts if not a.interruptible}
    _settle(seg, f.time, acts)
    out = []
    for tid in [tid for tid in seg.running if f.robot in robots[tid] and tid not in keeps]:
        start = seg.running.pop(tid)
        seg.start.pop(tid, None)
        seg.lost[tid] = f"robot {f.robot} failed at {f.time} while running it"
        out.append((tid, tuple(robots[tid]), start, f.time))
    seg.failed[f.robot] = f.time
    return out


def _lost_at_end(run: Execution, acts: list[Any]) -> list[tuple[str, tuple[str, ...], int, int]]:
    """The attempts a failure cut short in the last segment: started, lost, never ended
    (task, robots, start, the failure time of one of its robots)."""
    robots = {a.id: tuple(a.robots) for a in acts}
    out = []
    for tid in run.lost:
        if tid in run.start and tid not in run.end and tid in robots:
            times = [run.failed[r] for r in robots[tid] if run.failed.get(r, -1) >= run.start[tid]]
            if times:
                out.append((tid, robots[tid], run.start[tid], min(times)))
    return out


def _why(run: Execution) -> str:
    """The first lost or blocked task and why; one a failure stopped comes first (the cause
    of the others, which wait on it)."""
    items = [(tid, what, why) for what, rows in (("lost", run.lost), ("blocked", run.blocked)) for tid, why in rows.items()]
    if not items:
        return "not every task finished"
    tid, what, why = min(items, key=lambda x: ("failed" not in x[2], x[1] != "lost", x[0]))
    more = sum(1 for x in items if x[1] == what) - 1
    return f"task {tid} {what}: {why}" + (f" (and {more} more {what})" if more else "")


def simulate(
    problem: Any, plan: Schedule, disturbances: Disturbances, runs: int = 30, seed: int = 0,
    policies: Sequence[str] = (NO_REPLAN,), budget: float = 1.0, progress: Any = None,
    into: list[RunRecord] | None = None,
) -> list[RunRecord]:
    """``runs`` runs per re-planning policy, on the same seeds (so policies meet the same
    noise and failures); ``progress(done, total)`` is called after each run. ``into``
    (where given) receives each record as its run finishes, so a caller interrupted
    midway (Ctrl-C) still has the finished runs.

    Parameters
    ----------
    problem
        The planned instance (temporal, coalition or transport).
    plan
        The schedule to execute, valid for ``problem``.
    disturbances
        What goes wrong: duration noise, robot failures, breakdowns, arrivals.
    runs
        Runs per policy, each with its own seed drawn from ``seed``.
    seed
        The base seed; run ``i`` meets the same disturbances under every policy.
    policies
        Re-planning policies: ``"none"`` (keep the plan) or a method name of the kind.
    budget
        Seconds each re-plan may take.
    progress
        ``progress(done, total)``, called after each run.
    into
        A list that receives each record as its run finishes.

    Returns
    -------
    list of RunRecord
        One record per run and policy: completion, makespan, the executed schedule,
        the validator's verdict against the realised instance, and the re-plans.

    Raises
    ------
    robosched.errors.InputError
        ``runs`` below 1, or disturbances the kind cannot have.
    """
    check_supported(problem, disturbances)
    if runs < 1:
        raise InputError("--runs", f"must be >= 1, got {runs}")
    _warm_up(policies)
    out: list[RunRecord] = [] if into is None else into
    total = runs * len(policies)
    for p in policies:
        for i in range(runs):
            out.append(simulate_run(problem, plan, disturbances, i, seed, p, budget))
            if progress is not None:
                progress(len(out), total)
    return out


def _warm_up(policies: Sequence[str]) -> None:
    """Load a learned policy's network before the first run, so that no re-plan's latency
    includes importing torch and reading the checkpoint (seconds otherwise; see
    docs/studies/execution-robustness.md)."""
    if any(p.startswith("dbgm") for p in policies):
        from robosched.learning.coalition.policy import load_model

        load_model()
    if any(p.startswith("gnn") for p in policies):
        from robosched.learning.temporal.policy import load_model as load_gnn

        load_gnn()
    if any(p.startswith("dqn") for p in policies):
        from robosched.learning.transport.network import load_model as load_dqn

        load_dqn(None)
    if any(p.startswith("hopnet") for p in policies):
        from robosched.learning.transport.hop_network import load_model as load_hop

        load_hop(None)
    if any("cpsat" in p for p in policies):  # CP-SAT's first model (measured: 0.3 s of imports on the IFAC cell)
        from ortools.sat.python import cp_model

        from robosched.formulations.cpsat import coalition, temporal, transport  # noqa: F401

        model = cp_model.CpModel()
        x = model.new_int_var(0, 1, "x")
        model.minimize(x)
        cp_model.CpSolver().solve(model)


def summary(records: list[RunRecord]) -> list[dict[str, Any]]:
    """Per policy: share completed and valid, makespan distribution, deadline misses, re-plans."""
    out = []
    for p in dict.fromkeys(r.policy for r in records):
        rs = [r for r in records if r.policy == p]
        ms = [r.makespan for r in rs if r.completed and r.makespan is not None]
        lat = [x.latency_s for r in rs for x in r.replans]
        out.append({
            "policy": p, "runs": len(rs),
            "completed": round(sum(r.completed for r in rs) / len(rs), 4),
            "valid": round(sum(bool(r.valid) for r in rs) / len(rs), 4),
            "makespan_mean": round(float(np.mean(ms)), 2) if ms else None,
            "makespan_p50": float(np.percentile(ms, 50)) if ms else None,
            "makespan_p90": float(np.percentile(ms, 90)) if ms else None,
            "makespan_max": max(ms) if ms else None,
            "planned_makespan": rs[0].planned_makespan,
            "vs_plan_mean": round(float(np.mean([r.makespan / max(1, r.planned_makespan) for r in rs
                                                 if r.completed and r.makespan is not None])), 4) if ms else None,
            "deadline_misses_mean": round(float(np.mean([r.deadline_misses for r in rs])), 3),
            "replans_mean": round(float(np.mean([len(r.replans) for r in rs])), 3),
            "replan_latency_mean_s": round(float(np.mean(lat)), 4) if lat else None,
            "replan_latency_max_s": round(max(lat), 4) if lat else None,
        })
    return out
