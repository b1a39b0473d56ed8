"""Method ``cpsat-lns`` of the transport kind: the best rule schedule, then CP-SAT re-optimises
a few jobs at a time with every other job fixed.

Why a decomposition: on the large cells (``cell-20j``, ``cell-50j``) the full model, from the
serial plan or even hinted with a rule schedule, does not come near the rules in 60 s (see
docs/studies/transport-cells.md), while a rule schedule comes in well under a second.

The start is the best of fifo and the priority rules, with buffers and without
(:func:`rule_schedules`), or the caller's valid warm start where better. The full model is
built once, offering exactly the start's buffer visits
(:func:`~robosched.formulations.cpsat.transport.model.schedule_visits`: a free job keeps or
drops its visit). Each round draws ``k`` *free* jobs (:data:`KINDS`: the jobs busy around a
random time, the jobs that end last, or jobs in a row on one machine) and fixes every other
job's operation starts, machines, move times, buffer legs and carriers to the incumbent's
values through the variables' domains (restored after the round); the robot routes stay
free, so the free jobs' moves go between the fixed ones. The objective is the makespan (at
most the incumbent's) weighted over the sum of the free operations' starts, so a round that
cannot lower the makespan still moves jobs earlier; the incumbent is the complete hint, so
CP-SAT (one worker, seeded, no presolve: the model is mostly fixed) starts from it. A result
is validated (:func:`robosched.validate.validate`) and kept when its key, (makespan, sum of
operation starts), is lower; after each kept round a :data:`COMPACT` round frees every
job's times with its machines, robots and the routes fixed, so that the jobs after a gain
follow it. ``k`` grows after a sub-model CP-SAT closes quickly and shrinks after one it
cannot close.

Where the full model would take most of the time to build (:func:`model_seconds`,
:data:`BUILD_SHARE`: cell-50j at 60 s, about 1.4 million variables and 26 s), the search is
skipped and the start comes back (``metrics["lns_stopped"]``).

The bound is the ``cpsat`` method's instance bound (robot-free relaxation and robot
workload, :func:`~robosched.formulations.cpsat.transport.bounds.instance_lower_bound`),
with :func:`~robosched.heuristics.transport_dispatch.lower_bound`; the result is
``optimal`` only where the schedule meets it.
"""

from __future__ import annotations

import math
import random
import time
from dataclasses import dataclass, field
from typing import Any

from ortools.sat.python import cp_model

from robosched import progress
from robosched.analysis.transport import job_moves, serial_schedule
from robosched.formulations.cpsat.transport.bounds import instance_lower_bound, relaxation_helps
from robosched.formulations.cpsat.transport.model import build, schedule_visits
from robosched.formulations.cpsat.transport.solution import extract, schedule_values
from robosched.formulations.cpsat.transport.solving import default_parameters
from robosched.formulations.cpsat.transport.variables import TransportCpModel
from robosched.formulations.deadline import BuildTimeout
from robosched.heuristics.fifo import first_in
from robosched.heuristics.transport_dispatch import Dispatcher, lower_bound
from robosched.heuristics.transport_priority import RULES
from robosched.problems.schedule import Schedule
from robosched.problems.transport import TransportProblem
from robosched.result import Result, Status, TracePoint
from robosched.settings import SolveSettings
from robosched.validate import objective_value, validate

METHOD = "cpsat-lns"
#: neighbourhood kinds: jobs busy around a random time, the jobs that end last, jobs in a
#: row on one machine
KINDS = ("window", "tail", "machine")
#: the round after each accepted one: every job free, its machines, robots and buffer legs
#: and the robots' routes fixed (the times move: jobs after a gain follow it)
COMPACT = "compact"
#: free jobs per neighbourhood at first, and their limits
DEFAULT_SIZE = 4
MIN_SIZE = 2
MAX_SIZE = 30
#: CP-SAT's seconds per sub-model at first; doubled (up to the most) after one in which
#: CP-SAT found no schedule at all, not even the hint (the model too large to load in time)
SUB_LIMIT_S = 2.0
MAX_SUB_S = 8.0
#: the full model's build: seconds per robot-route arc (cell-20j with the start's visits,
#: 125,000 variables: 2.2 s; cell-50j, 1.4 million: 26 s), and the most of the search's time
#: it may take (cell-50j at 60 s: the build would leave no time for a round that loads)
BUILD_S_PER_ARC = 2e-5
BUILD_SHARE = 0.4
#: the most of the limit the rule schedules may take, and the bound's relaxation
START_SHARE = 0.2
BOUND_SHARE = 0.1
#: no round is started with less time than this left; the search ends this long before the limit
MIN_ROUND_S = 0.2
MARGIN_S = 0.1


