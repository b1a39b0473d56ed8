"""The CP-SAT sub-model of one neighbourhood: its tasks free, every other task fixed.

Why a plain-data :class:`SubProblem` between the incumbent and CP-SAT: the driver cuts it
from the incumbent in milliseconds, and it is small to send, so a neighbourhood can be
solved in another process or on another machine (:func:`solve_job` is the job the
executor runs) while the driver picks the next one. The whole model is never built.

What the fixed tasks become. A free task keeps the constraints of the full model
(:mod:`robosched.formulations.cpsat.temporal_model`): a master interval, one optional
interval per robot it may use, exactly one present. The tasks outside are constants:

* on a robot the free tasks may use, each fixed task whose interval meets the free tasks'
  time span is a fixed interval in that robot's ``NoOverlap``;
* the fixed tasks the proximity rule forbids a free task to overlap are fixed intervals
  (their union: they may overlap each other) in that free task's ``NoOverlap``;
* a wait with a fixed task is a bound on the free task's start (fixed predecessor) or end
  (fixed successor); a general STN edge with one fixed side is a linear bound;
* nothing may end after the incumbent's makespan (``cap``), and the makespan is at least
  the last end of the fixed tasks (``floor``).

A task that may take no time is never free (an instant inside another task's interval is
a clash the ``NoOverlap`` would miss); as a fixed task it is an instant that a free task
must not straddle, one literal per pair.

The objective is ``W * makespan + sum(free ends)`` with ``W`` above any sum of the free
ends: the makespan first, and where it cannot move (``floor == cap``), earlier ends,
which make the room a later neighbourhood needs. The incumbent is the hint, so CP-SAT
starts from a solution.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ortools.sat.python import cp_model

from robosched.analysis.temporal import greedy_cliques
from robosched.formulations.cpsat.run import set_parameters
from robosched.formulations.cpsat.temporal_lns.neighbourhoods import Neighbourhood
from robosched.formulations.cpsat.temporal_lns.view import ScheduleView
from robosched.problems.schedule import Assignment

Span = tuple[int, int]
#: how far (in mean task durations) a free task may move beyond the span the free tasks hold now
REACH_DURATIONS = 2.0
#: an STN edge over free tasks: (target task or None, "start"/"finish", source task or None, point, bound);
#: a fixed task's event is folded into the bound, the origin is None
Edge = tuple[str | None, str, str | None, str, int]


@dataclass(frozen=True)
class FreeTask:
    """A free task: the robots it may use with their durations, its time window, its hint."""

    id: str
    options: tuple[tuple[str, int, int | None], ...]  # (robot, duration, that robot's failure time)
    lo: int  # earliest start (release, fixed wait-predecessors)
    hi: int  # latest end (deadline, cap, fixed wait-successors)
    hint: tuple[str, int]  # (robot, start) in the incumbent


@dataclass(frozen=True)
class SubProblem:
    """One neighbourhood's CP-SAT sub-problem, as data (see the module docstring)."""

    free: tuple[FreeTask, ...]
    busy: Mapping[str, tuple[Span, ...]]  # robot -> fixed intervals of positive length
    instants: Mapping[str, tuple[int, ...]]  # robot -> fixed zero-length tasks' times
    near_busy: Mapping[str, tuple[Span, ...]]  # free task -> fixed intervals it may not overlap
    near_instants: Mapping[str, tuple[int, ...]]  # free task -> fixed instants it may not straddle
    cliques: tuple[tuple[str, ...], ...]  # free tasks that pairwise may not overlap
    waits: tuple[tuple[str, str, int], ...]  # (first, second, wait) among free tasks
    edges: tuple[Edge, ...]
    rest: Mapping[str, int]  # free task -> the longest chain of fixed tasks its end holds up
    floor: int
    cap: int
    span: Span  # the free tasks' time span: [min lo, max hi]

    @property
    def robots(self) -> frozenset[str]:
        return frozenset(r for f in self.free for r, _, _ in f.options)


