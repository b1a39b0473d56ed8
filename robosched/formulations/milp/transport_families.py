"""The constraint families of the transport MILP (:mod:`.transport`), one function each,
and the big-M terms they share.

Kept apart from :mod:`.transport`'s build and solve so each family reads on its own;
:data:`FAMILIES` lists them in the order the build adds them.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from itertools import combinations
from typing import Any

import pyomo.environ as pyo

from robosched.analysis.transport import (
    MoveSpec,
    handover_gap,
    merged,
    shared_machines,
    station_choice,
    trivial_lower_bound,
)
from robosched.formulations.deadline import Deadline
from robosched.problems.transport import TransportProblem


def _station_terms(m: pyo.ConcreteModel, spec: MoveSpec, end: str, station: str) -> list[Any] | None:
    """Binaries whose product means "the move's origin/destination is ``station``":
    ``[]`` when certain, ``None`` when impossible."""
    choice = station_choice(spec, end, station)
    return None if choice is None else [m.x[job, op, station] for job, op in choice]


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