@dataclass
class LnsOutcome:
    """The best schedule, its key ((makespan, sum of operation starts)), the trace of lower
    makespans ((seconds on the caller's clock, makespan)) and the counters."""

    schedule: Schedule
    key: tuple[int, int]
    trace: list[tuple[float, int]] = field(default_factory=list)
    rounds: int = 0
    accepted: int = 0
    improved: int = 0
    rejected: int = 0  # merged schedules the validator refused
    closed: int = 0  # sub-models CP-SAT solved to optimality
    build_s: float = 0.0  # the full model's build
    fix_s: float = 0.0  # fixing domains and hints, every round
    solve_s: float = 0.0
    by_kind: dict[str, list[int]] = field(default_factory=dict)  # kind -> [rounds, accepted, improved]
    size: int = DEFAULT_SIZE
    stopped: str = "time"


def model_seconds(problem: TransportProblem, visits: frozenset[tuple[int, int, str]]) -> float:
    """About how long :func:`build` takes: its robot routes, one arc per robot and ordered
    pair of robot moves (each visit: two moves), at :data:`BUILD_S_PER_ARC`."""
    slots = sum(len(moves) for moves in job_moves(problem)) + 2 * len(visits)
    return BUILD_S_PER_ARC * len(problem.robots) * slots * slots


def schedule_key(problem: TransportProblem, schedule: Schedule) -> tuple[int, int]:
    """(makespan, sum of operation starts): lower is better."""
    return int(objective_value(problem, schedule)), sum(r.start for r in schedule.operations)


def rule_schedules(problem: TransportProblem, deadline: float) -> list[tuple[str, Schedule]]:
    """The dispatcher's active schedules of fifo and every priority rule, with buffers and
    without (``rule`` or ``rule/no-buffers``), as many as ``deadline`` allows."""
    out = []
    for buffers in (True, False):
        for name, rule in (("fifo", first_in), *RULES.items()):
            if time.perf_counter() >= deadline:
                return out
            got = Dispatcher(problem, buffers=buffers).run(rule, "active", deadline=deadline)
            if got.schedule is not None and not validate(problem, got.schedule):
                out.append((name if buffers else f"{name}/no-buffers", got.schedule))
    return out


def _lives(problem: TransportProblem, schedule: Schedule) -> dict[str, tuple[int, int]]:
    """Per job id: (first pick-up or start, last drop-off or end)."""
    life: dict[str, list[int]] = {j.id: [math.inf, -math.inf] for j in problem.jobs}  # type: ignore[misc]
    for r in schedule.operations:
        lo_hi = life[r.job]
        lo_hi[0], lo_hi[1] = min(lo_hi[0], r.start), max(lo_hi[1], r.end)
    for mv in schedule.moves:
        lo_hi = life[mv.job]
        lo_hi[0], lo_hi[1] = min(lo_hi[0], mv.start), max(lo_hi[1], mv.end)
    return {j: (int(a), int(b)) for j, (a, b) in life.items()}


def _job_variables(cm: TransportCpModel) -> dict[int, list[int]]:
    """Per job index, the variables a fixed job fixes: operation starts and machines,
    move times, the robot moves' times, presence and carriers."""
    groups: dict[int, list[int]] = {j: [] for j in range(len(cm.problem.jobs))}
    for (j, _), v in cm.start.items():
        groups[j].append(v.index)
    for (j, _), lits in cm.assign.items():
        groups[j].extend(v.index for v in lits.values())
    for moves in (cm.pickup, cm.dropoff):
        for (j, _), v in moves.items():
            groups[j].append(v.index)
    for slot_vars in (cm.slot_pickup, cm.slot_dropoff, cm.present):
        for key, v in slot_vars.items():
            groups[key[0]].append(v.index)
    for key, lits in cm.carrier.items():
        groups[key[0]].extend(v.index for v in lits.values())
    return groups


