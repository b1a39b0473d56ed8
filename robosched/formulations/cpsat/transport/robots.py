"""The robot constraint families of the transport CP-SAT model: robot assignment, travel
(one circuit per robot), pairwise ordering, zones, move conflicts and the opt-in workload.

Why apart from the job families (:mod:`.constraints`): they exist only with robots and
work on the robot moves (:class:`~.variables.Slot`) and their literals.
"""

from __future__ import annotations

from typing import Any

from ortools.sat.python import cp_model

from robosched.analysis.transport import handover_gap, merged, reach_time
from robosched.formulations.cpsat.transport.variables import (
    DEPOT,
    Slot,
    SlotKey,
    TransportCpModel,
    follows,
    sized_interval,
)
from robosched.problems.transport import TransportProblem

#: the most (pairs of moves of different jobs) x robots for which :func:`robot_pairs` is
#: added: Bilge-Ulusoy with the return trip has at most 28 moves (about 700 on 2 robots)
ROBOT_PAIRS_MAX = 20_000


def robot_assignment(cm: TransportCpModel) -> None:
    """Each robot move is made by exactly one robot (optional buffer legs: by one robot
    when made); redundant: at most |robots| moves at once. (Identical robots are
    interchangeable: :func:`break_robot_symmetry`, which :func:`solve` adds, says so.)"""
    p, m = cm.problem, cm.model
    if not p.has_transport:
        return
    robots = p.robots
    slots = cm.slots
    for idx, sl in enumerate(slots, start=1):
        cm.node[sl.key] = idx
    for sl in slots:
        key = sl.key
        lits = {r: m.new_bool_var(f"carry_{key[0]}_{key[1]}_{key[2]}{key[3]}_{r}") for r in range(len(robots))}
        cm.carrier[key] = lits
        if key in cm.present:
            m.add(sum(lits.values()) == cm.present[key])
        else:
            m.add_exactly_one(lits.values())
        a, b = cm.slot_pickup[key], cm.slot_dropoff[key]
        cm.robot_interval[key] = {r: sized_interval(cm, a, b, lit, f"rmove_{key}_{r}") for r, lit in lits.items()}
    if len(robots) > 1:
        m.add_cumulative([cm.slot_interval[sl.key] for sl in slots], [1] * len(slots), len(robots))


def robot_travel(cm: TransportCpModel) -> None:
    """Each robot makes one move at a time, in a route from its start station (a circuit
    through a depot node) whose arcs carry the sequence-dependent empty travel."""
    p, m = cm.problem, cm.model
    if not p.has_transport:
        return
    slots = cm.slots
    for r, robot in enumerate(p.robots):
        cm.deadline.check()
        m.add_no_overlap([cm.robot_interval[sl.key][r] for sl in slots])
        arcs: dict[tuple[int, int], cp_model.IntVar] = {}
        unused = m.new_bool_var(f"unused_{r}")
        cm.unused[r] = unused
        arcs[(DEPOT, DEPOT)] = unused
        for sl in slots:
            u = cm.node[sl.key]
            lit = cm.carrier[sl.key][r]
            arcs[(u, u)] = ~lit
            m.add_implication(unused, ~lit)
            first = m.new_bool_var(f"first_{r}_{u}")
            arcs[(DEPOT, u)] = first
            _travel(cm, first, None, robot.start, sl)
            arcs[(u, DEPOT)] = m.new_bool_var(f"last_{r}_{u}")
        for s1 in slots:
            for s2 in slots:
                cm.deadline.tick()
                if s1 is s2 or not follows(s1, s2):
                    continue
                lit = m.new_bool_var(f"arc_{r}_{cm.node[s1.key]}_{cm.node[s2.key]}")
                arcs[(cm.node[s1.key], cm.node[s2.key])] = lit
                _travel(cm, lit, s1, None, s2)
        m.add_circuit([(u, v, lit) for (u, v), lit in arcs.items()])
        cm.arcs[r] = {k: v for k, v in arcs.items() if k[0] != k[1]}