@dataclass(frozen=True)
class SubJob:
    """What a worker needs: the sub-problem, CP-SAT's seconds and seed."""

    sub: SubProblem
    time_limit: float
    seed: int = 0


@dataclass(frozen=True)
class SubSolution:
    """CP-SAT's answer: the free tasks' (robot, start, end), or nothing."""

    rows: Mapping[str, tuple[str, int, int]] = field(default_factory=dict)
    optimal: bool = False  # CP-SAT closed the sub-problem
    seconds: float = 0.0
    status: str = ""


def extract(view: ScheduleView, nb: Neighbourhood) -> SubProblem:
    """The sub-problem of ``nb`` on the incumbent ``view``."""
    problem, index, rows = view.problem, view.index, view.rows
    free_ids = [t for t in view.by_start if t in nb.tasks and t not in index.zero]
    free = set(free_ids)
    cap = view.makespan
    reach = _reach(view, free_ids)
    tasks = []
    for t in free_ids:
        task = problem.task(t)
        lo = max([reach[0], task.release or 0, *(rows[p].end + w for p, w in index.preds[t] if p not in free)])
        hi = min([reach[1], *([task.deadline] if task.deadline is not None else []),
                  *(rows[s].start - w for s, w in index.succs[t] if s not in free)])
        options = tuple((r, int(d), problem.failure_time(r)) for r, d in task.durations.items()
                        if (nb.robots is None or r in nb.robots) and lo + d <= hi
                        and (problem.failure_time(r) is None or lo + d <= problem.failure_time(r)))
        here = rows[t]
        if not any(r == here.robots[0] for r, _, _ in options):  # its own place always stays open
            options += ((here.robots[0], here.end - here.start, problem.failure_time(here.robots[0])),)
        tasks.append(FreeTask(t, options, min(lo, here.start), max(hi, here.end), (here.robots[0], here.start)))
    lo_all = min((f.lo for f in tasks), default=0)
    hi_all = max((f.hi for f in tasks), default=0)

    def meets(a: Assignment) -> bool:
        return a.start <= hi_all and a.end >= lo_all

    robots = {r for f in tasks for r, _, _ in f.options}
    busy: dict[str, tuple[Span, ...]] = {}
    instants: dict[str, tuple[int, ...]] = {}
    for r in robots:
        fixed = [rows[u] for u in view.by_robot[r] if u not in free and meets(rows[u])]
        busy[r] = tuple((a.start, a.end) for a in fixed if a.end > a.start)
        instants[r] = tuple(a.start for a in fixed if a.end == a.start)
    near_busy: dict[str, tuple[Span, ...]] = {}
    near_instants: dict[str, tuple[int, ...]] = {}
    pairs = []
    for t in free_ids:
        fixed = [rows[u] for u in index.near[t] if u not in free and meets(rows[u])]
        near_busy[t] = _union([(a.start, a.end) for a in fixed if a.end > a.start])
        near_instants[t] = tuple(a.start for a in fixed if a.end == a.start)
        pairs += [(t, u) for u in index.near[t] if u in free and t < u]
    waits = tuple((p, t, w) for t in free_ids for p, w in index.preds[t] if p in free)
    rest = {t: max((gap + view.tails[u] for u, gap in view.successors(t) if u not in free), default=0)
            for t in free_ids}
    fixed_ends = [a.end for t, a in rows.items() if t not in free]
    return SubProblem(
        free=tuple(tasks), busy=busy, instants=instants, near_busy=near_busy, near_instants=near_instants,
        cliques=tuple(greedy_cliques(free_ids, pairs)), waits=waits, edges=_edges(view, free),
        rest=rest, floor=max(fixed_ends, default=0), cap=cap, span=(lo_all, hi_all),
    )


def _reach(view: ScheduleView, free: list[str]) -> Span:
    """The time the free tasks must stay within: their span in the incumbent widened by
    :data:`REACH_DURATIONS` mean task durations on either side (and within the makespan).

    Why a bound: with the whole horizon open every fixed task on every robot they may use
    enters the sub-model, which then no longer solves in a fraction of a second."""
    if not free:
        return (0, view.makespan)
    rows = view.rows
    mean = sum(a.end - a.start for a in rows.values()) / len(rows)
    slack = math.ceil(REACH_DURATIONS * mean)
    lo = min(rows[t].start for t in free) - slack
    hi = max(rows[t].end for t in free) + slack
    return (max(0, lo), min(view.makespan, hi))