class _Search:
    def __init__(self, cm: TransportCpModel, schedule: Schedule, seed: int, bound: int | None,
                 clock: float, size: int, sub_limit: float) -> None:
        problem = cm.problem
        self.p = problem
        self.cm = cm
        self.proto = cm.model.proto
        self.orig: dict[int, list[int]] = {}
        self.groups = _job_variables(cm)
        self.literals = [v.index for lits in (*cm.assign.values(), *cm.carrier.values()) for v in lits.values()]
        self.literals += [v.index for v in cm.present.values()]
        self.hint_vars = sorted(schedule_values(cm, schedule))
        self.rng = random.Random(seed)
        self.bound = bound
        self.clock = clock
        self.sub_limit = sub_limit
        self.deterministic = False
        self.overhead = 0.0
        self.weights = dict.fromkeys((*KINDS, COMPACT), 1.0)  # the compact round is not drawn
        self.out = LnsOutcome(schedule, schedule_key(problem, schedule), size=size)
        self.out.trace.append((time.perf_counter() - clock, self.out.key[0]))
        self.params = default_parameters(problem, 1)

    # ------------------------------------------------------------ neighbourhoods
    def propose(self, kind: str, k: int) -> set[str]:
        inc = self.out.schedule
        lives = _lives(self.p, inc)
        ids = [j.id for j in self.p.jobs]
        if kind == COMPACT:
            return set(ids)
        k = min(k, len(ids))
        if kind == "tail":
            ranked = sorted(ids, key=lambda j: (-lives[j][1], j))
            pool = ranked[: 2 * k]
            first = ranked[0]
            rest = [j for j in pool if j != first]
            return {first, *self.rng.sample(rest, min(k - 1, len(rest)))}
        if kind == "machine":
            machines = sorted({r.machine for r in inc.operations})
            m = self.rng.choice(machines)
            runs = sorted((r for r in inc.operations if r.machine == m), key=lambda r: (r.start, r.job))
            i = self.rng.randrange(len(runs))
            free: set[str] = set()
            for r in runs[i:] + runs[:i][::-1]:
                free.add(r.job)
                if len(free) >= k:
                    break
            return free
        t = self.rng.uniform(0, self.out.key[0])

        def dist(j: str) -> float:
            a, b = lives[j]
            return 0.0 if a <= t <= b else min(abs(a - t), abs(b - t))

        near = sorted(ids, key=lambda j: (dist(j), self.rng.random()))
        return set(near[:k])

    # ------------------------------------------------------------ one round
    def round(self, kind: str, free: set[str], deadline: float) -> None:
        """One round on ``free``; :attr:`overhead` learns the most a round spent outside CP-SAT."""
        t0, solve_s = time.perf_counter(), self.out.solve_s
        self._round(kind, free, deadline)
        self.overhead = max(self.overhead, time.perf_counter() - t0 - (self.out.solve_s - solve_s))

    def _round(self, kind: str, free: set[str], deadline: float) -> None:
        out, p, inc, cm = self.out, self.p, self.out.schedule, self.cm
        out.rounds += 1
        stats = out.by_kind.setdefault(kind, [0, 0, 0])
        stats[0] += 1
        t_fix = time.perf_counter()
        try:
            vals = schedule_values(cm, inc)
        except (KeyError, ValueError):  # cannot happen for schedules the model made; skip
            return
        free_idx = {i for i, j in enumerate(p.jobs) if j.id in free}
        touched = self._fix(vals, free_idx, out.key[0], compact=kind == COMPACT)
        out.fix_s += time.perf_counter() - t_fix
        try:
            # what is left, less what the last rounds spent after CP-SAT (extract, validate)
            limit = min(self.sub_limit, deadline - time.perf_counter() - self.overhead)
            if limit <= 0.05:
                return
            solver = cp_model.CpSolver()
            prm = solver.parameters
            prm.num_workers = 1
            prm.max_time_in_seconds = limit
            if self.deterministic:
                prm.max_time_in_seconds = max(limit, deadline - time.perf_counter())
                prm.max_deterministic_time = self.sub_limit
            prm.random_seed = self.rng.randrange(2**31 - 1)
            # the model is mostly fixed: CP-SAT's presolve costs more than half of a small
            # sub-model's time (cell-20j, 3 free jobs: 0.9 of 1.4 s) and the search is the same
            prm.cp_model_presolve = False
            for name, value in self.params.items():
                if isinstance(value, list):
                    getattr(prm, name).extend(value)
                else:
                    setattr(prm, name, value)
            t_solve = time.perf_counter()
            status = solver.solve(cm.model)
            spent = time.perf_counter() - t_solve
            out.solve_s += spent
            got = extract(cm, solver) if status in (cp_model.OPTIMAL, cp_model.FEASIBLE) else None
        finally:
            self._restore(touched)
        optimal = status == cp_model.OPTIMAL
        out.closed += optimal
        quick = solver.deterministic_time < 0.5 * self.sub_limit if self.deterministic else spent < 0.5 * limit
        if kind == COMPACT:  # every job free: its size does not adapt
            pass
        elif optimal and quick:
            out.size = min(MAX_SIZE, out.size + 1)
        elif not optimal:
            out.size = max(MIN_SIZE, out.size - 1)
        if got is None:
            if status == cp_model.UNKNOWN and not self.deterministic:  # not even the hint loaded: more time
                self.sub_limit = min(MAX_SUB_S, 2 * self.sub_limit)
            return
        cand = Schedule(operations=got.operations, moves=got.moves, metadata={"method": METHOD})
        key = schedule_key(p, cand)
        if key >= out.key:
            return
        if validate(p, cand):
            out.rejected += 1
            return
        improved = key[0] < out.key[0]
        out.schedule, out.key = cand, key
        out.accepted += 1
        stats[1] += 1
        self.weights[kind] += 0.2
        if improved:
            out.improved += 1
            stats[2] += 1
            self.weights[kind] += 1.0
            elapsed = time.perf_counter() - self.clock
            out.trace.append((elapsed, key[0]))
            progress.emit(progress.Progress(elapsed, float(key[0]), None if self.bound is None else float(self.bound),
                                            METHOD))

    def _set(self, i: int, lo: int, hi: int, touched: list[int]) -> None:
        if i not in self.orig:
            self.orig[i] = list(self.proto.variables[i].domain)
        dom = self.proto.variables[i].domain
        dom.clear()
        dom.extend([lo, hi])
        touched.append(i)

    def _restore(self, touched: list[int]) -> None:
        for i in touched:
            dom = self.proto.variables[i].domain
            dom.clear()
            dom.extend(self.orig[i])

    def _fix(self, vals: dict[int, int], free: set[int], makespan: int, compact: bool = False) -> list[int]:
        """Fix every job but ``free`` (job indices) to ``vals``: operation starts, machines,
        move times, carriers (the robot routes stay free); with ``compact``, instead, every
        job's machines, carriers and buffer legs and every robot's route, the times free.
        The makespan at most ``makespan``; the objective and the complete hint. Returns the
        variables whose domains changed (for :meth:`_restore`)."""
        cm, m = self.cm, self.cm.model
        touched: list[int] = []
        if compact:
            for i in self.literals:
                self._set(i, vals[i], vals[i], touched)
            for arcs in cm.arcs.values():
                for lit in arcs.values():
                    if vals[lit.index]:
                        self._set(lit.index, 1, 1, touched)
        for j, idx in self.groups.items():
            if j not in free:
                for i in idx:
                    self._set(i, vals[i], vals[i], touched)
        assert cm.makespan is not None
        self._set(cm.makespan.index, int(self.orig.get(cm.makespan.index, [0])[0]), makespan, touched)
        free_ops = [key for key in cm.start if key[0] in free]
        m.minimize((len(free_ops) + 1) * cm.makespan + sum(cm.start[key] for key in free_ops))
        m.clear_hints()
        self.proto.solution_hint.vars.extend(self.hint_vars)
        self.proto.solution_hint.values.extend([int(vals[i]) for i in self.hint_vars])
        return touched

    def pick_kind(self) -> str:
        total = sum(self.weights.values())
        x = self.rng.uniform(0, total)
        for kind in KINDS:
            x -= self.weights[kind]
            if x <= 0:
                return kind
        return KINDS[-1]