def robot_pairs(cm: TransportCpModel) -> None:
    """Redundant: two moves of different jobs on one robot are ordered, with the empty
    drive between them (:func:`pair_gap`, least over the stations the moves may use). Per pair one "same robot" literal (it forces
    equal robot literals) and one order literal. Direct moves only: with buffer visits a
    direct move is optional (the pair counts when both are made), and the legs to and
    from buffers are left to the circuit (they would make the model about twice as large).

    Why: the robots' circuits say the same for consecutive moves only, and the drive to a
    later move follows from the chain through every move in between, which the search
    sees only once the whole route is fixed. The pairwise form is the classic disjunctive
    one: each order decided at once pushes the two moves' times, and it proves many more
    Bilge-Ulusoy instances (see docs/studies/transport-exact.md). Left out above :data:`ROBOT_PAIRS_MAX` pairs x robots (the family grows with
    the square of the moves)."""
    p, m = cm.problem, cm.model
    if not p.has_transport or not p.robots:
        return
    slots = [sl for sl in cm.slots if sl.leg == 0]  # direct moves (a buffer visit's legs: left to the circuit)
    pairs = [(a, b) for i, a in enumerate(slots) for b in slots[i + 1 :] if a.job != b.job]
    if not pairs or len(pairs) * len(p.robots) > ROBOT_PAIRS_MAX:
        return
    robots = range(len(p.robots))
    for s1, s2 in pairs:
        cm.deadline.tick()
        c1, c2 = cm.carrier[s1.key], cm.carrier[s2.key]
        if len(robots) == 1:  # one robot makes every move that is made (``made`` below says which)
            same = c1[0]
        else:
            same = m.new_bool_var(f"same_{s1.key}_{s2.key}")
            for r in robots:
                m.add(c1[r] == c2[r]).only_enforce_if(same)
                m.add_bool_or([~c1[r], ~c2[r], same])
        made = [cm.present[k] for k in (s1.key, s2.key) if k in cm.present]
        first = m.new_bool_var(f"before_{s1.key}_{s2.key}")
        cm.pair_orders.append((same, first, s1.key, s2.key))
        g12 = min(pair_gap(p, x, y) for x in s1.destinations for y in s2.origins)
        g21 = min(pair_gap(p, x, y) for x in s2.destinations for y in s1.origins)
        m.add(cm.slot_pickup[s2.key] >= cm.slot_dropoff[s1.key] + g12).only_enforce_if([same, first, *made])
        m.add(cm.slot_pickup[s1.key] >= cm.slot_dropoff[s2.key] + g21).only_enforce_if([same, ~first, *made])


def pair_gap(p: TransportProblem, x: str, y: str) -> int:
    """The least time between a robot's drop-off at ``x`` and a later pick-up at ``y`` of
    another job, whether the two moves are consecutive (the handover gap: the quickest
    empty route, 1 for a swap at a one-job station) or other moves come between
    (:meth:`~robosched.problems.transport.TransportProblem.chain_time`).

    Why not the handover gap alone: a pairwise row cannot tell whether the two moves are
    consecutive, and a route through other moves may be quicker than the empty drive
    (when loaded times are below empty ones, or the swap's 1 at a zero-time round trip);
    the direct time there would cut valid schedules and prove a wrong optimum."""
    return min(handover_gap(p, x, y, False), p.chain_time(x, y))


def zones(cm: TransportCpModel) -> None:
    """Moves that pick up or drop off in a zone never overlap (a robot's own moves never
    do anyway, so only other robots' moves are affected)."""
    p, m = cm.problem, cm.model
    if not p.has_transport:
        return
    for zone in p.zones:
        ivs = []
        pats: list[tuple[str | None, str | None]] = [(x, None) for x in zone.stations]
        pats += [(None, y) for y in zone.stations]
        for sl in cm.slots:
            iv = _conditional_interval(cm, sl, pats, cm.zone_touch, zone.id, f"zone_{zone.id}")
            if iv is not None:
                ivs.append(iv)
        if len(ivs) > 1:
            m.add_no_overlap(ivs)