def _union(spans: list[Span]) -> tuple[Span, ...]:
    """The union of ``spans`` as disjoint spans: the fixed tasks a free task may not
    overlap may overlap each other, which one ``NoOverlap`` over them would forbid."""
    out: list[list[int]] = []
    for a, b in sorted(spans):
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return tuple((a, b) for a, b in out)


def _edges(view: ScheduleView, free: set[str]) -> tuple[Edge, ...]:
    """The STN edges on free tasks, a fixed side folded into the bound."""
    out: list[Edge] = []
    seen: set[int] = set()
    edges = view.problem.stn_edges
    for t in free:
        for k in view.index.edges[t]:
            if k in seen:
                continue
            seen.add(k)
            e = edges[k]
            bound = int(e.bound)
            ends: list[tuple[str | None, str]] = []
            for ev, sign in ((e.target, -1), (e.source, 1)):  # target - source <= bound
                if ev.task is not None and ev.task not in free:
                    a = view.rows[ev.task]
                    bound += sign * (a.start if ev.point == "start" else a.end)
                    ends.append((None, ev.point))
                else:
                    ends.append((ev.task, ev.point))
            out.append((ends[0][0], ends[0][1], ends[1][0], ends[1][1], bound))
    return tuple(out)


@dataclass
class _Vars:
    """The sub-model's variables, by free task (and robot)."""

    start: dict[str, cp_model.IntVar] = field(default_factory=dict)
    end: dict[str, cp_model.IntVar] = field(default_factory=dict)
    dur: dict[str, cp_model.IntVar] = field(default_factory=dict)
    master: dict[str, cp_model.IntervalVar] = field(default_factory=dict)
    presence: dict[tuple[str, str], cp_model.IntVar] = field(default_factory=dict)
    per_robot: dict[str, list[cp_model.IntervalVar]] = field(default_factory=dict)


def _task(m: cp_model.CpModel, sub: SubProblem, f: FreeTask, v: _Vars) -> None:
    """One free task: its window, master interval, one optional interval per robot it may
    use (exactly one present, ending by that robot's failure), and what it may not overlap."""
    durations = sorted({d for _, d, _ in f.options})
    s = v.start[f.id] = m.new_int_var(f.lo, max(f.lo, f.hi - durations[0]), f"s[{f.id}]")
    e = v.end[f.id] = m.new_int_var(f.lo + durations[0], max(f.lo + durations[0], f.hi), f"e[{f.id}]")
    dur = v.dur[f.id] = m.new_int_var_from_domain(cp_model.Domain.from_values(durations), f"d[{f.id}]")
    v.master[f.id] = m.new_interval_var(s, dur, e, f"itv[{f.id}]")
    lits = []
    for r, d, fail in f.options:
        p = v.presence[f.id, r] = m.new_bool_var(f"x[{f.id},{r}]")
        v.per_robot[r].append(m.new_optional_fixed_size_interval_var(s, d, p, f"itv[{f.id},{r}]"))
        m.add(dur == d).only_enforce_if(p)
        if fail is not None:
            m.add(s + d <= fail).only_enforce_if(p)
        for t in sub.instants.get(r, ()):  # a fixed instant on r: not strictly inside
            _not_straddling(m, s, e, t, p)
        lits.append(p)
    m.add_exactly_one(lits)
    for t in sub.near_instants.get(f.id, ()):
        _not_straddling(m, s, e, t, None)
    fixed = [m.new_fixed_size_interval_var(a, b - a, "fixed") for a, b in sub.near_busy.get(f.id, ())]
    if fixed:
        m.add_no_overlap([v.master[f.id], *fixed])