def improve(
    problem: TransportProblem,
    schedule: Schedule,
    *,
    time_limit: float,
    seed: int = 0,
    bound: int | None = None,
    size: int = DEFAULT_SIZE,
    sub_time_limit: float = SUB_LIMIT_S,
    started: float | None = None,
    rounds: int | None = None,
    deterministic: bool = False,
) -> LnsOutcome:
    """Improve ``schedule`` (valid for ``problem``) for ``time_limit`` seconds (the model's
    build included); see the module docstring. ``bound``: stop there; ``started``: the
    clock the trace counts from; ``rounds``: stop after that many (the same rounds, with
    ``deterministic=True``, give the same schedule for a seed: each sub-model then stops at
    ``sub_time_limit`` of CP-SAT's deterministic time, not seconds). Where the model would
    take too long to build (:func:`model_seconds`), does not build in time or cannot hold
    ``schedule``, the outcome is ``schedule`` itself (``stopped`` says why)."""
    t0 = time.perf_counter()
    clock = t0 if started is None else started
    deadline = t0 + float(time_limit)
    out = LnsOutcome(schedule, schedule_key(problem, schedule), [(t0 - clock, schedule_key(problem, schedule)[0])])
    if not problem.jobs:
        out.stopped = "no jobs"
        return out
    if bound is not None and out.key[0] <= bound:
        out.stopped = "bound"
        return out
    visits = schedule_visits(problem, schedule)
    if model_seconds(problem, visits) > BUILD_SHARE * time_limit:
        out.stopped = "model too large"  # the build alone would take most of the limit
        return out
    try:
        cm = build(problem, buffers=bool(visits), visits=visits or None, deadline=deadline)
        search = _Search(cm, schedule, seed, bound, clock, max(MIN_SIZE, size), sub_time_limit)
        search.deterministic = deterministic
    except BuildTimeout:
        out.stopped = "build"
        out.build_s = time.perf_counter() - t0
        return out
    except (KeyError, ValueError):
        out.stopped = "hint"
        return out
    out = search.out
    out.build_s = time.perf_counter() - t0
    while True:
        if bound is not None and out.key[0] <= bound:
            out.stopped = "bound"
            break
        if progress.stop_requested():
            out.stopped = "stop"
            break
        left = deadline - time.perf_counter()
        if left < MIN_ROUND_S + search.overhead or (rounds is not None and out.rounds >= rounds):
            break
        kind = search.pick_kind()
        accepted = out.accepted
        search.round(kind, search.propose(kind, out.size), deadline)
        if out.accepted > accepted and deadline - time.perf_counter() >= MIN_ROUND_S + search.overhead:
            search.round(COMPACT, search.propose(COMPACT, out.size), deadline)
    return out


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TransportProblem,
    settings: SolveSettings,
    *,
    neighbourhood_size: int = DEFAULT_SIZE,
    sub_time_limit: float = SUB_LIMIT_S,
    start_share: float = START_SHARE,
) -> Result:
    """The ``cpsat-lns`` method: the best of the rules' schedules (or a valid ``warm_start``,
    where better), then :func:`improve` for the rest of the limit (one thread, seeded).

    ``neighbourhood_size``: free jobs per round at first (it adapts); ``sub_time_limit``:
    CP-SAT's seconds per sub-model; ``start_share``: the most of the limit the rules take.
    The trace holds the start's point, then one per lower makespan; ``metrics`` say which
    start won, what the rounds did and why the search stopped (``lns_stopped``)."""
    t0 = settings.started
    limit = float(settings.time_limit)
    starts = rule_schedules(problem, t0 + start_share * limit)
    if settings.warm_start is not None and not validate(problem, settings.warm_start):
        starts.append(("warm_start", settings.warm_start))
    if not starts:
        starts.append(("serial", serial_schedule(problem)))
    name, start = min(starts, key=lambda ns: schedule_key(problem, ns[1]))
    start_s = time.perf_counter() - t0
    lb = lower_bound(problem)
    if relaxation_helps(problem) and settings.left() > 0.2:
        lb = max(lb, instance_lower_bound(problem, time_limit=min(2.0, BOUND_SHARE * limit, settings.left() / 2),
                                          threads=1, seed=settings.seed))
    out = improve(problem, start, time_limit=max(0.0, settings.left() - MARGIN_S), seed=settings.seed, bound=lb,
                  size=neighbourhood_size, sub_time_limit=sub_time_limit, started=t0)
    start_obj = out.trace[0][1] if out.trace else schedule_key(problem, start)[0]
    trace = [TracePoint(start_s, float(schedule_key(problem, start)[0]), float(lb), f"start:{name}")]
    trace += [TracePoint(s, float(v), float(lb), "lns") for s, v in out.trace[1:]]
    optimal = out.key[0] <= lb
    metrics: dict[str, Any] = {
        "start": name, "start_s": round(start_s, 3), "start_makespan": start_obj, "starts": len(starts),
        "lns_rounds": out.rounds, "lns_accepted": out.accepted, "lns_improved": out.improved,
        "lns_rejected": out.rejected, "lns_closed": out.closed, "lns_build_s": round(out.build_s, 3),
        "lns_fix_s": round(out.fix_s, 3), "lns_solve_s": round(out.solve_s, 3), "lns_by_kind": out.by_kind, "lns_size": out.size,
        "lns_stopped": out.stopped,
    }
    schedule = Schedule(operations=out.schedule.operations, moves=out.schedule.moves, metadata={"method": METHOD})
    return Result(
        method=METHOD, status=Status.OPTIMAL if optimal else Status.FEASIBLE, kind="transport",
        instance=problem.name, objective=float(out.key[0]), bound=float(lb), runtime_s=time.perf_counter() - t0,
        schedule=schedule, solver_status="BOUND" if optimal else "TIME_LIMIT", trace=tuple(trace), metrics=metrics,
        source={"warm_start": "warm_start", "serial": "fallback"}.get(name, "solver") if not out.accepted else "solver",
    )


__all__ = ["DEFAULT_SIZE", "KINDS", "METHOD", "SUB_LIMIT_S", "LnsOutcome", "improve", "rule_schedules", "solve"]