def move_conflicts(cm: TransportCpModel) -> None:
    """Two moves (of different jobs) matching a conflict pair's patterns never overlap."""
    p, m = cm.problem, cm.model
    if not p.has_transport:
        return
    for c in p.move_conflicts:
        firsts = _matching(cm, cm.slots, c.first)
        seconds = _matching(cm, cm.slots, c.second)
        done: set[frozenset[SlotKey]] = set()
        for k1, iv1 in firsts:
            for k2, iv2 in seconds:
                pair = frozenset((k1, k2))
                if k1[0] == k2[0] or pair in done:
                    continue
                done.add(pair)
                m.add_no_overlap([iv1, iv2])


def robot_workload(cm: TransportCpModel) -> None:
    """Redundant, per robot: the makespan is at least the robot's busy time, i.e. its
    empty drive from its start, the loaded and empty travel of its moves (an arc between
    two moves of one job also waits for the operations in between), plus the set-up and
    processing its job still needs after its last drop-off.

    Why: CP-SAT's LP then sees the robots' workload on the circuit's arc literals, so the
    bound can move as the search fixes arcs (the static form of this bound,
    :func:`~robosched.formulations.cpsat.transport.bounds.robot_bound`, is the bound that
    stays at 92 on Bilge-Ulusoy EX41). Constants only (least loaded / empty times over the
    stations a move may use), so it is valid for every schedule of the model. A first
    drive also waits for the job's earlier operations and moves, a last drop-off is
    followed by the job's remaining set-ups, processing and moves.

    Not in :data:`~.model.FAMILIES` (opt-in: ``build(..., robot_workload=True)``,
    ``solve(..., robot_workload=True)``): on the open Bilge-Ulusoy instances it raises the
    bound a little but closes none, and costs schedules on some (see
    docs/studies/transport-exact.md)."""
    p, m = cm.problem, cm.model
    if not p.has_transport or cm.makespan is None:
        return
    ops_of = {j: job.operations for j, job in enumerate(p.jobs)}

    def setup_min(j: int, o: int) -> int:
        return 0 if merged(p, j, o) else min(p.station(mm).setup for mm in ops_of[j][o].machines)

    least = {sl.key: min(p.loaded_time(x, y) for x in sl.origins for y in sl.destinations) for sl in cm.slots}
    # a transition's least loaded time (not with buffer visits: two legs may be quicker)
    direct = {} if cm.buffer_visits else {(sl.job, sl.index): least[sl.key] for sl in cm.slots}

    def tail(sl: Slot) -> int:  # the job's set-ups, processing and later moves after the drop-off
        o = sl.dest_op
        if o is None:
            return 0
        n = len(ops_of[sl.job])
        moves = sum(direct.get((sl.job, k), 0) for k in range(o + 1, n + 1))
        return sum(setup_min(sl.job, k) + ops_of[sl.job][k].processing for k in range(o, n)) + moves

    def release(sl: Slot) -> int:  # the job's travel, set-ups and processing before the pick-up
        if sl.leg == 2 or sl.origin_op is None:
            return 0
        job = p.jobs[sl.job]
        assert job.start is not None
        t = min(reach_time(p, rb.start, job.start) for rb in p.robots)  # any robot, after any moves
        for k in range(sl.origin_op + 1):
            t += direct.get((sl.job, k), 0) + setup_min(sl.job, k) + ops_of[sl.job][k].processing
        return t

    def gap(s1: Slot, s2: Slot) -> int:
        same = s1.job == s2.job
        t = min(handover_gap(p, x, y, same) for x in s1.destinations for y in s2.origins)
        if same and s1.dest_op is not None and s2.origin_op is not None and s2.origin_op >= s1.dest_op:
            ops = ops_of[s1.job][s1.dest_op : s2.origin_op + 1]
            t = max(t, setup_min(s1.job, s1.dest_op) + sum(op.processing for op in ops))
        return t

    by_node = {cm.node[sl.key]: sl for sl in cm.slots}
    loaded = least
    for r, robot in enumerate(p.robots):
        terms: list[Any] = []
        for (u, v), lit in cm.arcs.get(r, {}).items():
            if u == DEPOT and v == DEPOT:
                continue
            if u == DEPOT:
                c = max(min(p.empty_time(robot.start, y) for y in by_node[v].origins), release(by_node[v]))
            elif v == DEPOT:
                c = tail(by_node[u])
            else:
                c = gap(by_node[u], by_node[v])
            if c:
                terms.append(c * lit)
        terms += [loaded[sl.key] * cm.carrier[sl.key][r] for sl in cm.slots if loaded[sl.key]]
        if terms:
            m.add(cm.makespan >= sum(terms))