def build_model(sub: SubProblem) -> tuple[cp_model.CpModel, _Vars]:
    """The CP-SAT model of ``sub``, hinted with the incumbent (see the module docstring)."""
    m = cp_model.CpModel()
    v = _Vars(per_robot={r: [] for r in sub.busy})
    for f in sub.free:
        _task(m, sub, f, v)
    for r, mine in v.per_robot.items():
        fixed = [m.new_fixed_size_interval_var(a, b - a, "fixed") for a, b in sub.busy.get(r, ())]
        if mine and len(mine) + len(fixed) > 1:
            m.add_no_overlap(mine + fixed)
    for c in sub.cliques:
        m.add_no_overlap([v.master[t] for t in c])
    for a, b, w in sub.waits:
        m.add(v.start[b] >= v.end[a] + w)

    def ev(task: str | None, point: str) -> Any:
        return 0 if task is None else (v.start[task] if point == "start" else v.end[task])

    for tt, tp, st, sp, bound in sub.edges:
        m.add(ev(tt, tp) - ev(st, sp) <= bound)
    cmax = m.new_int_var(min(sub.floor, sub.cap), sub.cap, "makespan")
    m.add_max_equality(cmax, [*v.end.values(), m.new_constant(sub.floor)])
    # the makespan once the fixed tasks after each free one shift up behind it (their old tails)
    top = sub.cap + max(sub.rest.values(), default=0)
    outlook = m.new_int_var(0, top, "outlook")
    m.add_max_equality(outlook, [v.end[f.id] + sub.rest.get(f.id, 0) for f in sub.free])
    w_ends = sum(f.hi for f in sub.free) + 1  # above any sum of the free ends
    m.minimize(w_ends * (top + 1) * cmax + w_ends * outlook + sum(v.end.values()))
    ends = []
    for f in sub.free:
        r, s0 = f.hint
        d = next(d for rr, d, _ in f.options if rr == r)
        m.add_hint(v.start[f.id], s0)
        m.add_hint(v.end[f.id], s0 + d)
        m.add_hint(v.dur[f.id], d)
        for rr, _, _ in f.options:
            m.add_hint(v.presence[f.id, rr], rr == r)
        ends.append((s0 + d, s0 + d + sub.rest.get(f.id, 0)))
    m.add_hint(cmax, max(sub.floor, *(e for e, _ in ends)))
    m.add_hint(outlook, max(o for _, o in ends))
    return m, v


def _not_straddling(m: cp_model.CpModel, s: cp_model.IntVar, e: cp_model.IntVar, t: int,
                    on: cp_model.IntVar | None) -> None:
    """``[s, e)`` does not hold the instant ``t`` strictly inside: ``e <= t`` or ``s >= t``
    (where ``on``, a robot's presence literal, holds)."""
    before = m.new_bool_var("before")
    cond = [] if on is None else [on]
    m.add(e <= t).only_enforce_if([before, *cond])
    m.add(s >= t).only_enforce_if([~before, *cond])


def solve_job(job: SubJob) -> SubSolution:
    """Solve one sub-problem (the job the executor runs): the free tasks' rows, or none."""
    t0 = time.perf_counter()
    if not job.sub.free:
        return SubSolution(status="EMPTY")
    m, v = build_model(job.sub)
    solver = cp_model.CpSolver()
    left = job.time_limit - (time.perf_counter() - t0)
    set_parameters(solver, time_limit=max(0.01, left), seed=job.seed, threads=1)
    code = solver.solve(m)
    if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return SubSolution(seconds=time.perf_counter() - t0, status=solver.status_name(code))
    rows = {}
    for f in job.sub.free:
        r = next(r for r, _, _ in f.options if solver.boolean_value(v.presence[f.id, r]))
        rows[f.id] = (r, solver.value(v.start[f.id]), solver.value(v.end[f.id]))
    return SubSolution(rows, code == cp_model.OPTIMAL, time.perf_counter() - t0, solver.status_name(code))


__all__ = ["FreeTask", "SubJob", "SubProblem", "SubSolution", "build_model", "extract", "solve_job"]
