"""The temporal CP-SAT model: :class:`TemporalCpModel` and :data:`FAMILIES`, the constraint
families in the order :func:`build` adds them (as PyJobShop's ortools ``Constraints``).

Why this shape: a master interval per task plus one optional fixed-size interval per
eligible robot (exactly one present) lets CP-SAT reason on robots with ``NoOverlap`` and
on proximity with ``NoOverlap`` over cliques of the conflict graph, while waits, releases,
deadlines and general STN edges are plain linear constraints on the master start/end.
A robot failing at ``T`` bounds the end of every task on it: ``start + d <= T`` enforced
on the task's presence literal for that robot (fixed to 0 where even the earliest start
cannot end by ``T``), and the robot's load is at most ``T``.
Redundant constraints (a cumulative of capacity |robots|, per-robot load, per-clique
work, STN-derived windows) give the strong lower bounds that prove optimality quickly.
Solving the model is :mod:`robosched.formulations.cpsat.temporal`'s job.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from ortools.sat.python import cp_model

from robosched.analysis.temporal import TemporalBounds, proximity_cliques, safe_horizon, temporal_bounds
from robosched.errors import InputError
from robosched.formulations.cpsat.record import MakespanRecord
from robosched.formulations.cpsat.run import model_fingerprint, objective_fingerprint
from robosched.formulations.deadline import Deadline, deadline_of, families
from robosched.problems.schedule import Assignment, Schedule
from robosched.problems.temporal import TemporalProblem

METHOD = "cpsat"


@dataclass(frozen=True)
class HorizonRow:
    """Where the horizon enters one task's part of the model: the upper bounds of its
    start and end and its row ``end <= min(horizon, cap)`` (``cap``: its deadline or STN
    latest finish, ``None`` when it has neither)."""

    start: cp_model.IntVar
    end: cp_model.IntVar
    row: cp_model.Constraint
    earliest_start: int
    earliest_end: int
    min_duration: int
    cap: int | None

    def bounds(self, horizon: int) -> tuple[int, int, int]:
        """(start's upper bound, end's upper bound, the row's right-hand side) for ``horizon``."""
        hi_e = horizon if self.cap is None else min(horizon, self.cap)
        return max(self.earliest_start, hi_e - self.min_duration), max(self.earliest_end, hi_e), hi_e


def _raise_top(values: Any, old: int, new: int) -> None:
    """Raise the last value of a CP-SAT domain from ``old`` to ``new`` (a domain whose top
    the user moved is left as they set it)."""
    current = list(values)
    if current and current[-1] == old and new > old:
        values.clear()  # OR-Tools' repeated fields take no item assignment
        values.extend([*current[:-1], new])


@dataclass
class TemporalCpModel:
    """A built CP-SAT model and all its variables, keyed by task id / (task id, robot id)."""

    problem: TemporalProblem
    model: cp_model.CpModel
    horizon: int
    start: dict[str, cp_model.IntVar]
    end: dict[str, cp_model.IntVar]
    duration: dict[str, cp_model.IntVar]
    interval: dict[str, cp_model.IntervalVar]
    presence: dict[tuple[str, str], cp_model.IntVar]
    robot_interval: dict[tuple[str, str], cp_model.IntervalVar]
    makespan: cp_model.IntVar
    proximity_cliques: list[tuple[str, ...]] = field(default_factory=list)
    makespan_lb: int = 0
    # (a, b, robot or None for proximity) -> "a ends before b starts"; only for pairs with
    # a possibly zero-length task (NoOverlap handles all others)
    order: dict[tuple[str, str, str | None], cp_model.IntVar] = field(default_factory=dict)
    # the objective build() set, to tell a user's replaced objective (see solve_model)
    objective_fingerprint: str = ""
    # build()'s whole model (run.model_fingerprint), to tell a model the user changed
    baseline: str = ""
    # whether build() was given the horizon (then solve_model never grows it)
    horizon_given: bool = False
    horizon_rows: list[HorizonRow] = field(default_factory=list)

    def changed(self) -> bool:
        """Whether the model has variables, rows or domains build() did not make."""
        return bool(self.baseline) and model_fingerprint(self.model) != self.baseline

    def keep_as_built(self) -> None:
        """Count the model as it is now as build()'s (for rows robosched itself adds)."""
        self.baseline = model_fingerprint(self.model)

    def grow_horizon(self, horizon: int) -> None:
        """Raise the horizon in place to ``horizon``: every bound and row it set, and the
        makespan's domain; the user's own rows and variables are kept as they are."""
        old = self.horizon
        if horizon <= old:
            return
        for r in self.horizon_rows:
            (s_old, e_old, h_old), (s_new, e_new, h_new) = r.bounds(old), r.bounds(horizon)
            _raise_top(r.start.proto.domain, s_old, s_new)
            _raise_top(r.end.proto.domain, e_old, e_new)
            _raise_top(r.row.proto.linear.domain, h_old, h_new)
        _raise_top(self.makespan.proto.domain, max(old, 0), horizon)
        self.horizon = horizon

    def hint(self, schedule: Schedule) -> int:
        """Replace the hints with ``schedule`` (every variable hinted); returns tasks hinted.

        Tasks missing from ``schedule`` (or on a robot that cannot do them) stay unhinted,
        so the hint is then partial and CP-SAT completes it.
        """
        self.model.clear_hints()
        rows = schedule.by_task()
        hinted = 0
        ends = []
        for t in self.problem.tasks:
            a = rows.get(t.id)
            if a is None or len(a.robots) != 1 or a.robots[0] not in t.durations:
                continue
            r = a.robots[0]
            self.model.add_hint(self.start[t.id], a.start)
            self.model.add_hint(self.end[t.id], a.start + t.durations[r])
            self.model.add_hint(self.duration[t.id], t.durations[r])
            for rr in t.durations:
                self.model.add_hint(self.presence[t.id, rr], rr == r)
            ends.append(a.start + t.durations[r])
            hinted += 1
        if hinted == len(self.problem.tasks):
            self.model.add_hint(self.makespan, max(ends))
            for (a, b, _), lit in self.order.items():
                ra, rb = rows[a], rows[b]
                end_a = ra.start + self.problem.task(a).durations[ra.robots[0]]
                self.model.add_hint(lit, end_a <= rb.start)
        return hinted

    def schedule(self, solver: cp_model.CpSolver) -> Schedule:
        """The solver's current solution as a :class:`Schedule`."""
        rows = []
        for t in self.problem.tasks:
            robot = next(r for r in t.durations if solver.boolean_value(self.presence[t.id, r]))
            rows.append(Assignment(t.id, (robot,), solver.value(self.start[t.id]), solver.value(self.end[t.id])))
        return Schedule(tuple(rows), metadata={"method": METHOD})


@dataclass
class _Build(MakespanRecord):
    """What the constraint families share while building: the model, its horizon, the
    STN's windows and the variables made so far (the families fill them in order)."""

    problem: TemporalProblem
    m: cp_model.CpModel
    h: int
    bounds: TemporalBounds | None
    start: dict[str, cp_model.IntVar] = field(default_factory=dict)
    end: dict[str, cp_model.IntVar] = field(default_factory=dict)
    dur: dict[str, cp_model.IntVar] = field(default_factory=dict)
    itv: dict[str, cp_model.IntervalVar] = field(default_factory=dict)
    presence: dict[tuple[str, str], cp_model.IntVar] = field(default_factory=dict)
    ritv: dict[tuple[str, str], cp_model.IntervalVar] = field(default_factory=dict)
    rows: list[HorizonRow] = field(default_factory=list)
    cliques: list[tuple[str, ...]] = field(default_factory=list)
    order: dict[tuple[str, str, str | None], cp_model.IntVar] = field(default_factory=dict)
    makespan: cp_model.IntVar | None = None
    lb: int = 0
    deadline: Deadline = field(default_factory=lambda: Deadline(None))


def tasks(b: _Build) -> None:
    """Each task: its start, end and duration within its window (release, deadline, STN and
    horizon), its master interval, and exactly one eligible robot, whose fixed-size interval
    ends by that robot's failure."""
    problem, m, h, bounds = b.problem, b.m, b.h, b.bounds
    start, end, dur, itv, presence, ritv = b.start, b.end, b.dur, b.itv, b.presence, b.ritv
    for t in problem.tasks:
        b.deadline.check()  # a task has a row per eligible robot: one check per task
        lo_s = max(t.release or 0, bounds.earliest_start[t.id] if bounds else 0)
        caps = [c for c in (t.deadline, bounds.latest_finish[t.id] if bounds else None) if c is not None]
        cap = min(caps) if caps else None
        hi_e = h if cap is None else min(h, cap)
        lo_e = lo_s + t.min_duration
        # an empty window (lo_e > hi_e) keeps non-empty domains; "end <= hi_e" makes it infeasible
        start[t.id] = m.new_int_var(lo_s, max(lo_s, hi_e - t.min_duration), f"start[{t.id}]")
        end[t.id] = m.new_int_var(lo_e, max(lo_e, hi_e), f"end[{t.id}]")
        values = sorted(set(t.durations.values()))
        dur[t.id] = m.new_int_var_from_domain(cp_model.Domain.from_values(values), f"dur[{t.id}]")
        b.rows.append(HorizonRow(start[t.id], end[t.id], m.add(end[t.id] <= hi_e), lo_s, lo_e, t.min_duration, cap))
        itv[t.id] = m.new_interval_var(start[t.id], dur[t.id], end[t.id], f"itv[{t.id}]")
        lits = []
        for r, d in t.durations.items():
            p = m.new_bool_var(f"x[{t.id},{r}]")
            presence[t.id, r] = p
            ritv[t.id, r] = m.new_optional_fixed_size_interval_var(start[t.id], d, p, f"itv[{t.id},{r}]")
            m.add(dur[t.id] == d).only_enforce_if(p)
            fail = problem.failure_time(r)
            if fail is not None:
                if lo_s + d > fail:  # cannot end before r stops even at its earliest start
                    m.add(p == 0)
                else:
                    m.add(start[t.id] + d <= fail).only_enforce_if(p)
            lits.append(p)
        m.add_exactly_one(lits)
        if len(values) == 1:
            m.add(dur[t.id] == values[0])


def robot_no_overlap(b: _Build) -> None:
    """A robot does one task at a time: ``NoOverlap`` over its optional intervals."""
    for r in b.problem.robots:
        b.deadline.check()
        mine = [b.ritv[t.id, r] for t in b.problem.tasks if r in t.durations]
        if len(mine) > 1:
            b.m.add_no_overlap(mine)


def proximity(b: _Build) -> None:
    """Tasks too close to each other never overlap: ``NoOverlap`` over the master intervals
    of each clique of the conflict graph."""
    b.cliques = proximity_cliques(b.problem)
    for c in b.cliques:
        b.m.add_no_overlap([b.itv[t] for t in c])


def zero_length_order(b: _Build) -> None:
    """An explicit ordering literal for each pair with a possibly zero-length task that
    shares a robot or a proximity conflict.

    Why: ``NoOverlap`` lets a zero-length interval sit inside another; robosched's
    semantics (half-open [start, end) clash if start_a < end_b and start_b < end_a) do not."""
    problem, m, start, end, presence = b.problem, b.m, b.start, b.end, b.presence
    zero = {t.id for t in problem.tasks if t.min_duration == 0}
    if not zero:
        return
    prox = {frozenset(p) for p in problem.conflicting_pairs()}
    ids = list(problem.task_ids)
    for i, a in enumerate(ids):
        for c in ids[i + 1 :]:
            b.deadline.tick()
            if a not in zero and c not in zero:
                continue
            keys: list[tuple[str | None, list[Any]]] = []
            if frozenset((a, c)) in prox:
                keys.append((None, []))
            else:
                common = [r for r in problem.robots if r in problem.task(a).durations and r in problem.task(c).durations]
                keys += [(r, [presence[a, r], presence[c, r]]) for r in common]
            for r, cond in keys:
                lit = m.new_bool_var(f"before[{a},{c},{r}]")
                b.order[a, c, r] = lit
                m.add(end[a] <= start[c]).only_enforce_if([lit, *cond])
                m.add(end[c] <= start[a]).only_enforce_if([~lit, *cond])


def waits(b: _Build) -> None:
    """A wait: the second task starts at least ``wait`` after the first ends."""
    for w in b.problem.waits:
        b.m.add(b.start[w.second] >= b.end[w.first] + w.wait)


def stn_edges(b: _Build) -> None:
    """Each STN edge ``target - source <= bound`` on the tasks' start/end (the origin is 0)."""

    def ev(task: str | None, point: str) -> Any:
        if task is None:
            return 0
        return b.start[task] if point == "start" else b.end[task]

    for e in b.problem.stn_edges:
        if e.source.task is None and e.target.task is None:
            if e.bound < 0:  # "0 - 0 <= negative": no schedule at all
                b.m.add_bool_or([])
            continue
        b.m.add(ev(e.target.task, e.target.point) - ev(e.source.task, e.source.point) <= e.bound)


def makespan(b: _Build) -> None:
    """The makespan: the last end, from the STN's lower bound to the horizon."""
    b.lb = b.bounds.makespan_lb if b.bounds else 0
    b.makespan = b.m.new_int_var(min(b.lb, b.h), max(b.h, 0), "makespan")
    b.m.add_max_equality(b.makespan, list(b.end.values()))


def capacity(b: _Build) -> None:
    """Redundant: at most |robots| tasks at once (a cumulative) and the total work fits in
    |robots| makespans; it only cuts off non-solutions but tightens the bound fast."""
    n_r = len(b.problem.robots)
    if len(b.problem.tasks) > 1:
        b.m.add_cumulative(list(b.itv.values()), [1] * len(b.itv), n_r)
    b.m.add(sum(b.dur.values()) <= n_r * b.cmax)


def robot_loads(b: _Build) -> None:
    """Redundant: a robot's work fits before the makespan and, if it fails, before its
    failure (it does one task at a time), which gives the bound the machine-load argument."""
    problem = b.problem
    for r in problem.robots:
        b.deadline.check()
        load = [t.durations[r] * b.presence[t.id, r] for t in problem.tasks if r in t.durations]
        if len(load) > 1:
            b.m.add(sum(load) <= b.cmax)
        fail = problem.failure_time(r)
        if fail is not None and len(load) > 1:
            b.m.add(sum(load) <= fail)


def clique_work(b: _Build) -> None:
    """Redundant: the work of a proximity clique (done one task at a time) fits before the makespan."""
    for c in b.cliques:
        b.m.add(sum(b.dur[t] for t in c) <= b.cmax)


Family = Callable[[_Build], None]

#: (name, function) of every constraint family, in the order :func:`build` adds them:
#: later families use the variables of earlier ones
FAMILIES: tuple[tuple[str, Family], ...] = families(
    tasks, robot_no_overlap, proximity, zero_length_order, waits, stn_edges, makespan, capacity, robot_loads,
    clique_work,
)


def build(
    problem: TemporalProblem, horizon: int | None = None, *, deadline: Deadline | float | None = None
) -> TemporalCpModel:
    """Build the CP-SAT model; ``horizon`` caps every time (default: a provably safe one).

    With a ``horizon`` smaller than :func:`safe_horizon`, "infeasible" only means "no
    schedule within that horizon". The model is the constraint families of
    :data:`FAMILIES`, in that order, and minimises the makespan. ``deadline`` (a
    ``time.perf_counter()`` time or a :class:`~robosched.formulations.deadline.Deadline`)
    is checked between the families and inside the large ones: past it, the build raises
    :class:`~robosched.formulations.deadline.BuildTimeout` (the method's time limit counts
    the build); without one the build runs to the end.

    Parameters
    ----------
    problem
        The temporal instance.
    horizon
        The latest time any variable may take; ``None``: :func:`safe_horizon`.
    deadline
        When the build must stop (see above); ``None``: no limit.

    Returns
    -------
    TemporalCpModel
        The CP-SAT model and every variable (start, end, presence per task and robot,
        makespan), for a user to extend before :func:`solve_model`.

    Raises
    ------
    robosched.errors.InputError
        ``problem`` is not a temporal problem.
    robosched.formulations.deadline.BuildTimeout
        The build ran past ``deadline``.
    """
    if not isinstance(problem, TemporalProblem):
        raise InputError("problem", f"expected a temporal problem, got {getattr(problem, 'kind', type(problem).__name__)}")
    h = safe_horizon(problem) if horizon is None else int(horizon)
    if h < 0:
        raise InputError("horizon", f"must be >= 0, got {h}")
    m = cp_model.CpModel()
    m.name = problem.name
    dl = deadline_of(deadline)
    dl.total = len(FAMILIES)
    dl.check()
    b = _Build(problem, m, h, temporal_bounds(problem), deadline=dl)
    dl.run(FAMILIES, b)
    m.minimize(b.cmax)
    built = TemporalCpModel(
        problem, m, h, b.start, b.end, b.dur, b.itv, b.presence, b.ritv, b.cmax, b.cliques, b.lb, b.order,
        objective_fingerprint(m), horizon_given=horizon is not None, horizon_rows=b.rows,
    )
    built.keep_as_built()
    return built


__all__ = ["FAMILIES", "HorizonRow", "TemporalCpModel", "build"]