def _travel(cm: TransportCpModel, arc: cp_model.IntVar, before: Slot | None, depot: str | None, after: Slot) -> None:
    """Arc literal ``arc`` => ``after`` is picked up no earlier than the empty drive allows."""
    p, m = cm.problem, cm.model
    pick = cm.slot_pickup[after.key]
    froms: list[tuple[str, list[cp_model.IntVar]]]
    if before is None:
        assert depot is not None
        froms = [(depot, [])]
        ready: Any = 0
    else:
        froms = [(x, cm.station_literals(before, "dest", x) or []) for x in before.destinations]
        ready = cm.slot_dropoff[before.key]
    tos = [(y, cm.station_literals(after, "origin", y) or []) for y in after.origins]
    same_job = before is not None and before.job == after.job

    def gap(x: str, y: str) -> int:
        return p.empty_time(x, y) if before is None else handover_gap(p, x, y, same_job)

    least = min(gap(x, y) for x, _ in froms for y, _ in tos)
    m.add(pick >= ready + least).only_enforce_if(arc)
    for x, lx in froms:
        for y, ly in tos:
            t = gap(x, y)
            if t > least:
                m.add(pick >= ready + t).only_enforce_if([arc, *lx, *ly])


def _condition(cm: TransportCpModel, slot: Slot, patterns: list[tuple[str | None, str | None]]) -> list[list[Any]] | None:
    """Conjunctions of literals (one list per pattern that can hold) under which ``slot``
    is made and matches any of ``patterns`` (origin, destination; None = any); ``None``
    if none can."""
    out: list[list[Any]] = []
    presence = cm.present.get(slot.key)
    for x, y in patterns:
        lx = [] if x is None else cm.station_literals(slot, "origin", x)
        ly = [] if y is None else cm.station_literals(slot, "dest", y)
        if lx is None or ly is None:
            continue
        out.append([*lx, *ly, *([] if presence is None else [presence])])
    return out or None


def _conditional_interval(
    cm: TransportCpModel,
    slot: Slot,
    patterns: list[tuple[str | None, str | None]],
    store: dict,
    tag: Any,
    name: str,
) -> cp_model.IntervalVar | None:
    """The move's interval, optional on "it is made and matches a pattern" (plain when certain)."""
    conj = _condition(cm, slot, patterns)
    if conj is None:
        return None
    if any(len(c) == 0 for c in conj):
        return cm.slot_interval[slot.key]
    m = cm.model
    label = "_".join(map(str, slot.key))
    terms = []
    for c in conj:
        if len(c) == 1:
            terms.append(c[0])
        else:
            t = m.new_bool_var(f"{name}_and_{label}_{len(terms)}")
            m.add_bool_and(c).only_enforce_if(t)
            m.add_bool_or([~lit for lit in c] + [t])
            cm.derived.append((t, "and", list(c)))
            terms.append(t)
    b = m.new_bool_var(f"{name}_{label}")
    m.add_max_equality(b, terms)
    cm.derived.append((b, "or", terms))
    store[(tag, slot.key)] = b
    a, e = cm.slot_pickup[slot.key], cm.slot_dropoff[slot.key]
    return sized_interval(cm, a, e, b, f"{name}_iv_{label}")


def _matching(cm: TransportCpModel, slots: list[Slot], pattern: tuple[str, str]) -> list[tuple[SlotKey, cp_model.IntervalVar]]:
    out = []
    for sl in slots:
        iv = _conditional_interval(cm, sl, [pattern], cm.pattern_match, pattern, f"conf_{pattern[0]}_{pattern[1]}")
        if iv is not None:
            out.append((sl.key, iv))
    return out
