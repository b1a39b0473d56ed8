"""MILP (Pyomo) of the transport kind, solved by HiGHS by default.

The same semantics as the CP-SAT model (:mod:`robosched.formulations.cpsat.transport`),
as a disjunctive big-M model, so the two can check each other:

* ``x[j,o,m]``: operation ``(j, o)`` runs on machine ``m``; ``S[j,o]`` its processing start.
* machines: for every pair of operations of different jobs that may share machine ``m``,
  an ordering binary ``u`` and two big-M disjunctions on their occupancy intervals
  (non-blocking ``[S - setup, S + p]``, blocking arrival to pick-up), relaxed unless both
  run on ``m``.
* robots: ``w[i,r]`` assigns move ``i`` to robot ``r``; the robots' routes are successor
  arcs (``first[r,i]`` from robot ``r``'s start, ``succ[i,k]`` between moves) that carry
  the sequence-dependent empty travel, exactly like the CP-SAT circuit (pairwise ordering
  would silently add empty travel between non-consecutive moves when travel times break
  the triangle inequality).
* zones and move conflicts: pairwise ordering binaries on the move intervals.

Why a MILP at all: it is the formulation users can hand to Gurobi/CPLEX by name, and it
cross-checks CP-SAT's optima. Its LP bound is weak (big-M), so it falls far behind CP-SAT
beyond tiny instances; see ``benchmarks/transport_exact.py``.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

import pyomo.environ as pyo

from robosched.analysis.transport import (
    MoveSpec,
    handover_gap,
    job_moves,
    merged,
    restriction,
    serial_schedule,
    serial_upper_bound,
    shared_machines,
    trivial_lower_bound,
)
from robosched.contract import CUSTOM, enforce
from robosched.formulations.deadline import BuildTimeout, Deadline, deadline_of
from robosched.formulations.milp.common import check_highs_options, maximizing, model_fingerprint, solve_pyomo
from robosched.formulations.milp.transport_solution import extract, set_start
from robosched.problems.schedule import Schedule
from robosched.problems.transport import TransportProblem
from robosched.result import Result, Status, TracePoint
from robosched.validate import validate


def _station_terms(m: pyo.ConcreteModel, spec: MoveSpec, end: str, station: str) -> list[Any] | None:
    """Binaries whose product means "the move's origin/destination is ``station``":
    ``[]`` when certain, ``None`` when impossible."""
    op = spec.origin_op if end == "origin" else spec.dest_op
    candidates = spec.origins if end == "origin" else spec.destinations
    if station not in candidates:
        return None
    if op is None or len(candidates) == 1:
        return []
    return [m.x[spec.job, op, station]]


def _relax(M: int, terms: list[Any]) -> Any:
    """Big-M slack that switches a constraint off unless every binary in ``terms`` is 1."""
    return M * sum(1 - t for t in terms) if terms else 0


@dataclass
class _Build:
    """What the constraint families share while building (the model is ``m``)."""

    p: TransportProblem
    m: pyo.ConcreteModel
    H: int  # bounds every event of an optimal schedule
    M: int  # big-M
    ops: list[tuple[int, int]]
    xidx: list[tuple[int, int, str]]
    moves: list[list[MoveSpec]]
    specs: list[MoveSpec]
    keys: list[tuple[int, int]]
    spec_of: dict[tuple[int, int], MoveSpec]
    R: list[int]
    dep: list[tuple[int, int]] = field(default_factory=list)
    meta: dict[str, Any] = field(default_factory=dict)
    deadline: Deadline = field(default_factory=lambda: Deadline(None))

    def proc(self, j: int, o: int) -> int:
        return self.p.jobs[j].operations[o].processing

    def setup_of(self, j: int, o: int) -> Any:
        return sum(self.p.station(mach).setup * self.m.x[j, o, mach] for mach in self.p.jobs[j].operations[o].machines)

    def occupancy(self, j: int, o: int, mach: str) -> tuple[Any, Any]:
        """(start, end) of op (j, o)'s occupancy of ``mach`` (non-blocking: set-up and
        processing; blocking: arrival to pick-up)."""
        p, m = self.p, self.m
        setup = p.station(mach).setup
        stays = merged(p, j, o)
        end = m.S[j, o] + self.proc(j, o)
        if not p.blocking:
            return (m.S[j, o] if stays else m.S[j, o] - setup), end
        n = len(p.jobs[j].operations)
        if p.has_transport:
            lo = m.S[j, o] if stays else m.Q[j, o]
            hi = m.P[j, o + 1] if (j, o + 1) in self.spec_of else end
            return lo, hi
        return m.S[j, o] - setup, (m.D[j, o] if o < n - 1 else end)


def build(
    problem: TransportProblem, horizon: int | None = None, *, deadline: Deadline | float | None = None
) -> pyo.ConcreteModel:
    """The Pyomo model (minimise ``m.makespan``); add constraints before :func:`solve_model`.

    ``horizon``: a makespan every schedule of interest stays within, when the serial plan's
    is not one (a re-plan with an executed prefix fixed: the prefix may end later than a
    serial plan of the whole instance from time 0).

    Components: ``x, S, D`` (operations; ``D`` departures for blocking without robots),
    ``P, Q`` (move pick-up / drop-off), ``w, first, last, succ`` (robot routes), ``u, v``
    (machine / zone-or-conflict ordering), ``touch`` (a move touches a zone or matches a
    conflict pattern), ``makespan``. ``m._meta`` keeps the index structures and the
    objective build() set (so a solve can tell a replaced one). The model is the
    constraint families of :data:`FAMILIES`, in that order.

    Parameters
    ----------
    problem
        The transport instance.
    horizon
        The big-M horizon (see above); ``None``: the serial plan's makespan.
    deadline
        A ``time.perf_counter()`` time (or a
        :class:`~robosched.formulations.deadline.Deadline`) checked between the families
        and every few rows inside the pairwise ones: past it the build raises
        :class:`~robosched.formulations.deadline.BuildTimeout` (a method's time limit
        counts the build). ``None``: the build runs to the end.

    Returns
    -------
    pyomo.environ.ConcreteModel
        The model, for a user to extend before :func:`solve_model`.
    """
    p = problem
    H = serial_upper_bound(p)  # bounds every event of an optimal schedule (far below horizon())
    if (p.failures or p.breakdowns) and validate(p, serial_schedule(p)):
        H = p.horizon()  # the serial plan breaks under these disruptions: the structural bound
    if horizon is not None:
        H = max(H, int(horizon))
    M = H + max((max(r) for r in p.loaded), default=0) + max((max(r) for r in p.empty), default=0) + 1
    m = pyo.ConcreteModel(name=p.name)
    ops = [(j, o) for j, job in enumerate(p.jobs) for o in range(len(job.operations))]
    moves = job_moves(p)
    specs = [s for ss in moves for s in ss]
    b = _Build(
        p, m, H, M, ops,
        xidx=[(j, o, mach) for j, o in ops for mach in p.jobs[j].operations[o].machines],
        moves=moves, specs=specs, keys=[s.key for s in specs], spec_of={s.key: s for s in specs},
        R=list(range(len(p.robots))), deadline=deadline_of(deadline),
    )
    b.deadline.total = len(FAMILIES)
    b.deadline.run(FAMILIES, b)
    m._meta = {"problem": p, "moves": moves, "specs": specs, "dep": b.dep, **b.meta,
               "objective": m.obj, "objective_expr": m.obj.expr,
               "constraints": sum(1 for _ in m.component_data_objects(pyo.Constraint, active=True)),
               "horizon": H}
    m._meta["fingerprint"] = model_fingerprint(m)  # to tell a model the user changed (see solve_model)
    return m


def _variables(b: _Build) -> None:
    """Operation starts and machine choices, departures (blocking without robots), move
    pick-ups and drop-offs, the makespan."""
    p, m, H = b.p, b.m, b.H
    m.x = pyo.Var(b.xidx, within=pyo.Binary)
    m.S = pyo.Var(b.ops, bounds=(0, H))
    b.dep = [(j, o) for j, o in b.ops if p.blocking and not p.has_transport and o < len(p.jobs[j].operations) - 1]
    m.D = pyo.Var(b.dep, bounds=(0, H))
    m.P = pyo.Var(b.keys, bounds=(0, H))
    m.Q = pyo.Var(b.keys, bounds=(0, H))
    m.makespan = pyo.Var(bounds=(0, H))


def _operations(b: _Build) -> None:
    """One machine per operation, its set-up before the start; a job's operations in
    order (one that stays on its machine follows at once; never one machine for
    consecutive operations by choice; without robots the job reaches its next machine at
    once, and with blocking leaves its machine exactly then)."""
    p, m = b.p, b.m
    m.c_ops = pyo.ConstraintList()
    for j, o in b.ops:
        m.c_ops.add(sum(m.x[j, o, mach] for mach in p.jobs[j].operations[o].machines) == 1)
        m.c_ops.add(m.S[j, o] >= b.setup_of(j, o))
        if o > 0:
            if merged(p, j, o):
                m.c_ops.add(m.S[j, o] == m.S[j, o - 1] + b.proc(j, o - 1))
            for mach in shared_machines(p, j, o):
                m.c_ops.add(m.x[j, o - 1, mach] + m.x[j, o, mach] <= 1)
            if not p.has_transport:
                if p.blocking:
                    m.c_ops.add(m.S[j, o] - b.setup_of(j, o) == m.D[j, o - 1])
                    m.c_ops.add(m.D[j, o - 1] >= m.S[j, o - 1] + b.proc(j, o - 1))
                else:
                    m.c_ops.add(m.S[j, o] - b.setup_of(j, o) >= m.S[j, o - 1] + b.proc(j, o - 1))


def _moves(b: _Build) -> None:
    """Each move lasts at least the loaded travel of the stations chosen, starts after the
    operation it leaves and ends before the set-up of the one it serves."""
    p, m, M = b.p, b.m, b.M
    m.c_moves = pyo.ConstraintList()
    for s in b.specs:
        key = s.key
        least = min(p.loaded_time(a, c) for a in s.origins for c in s.destinations)
        m.c_moves.add(m.Q[key] - m.P[key] >= least)
        for a in s.origins:
            for c in s.destinations:
                t = p.loaded_time(a, c)
                if t > least:
                    terms = (_station_terms(m, s, "origin", a) or []) + (_station_terms(m, s, "dest", c) or [])
                    m.c_moves.add(m.Q[key] - m.P[key] >= t - _relax(M, terms))
        if s.dest_op is not None:
            m.c_moves.add(m.S[s.job, s.dest_op] - b.setup_of(s.job, s.dest_op) >= m.Q[key])
        if s.origin_op is not None:
            m.c_moves.add(m.P[key] >= m.S[s.job, s.origin_op] + b.proc(s.job, s.origin_op))


def _machine_no_overlap(b: _Build) -> None:
    """Two operations of different jobs on one machine: an ordering binary ``u`` and two
    big-M disjunctions on their occupancy intervals, relaxed unless both run there."""
    m, M = b.m, b.M
    on_machine: dict[str, list[tuple[int, int]]] = defaultdict(list)
    for j, o, mach in b.xidx:
        on_machine[mach].append((j, o))
    uidx = [
        (a[0], a[1], c[0], c[1], mach)
        for mach, items in on_machine.items()
        for a, c in combinations(items, 2)
        if a[0] != c[0]  # a job's own stays are ordered by its route
    ]
    b.meta["uidx"] = uidx
    m.u = pyo.Var(uidx, within=pyo.Binary)
    m.c_machines = pyo.ConstraintList()
    for ja, oa, jb, ob, mach in uidx:
        b.deadline.tick()
        lo_a, hi_a = b.occupancy(ja, oa, mach)
        lo_b, hi_b = b.occupancy(jb, ob, mach)
        both = M * (2 - m.x[ja, oa, mach] - m.x[jb, ob, mach])
        u = m.u[ja, oa, jb, ob, mach]
        m.c_machines.add(lo_b >= hi_a - M * (1 - u) - both)
        m.c_machines.add(lo_a >= hi_b - M * u - both)


def _robot_routes(b: _Build) -> None:
    """Each move on one robot; each robot's moves a chain of successor arcs from its
    start station (``first``) to its last move (``last``), consecutive moves on the same
    robot, and every arc (and the first move) carrying the empty travel before the pick-up."""
    p, m, M, keys, R, spec_of = b.p, b.m, b.M, b.keys, b.R, b.spec_of
    specs = b.specs
    m.w = pyo.Var(keys, R, within=pyo.Binary)
    arcs = [(a.key, c.key) for a in specs for c in specs if a is not c and not (a.job == c.job and c.index <= a.index)]
    b.meta["arcs"] = arcs
    m.first = pyo.Var(R, keys, within=pyo.Binary)
    m.last = pyo.Var(R, keys, within=pyo.Binary)
    m.succ = pyo.Var(arcs, within=pyo.Binary)
    m.c_robots = pyo.ConstraintList()
    preds: dict[Any, list[Any]] = defaultdict(list)
    succs: dict[Any, list[Any]] = defaultdict(list)
    for a, c in arcs:
        b.deadline.tick()
        succs[a].append(m.succ[a, c])
        preds[c].append(m.succ[a, c])
    for key in keys:
        b.deadline.check()  # a move has rows per robot and origin
        s = spec_of[key]
        m.c_robots.add(sum(m.w[key, r] for r in R) == 1)
        m.c_robots.add(sum(preds[key]) + sum(m.first[r, key] for r in R) == 1)
        m.c_robots.add(sum(succs[key]) + sum(m.last[r, key] for r in R) == 1)
        for r in R:
            m.c_robots.add(m.first[r, key] <= m.w[key, r])
            m.c_robots.add(m.last[r, key] <= m.w[key, r])
            home = p.robots[r].start
            for o_st in s.origins:
                t = p.empty_time(home, o_st)
                if t > 0:
                    terms = [m.first[r, key], *(_station_terms(m, s, "origin", o_st) or [])]
                    m.c_robots.add(m.P[key] >= t - _relax(M, terms))
    for r in R:
        m.c_robots.add(sum(m.first[r, key] for key in keys) <= 1)
        m.c_robots.add(sum(m.last[r, key] for key in keys) <= 1)
    for a, c in arcs:
        b.deadline.tick()
        sa, sc = spec_of[a], spec_of[c]
        arc = m.succ[a, c]
        for r in R:  # consecutive moves are on the same robot
            m.c_robots.add(m.w[c, r] >= m.w[a, r] + arc - 1)
            m.c_robots.add(m.w[a, r] >= m.w[c, r] + arc - 1)
        pairs = [(d, o_st) for d in sa.destinations for o_st in sc.origins]
        same_job = sa.job == sc.job
        least = min(handover_gap(p, d, o_st, same_job) for d, o_st in pairs)
        m.c_robots.add(m.P[c] >= m.Q[a] + least - M * (1 - arc))
        for d, o_st in pairs:
            t = handover_gap(p, d, o_st, same_job)
            if t > least:
                terms = [arc, *(_station_terms(m, sa, "dest", d) or []), *(_station_terms(m, sc, "origin", o_st) or [])]
                m.c_robots.add(m.P[c] >= m.Q[a] + t - _relax(M, terms))


def _zones_and_conflicts(b: _Build) -> None:
    """Moves of different jobs that touch one zone, or match a move-conflict pair, never
    overlap: pairwise ordering binaries ``v`` (shared by zones and conflicts), relaxed
    unless both moves are concerned (``touch``: a move touches the zone / matches)."""
    p, m, M = b.p, b.m, b.M
    groups: list[tuple[str, list[tuple[Any, list[list[Any]]]], list[tuple[Any, list[list[Any]]]]]] = []
    for z in p.zones:
        pats = [(st, None) for st in z.stations] + [(None, st) for st in z.stations]
        inside = [(s.key, c) for s in b.specs if (c := _conditions(m, s, pats)) is not None]
        groups.append((f"zone:{z.id}", inside, inside))
    for c in p.move_conflicts:
        f = [(s.key, cc) for s in b.specs if (cc := _conditions(m, s, [c.first])) is not None]
        g = [(s.key, cc) for s in b.specs if (cc := _conditions(m, s, [c.second])) is not None]
        groups.append((f"conflict:{c.first[0]}>{c.first[1]}|{c.second[0]}>{c.second[1]}", f, g))
    touch_idx: list[tuple[str, Any, Any]] = []
    pair_idx: list[tuple[Any, Any]] = []
    pair_rows: list[tuple[Any, Any, str]] = []
    touch_def: dict[tuple[str, Any, Any], list[list[Any]]] = {}
    seen_pairs: set[tuple[Any, Any]] = set()
    seen_rows: set[tuple[Any, str]] = set()
    for tag, left, right in groups:
        for key, conds in {**dict(left), **dict(right)}.items():
            if not any(len(cc) == 0 for cc in conds):
                touch_idx.append((tag, key[0], key[1]))
                touch_def[(tag, key[0], key[1])] = conds
        for ka, _ in left:
            for kb, _ in right:
                b.deadline.tick()
                if ka[0] == kb[0]:
                    continue  # a job's moves never overlap
                pair = (ka, kb) if ka < kb else (kb, ka)
                if (pair, tag) in seen_rows:
                    continue
                seen_rows.add((pair, tag))
                pair_rows.append((pair[0], pair[1], tag))
                if pair not in seen_pairs:
                    seen_pairs.add(pair)
                    pair_idx.append(pair)
    b.meta["touch_def"], b.meta["pairs"] = touch_def, pair_idx
    m.touch = pyo.Var(touch_idx, within=pyo.Binary)
    m.v = pyo.Var([(a[0], a[1], c[0], c[1]) for a, c in pair_idx], within=pyo.Binary)
    m.c_zones = pyo.ConstraintList()
    for (tag, j, k), conds in touch_def.items():
        for cc in conds:  # touch >= AND(cc)
            m.c_zones.add(m.touch[tag, j, k] >= sum(cc) - (len(cc) - 1))
    for a, c, tag in pair_rows:
        b.deadline.tick()
        off = 0
        for key in (a, c):
            if (tag, key[0], key[1]) in touch_def:
                off = off + M * (1 - m.touch[tag, key[0], key[1]])
        v = m.v[a[0], a[1], c[0], c[1]]
        m.c_zones.add(m.P[c] >= m.Q[a] - M * (1 - v) - off)
        m.c_zones.add(m.P[a] >= m.Q[c] - M * v - off)


def _disruptions(b: _Build) -> None:
    """Robot failures and machine breakdowns (the problem module's rules), by
    big-M: a failed robot picks nothing up at or after its failure; an operation, with
    the set-up of a new stay, lies before or after each down window of its machine."""
    p, m, M = b.p, b.m, b.M + max((bd.end for bd in b.p.breakdowns), default=0)
    m.c_disruptions = pyo.ConstraintList()
    for r in b.R:
        f = p.failure_time(p.robots[r].id)
        if f is not None:
            for key in b.keys:
                m.c_disruptions.add(m.P[key] <= f - 1 + M * (1 - m.w[key, r]))
    windows = [(j, o, mach, a, e) for j, o, mach in b.xidx for a, e in p.downtimes(mach)]
    m.before = pyo.Var(range(len(windows)), within=pyo.Binary)
    for i, (j, o, mach, a, e) in enumerate(windows):
        setup = 0 if merged(p, j, o) else p.station(mach).setup
        if setup + b.proc(j, o) == 0:
            continue
        off = M * (1 - m.x[j, o, mach])
        m.c_disruptions.add(m.S[j, o] + b.proc(j, o) <= a + off + M * (1 - m.before[i]))
        m.c_disruptions.add(m.S[j, o] - setup >= e - off - M * m.before[i])


def _makespan(b: _Build) -> None:
    """The objective: the makespan, the end of the last operation or, with
    ``return_to_end``, of the last delivery to an end station (the validator's
    definition), at least the trivial bound; minimised."""
    p, m = b.p, b.m
    m.c_makespan = pyo.ConstraintList()
    for j, job in enumerate(p.jobs):
        last = len(job.operations) - 1
        m.c_makespan.add(m.makespan >= m.S[j, last] + job.operations[last].processing)
        if p.has_transport and p.return_to_end:
            m.c_makespan.add(m.makespan >= m.Q[j, last + 1])
    m.c_makespan.add(m.makespan >= trivial_lower_bound(p))
    m.obj = pyo.Objective(expr=m.makespan, sense=pyo.minimize)


#: (name, function) of every constraint family, in the order :func:`build` adds them (as
#: PyJobShop's ortools Constraints): later families use the components of earlier ones
FAMILIES: tuple[tuple[str, Callable[[_Build], None]], ...] = (
    ("variables", _variables),
    ("operations", _operations),
    ("moves", _moves),
    ("machine_no_overlap", _machine_no_overlap),
    ("robot_routes", _robot_routes),
    ("zones_and_conflicts", _zones_and_conflicts),
    ("disruptions", _disruptions),
    ("makespan", _makespan),
)


def _conditions(m: pyo.ConcreteModel, spec: MoveSpec, patterns: list[tuple[str | None, str | None]]) -> list[list[Any]] | None:
    out = []
    for a, b in patterns:
        la = [] if a is None else _station_terms(m, spec, "origin", a)
        lb = [] if b is None else _station_terms(m, spec, "dest", b)
        if la is None or lb is None:
            continue
        out.append([*la, *lb])
    return out or None


def objective_replaced(m: pyo.ConcreteModel) -> bool:
    """Whether the model's active objective is no longer the makespan build() set (a
    user replaced, re-expressed, added or deactivated objectives, or changed the sense)."""
    active = list(m.component_data_objects(pyo.Objective, active=True))
    meta = m._meta
    if len(active) != 1 or active[0] is not meta.get("objective"):
        return True
    obj = active[0]
    return obj.expr is not meta.get("objective_expr") or obj.sense != pyo.minimize


def solve_model(
    m: pyo.ConcreteModel,
    *,
    time_limit: float = 10.0,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    solver: str = "highs",
    warm_start: bool = False,
    lower_bound: int | None = None,
    **options: Any,
) -> Result:
    """Solve a built (possibly user-modified) model with ``solver`` (any Pyomo name).

    With build()'s objective (the integral makespan) an absolute gap below 1 proves
    optimality, the objective is the solver's incumbent on the integer lattice (float noise
    removed) and the bound the solver's bound rounded up to an integer. ``lower_bound``: a
    bound valid for the instance, reported where the model is a restriction (it is not
    added to the model: the MILP stays an independent check).

    A model whose objective was replaced: status, objective and bound are the solver's for
    that objective (no lattice assumed: ``optimal`` needs a gap of at most 1e-6),
    ``metrics["objective_source"] == "custom"`` and
    ``metrics["custom_objective_on_schedule"]`` is the objective at the returned values.

    Parameters
    ----------
    m
        The model from :func:`build`, possibly extended.
    time_limit
        Wall-clock seconds for the solver.
    seed
        The solver's random seed.
    threads
        Solver threads; ``None``: :func:`robosched.threads.default_threads`.
    log
        Print the solver's log.
    solver
        A Pyomo solver name; ``"highs"`` by default.
    warm_start
        Pass the variables' current values to the solver as a MIP start.
    lower_bound
        A makespan bound valid for the instance (see above).
    **options
        Solver options.

    Returns
    -------
    Result
        Status, objective and bound of the model as solved, the schedule extracted
        from the solution, trace and metrics.
    """
    from robosched.problems.common import check_time_limit

    time_limit = check_time_limit(time_limit, "time_limit")
    p: TransportProblem = m._meta["problem"]
    custom = objective_replaced(m)
    out = solve_pyomo(m, solver=solver, time_limit=time_limit, threads=threads, seed=seed, warm_start=warm_start,
                      log=log, abs_gap=None if custom else 1 - 1e-3, rel_gap=0.0, options=options or None,
                      divisor=None if custom else 1)
    status, bound, obj = out.status, out.bound, out.objective
    restricted = restriction(p)
    notes = [out.message]
    metrics: dict[str, Any] = {}
    points = list(out.points)
    if custom:
        metrics["objective_source"] = CUSTOM
        if maximizing(m):
            metrics["objective_sense"] = "maximize"
        if out.has_solution:
            metrics["custom_objective_on_schedule"] = float(pyo.value(next(m.component_data_objects(pyo.Objective, active=True))))
        notes.append("objective replaced by the user: objective and bound are the model's")
    else:
        if out.has_solution:
            obj = _tight_makespan(m, obj)
        obj = None if obj is None else _on_lattice(obj)
        # the makespan is integral, and at least the instance's bounds (valid for the model)
        floor = float(max(trivial_lower_bound(p), lower_bound or 0))
        if status is not Status.INFEASIBLE:
            bound = floor if bound is None else max(floor, float(math.ceil(bound - 1e-6)))
        if not restricted and out.has_solution and obj is not None and obj <= bound and status is not Status.OPTIMAL:
            status, notes = Status.OPTIMAL, []  # the schedule meets a valid bound: a proof
        if restricted:  # the model's bound is not valid for the instance: the instance's is
            bound = float(max(trivial_lower_bound(p), lower_bound or 0))
            points = [TracePoint(t.time, t.objective, bound, t.stage) for t in points]
            if out.has_solution and obj is not None:
                status = Status.OPTIMAL if obj <= bound else Status.FEASIBLE
                if status is Status.OPTIMAL:
                    notes = []
                else:
                    notes.append(f"{restricted}: its optimum is an upper bound only")
    if status == Status.INFEASIBLE:
        if restricted:
            status = Status.UNKNOWN
            notes = [f"no schedule found in the restricted model ({restricted})"]
        elif model_fingerprint(m) != m._meta.get("fingerprint", ""):
            status = Status.UNKNOWN
            notes = [
                f"infeasible within the internal horizon {m._meta.get('horizon')}: the model has rows, variables or "
                "bounds that build() did not make, and that horizon is provably safe for the instance alone, so "
                "this is no proof; pass a larger horizon=... to build()"
            ]
        elif not out.message:
            notes.append("proven infeasible by the MILP" + (" (blocking deadlock)" if p.blocking else ""))
    schedule = extract(m) if out.has_solution and status.has_schedule else None
    if status == Status.UNKNOWN and not any(notes):
        notes.append(f"no schedule found within {time_limit:g} s")
    trace = (*points, TracePoint(out.runtime_s, obj, bound, "milp-final"))
    result = Result("milp", status, objective=obj, bound=bound, runtime_s=out.runtime_s, schedule=schedule,
                    solver_status=out.solver_status, message="; ".join(x for x in notes if x), trace=trace,
                    metrics=metrics)
    return enforce(p, result)


def _tight_makespan(m: pyo.ConcreteModel, obj: float | None) -> float | None:
    """The incumbent's makespan with its slack removed: ``m.makespan`` only needs to be at
    least every job's end, so a solver's incumbent (not yet optimal) may carry it higher
    than the schedule it holds. Lowering it keeps the solution feasible unless a
    constraint the user added forbids it (then the solver's value stays)."""
    p: TransportProblem = m._meta["problem"]
    ends = [pyo.value(m.S[j, len(job.operations) - 1]) + job.operations[-1].processing for j, job in enumerate(p.jobs)]
    if p.has_transport and p.return_to_end:
        ends += [pyo.value(m.Q[j, len(job.operations)]) for j, job in enumerate(p.jobs)]
    tight = max([*ends, trivial_lower_bound(p)])
    if obj is None or tight >= obj - 1e-9:
        return obj
    was = m.makespan.value
    m.makespan.set_value(tight)
    if all(_satisfied(c) for c in m.component_data_objects(pyo.Constraint, active=True)):
        return float(tight)
    m.makespan.set_value(was)
    return obj


def _satisfied(c: Any, tol: float = 1e-6) -> bool:
    body = pyo.value(c.body)
    lo, hi = pyo.value(c.lower), pyo.value(c.upper)
    return (lo is None or body >= lo - tol) and (hi is None or body <= hi + tol)


def _on_lattice(x: float) -> float:
    """An incumbent makespan without the solver's float noise (within a thousandth of an
    integer: the variables' tolerances times big-M); anything farther is kept as it is,
    and the contract check then reports the mismatch with the schedule."""
    r = round(x)
    return float(r) if abs(x - r) <= 1e-3 else float(x)


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TransportProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    solver: str = "highs",
    **options: Any,
) -> Result:
    """Build, set a complete MIP start from ``warm_start`` (default, or when it does not
    fit: the serial plan), solve with ``solver``.

    Building the model counts towards ``time_limit``: where the build runs out of it, the
    warm start (where valid) or the serial plan comes back, the message saying how far
    the build got, and HiGHS gets what is left."""
    from dataclasses import replace

    t0 = time.perf_counter()
    check_highs_options(options, ("solver",), solver)  # before any work
    lb = None
    if restriction(problem):  # the model's own bound is not valid for the instance then
        from robosched.formulations.cpsat.transport.bounds import instance_lower_bound

        lb = instance_lower_bound(problem, time_limit=min(2.0, 0.1 * time_limit), threads=threads, seed=seed)
    try:
        m = build(problem, deadline=t0 + time_limit)
    except BuildTimeout as exc:
        from robosched.formulations.cpsat.transport.method import without_model

        return without_model(problem, warm_start, t0, exc, lb, {}, method="milp")
    note = set_start(m, warm_start) if warm_start is not None else ""
    if warm_start is None or note:  # start from the always-feasible serial plan
        set_start(m, serial_schedule(problem))
    left = max(0.05, time_limit - (time.perf_counter() - t0))  # the limit covers building the model
    res = solve_model(m, time_limit=left, seed=seed, threads=threads, log=log, solver=solver,
                      warm_start=True, lower_bound=lb, **options)
    res = replace(res, runtime_s=time.perf_counter() - t0)
    if note:
        res = replace(res, message="; ".join(x for x in (res.message, note) if x))
    return res


__all__ = ["FAMILIES", "build", "extract", "objective_replaced", "set_start", "solve", "solve_model"]
