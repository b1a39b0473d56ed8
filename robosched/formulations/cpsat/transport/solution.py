"""The solution side of the transport CP-SAT model: a schedule as values of every model
variable (complete hints), and the solver's values back as a schedule.

Why one module: hints and extraction are the two directions of one mapping between
schedules and the model's variables, and must change together.
"""

from __future__ import annotations

import graphlib
from collections import defaultdict
from typing import Any

from ortools.sat.python import cp_model, cp_model_helper

from robosched.formulations.cpsat.transport.variables import DEPOT, OpKey, SlotKey, TransportCpModel
from robosched.problems.schedule import Move, OperationRun, Schedule


def schedule_values(
    cm: TransportCpModel, schedule: Schedule, made_out: dict[SlotKey, Move] | None = None,
) -> dict[int, int]:
    """Every model variable's value in ``schedule``, keyed by variable index: a complete
    hint (raises KeyError/ValueError if the schedule does not fit the model's structure,
    e.g. a buffer visit the model does not offer, or a missing move). ``made_out``, if
    given, receives which schedule move each robot slot is (to fix a prefix when re-planning)."""
    p = cm.problem
    jidx = {job.id: j for j, job in enumerate(p.jobs)}
    ridx = {r.id: i for i, r in enumerate(p.robots)}
    vals: dict[int, int] = {}
    machine_of: dict[OpKey, str] = {}
    for run in schedule.operations:
        key = (jidx[run.job], run.operation)
        if key not in cm.start:
            raise KeyError(f"operation {run.job}/{run.operation}")
        if run.machine not in cm.assign[key]:
            raise ValueError(f"operation {run.job}/{run.operation} runs on ineligible {run.machine}")
        vals[cm.start[key].index] = run.start
        machine_of[key] = run.machine
        for mach, lit in cm.assign[key].items():
            vals[lit.index] = int(mach == run.machine)
    if set(machine_of) != set(cm.start):
        raise ValueError("the schedule does not run every operation once")
    # moves: per job in time order, must match the fixed chain (a buffer visit: two moves)
    per_job: dict[int, list[Move]] = defaultdict(list)
    for mv in schedule.moves:
        per_job[jidx[mv.job]].append(mv)
    kinds = {st.id: st.kind for st in p.stations}
    made: dict[SlotKey, Move] = {}
    for j, specs in enumerate(cm.moves):
        got = sorted(per_job.get(j, []), key=lambda mv: (mv.start, mv.end))
        pos = 0
        for spec in specs:
            want_from = p.jobs[j].start if spec.origin_op is None else machine_of[(j, spec.origin_op)]
            want_to = p.jobs[j].end if spec.dest_op is None else machine_of[(j, spec.dest_op)]
            if pos >= len(got):
                raise ValueError(f"job {p.jobs[j].id} has too few moves for the model's chain")
            mv = got[pos]
            if kinds.get(mv.destination) == "buffer" and mv.destination != want_to:
                buf = mv.destination
                if (j, spec.index, buf) not in cm.visit or pos + 1 >= len(got):
                    raise ValueError(f"move {mv} is a buffer visit the model does not offer")
                back = got[pos + 1]
                if (mv.origin, back.origin, back.destination) != (want_from, buf, want_to):
                    raise ValueError(f"moves {mv}, {back} are not the model's visit {want_from}->{buf}->{want_to}")
                made[(j, spec.index, 1, buf)], made[(j, spec.index, 2, buf)] = mv, back
                tp, td, pos = mv.start, back.end, pos + 2
            else:
                if (mv.origin, mv.destination) != (want_from, want_to):
                    raise ValueError(f"move {mv} is not the model's move {want_from}->{want_to}")
                made[(j, spec.index, 0, "")] = mv
                tp, td, pos = mv.start, mv.end, pos + 1
            vals[cm.pickup[spec.key].index] = tp
            vals[cm.dropoff[spec.key].index] = td
        if pos != len(got):
            raise ValueError(f"job {p.jobs[j].id} has {len(got)} moves, more than the model's chain")
    if made_out is not None:
        made_out.update(made)
    robot_moves: dict[int, list[tuple[int, int, int, SlotKey]]] = defaultdict(list)
    listed = {id(mv): i for i, mv in enumerate(schedule.moves)}
    for sl in cm.slots:
        k = sl.key
        mv = made.get(k)
        if k in cm.present:
            vals[cm.present[k].index] = int(mv is not None)
        tp, td = vals[cm.pickup[(sl.job, sl.index)].index], vals[cm.dropoff[(sl.job, sl.index)].index]
        if mv is not None:
            a, b = mv.start, mv.end
        else:  # an absent slot: any consistent times
            a, b = {0: (tp, td), 1: (tp, tp), 2: (td, td)}[sl.leg]
        vals[cm.slot_pickup[k].index], vals[cm.slot_dropoff[k].index] = a, b
        r = None if mv is None else ridx[mv.robot]
        for rr, lit in cm.carrier[k].items():
            vals[lit.index] = int(rr == r)
        if mv is not None and r is not None:
            robot_moves[r].append((mv.start, mv.end, listed[id(mv)], k))
    for r in range(len(p.robots)):  # ties in time: in the schedule's order, as the validator reads it
        seq = [key for *_, key in sorted(robot_moves.get(r, []))]
        vals[cm.unused[r].index] = int(not seq)
        on = set()
        prev = DEPOT
        if seq:
            for key in seq:
                on.add((prev, cm.node[key]))
                prev = cm.node[key]
            on.add((prev, DEPOT))
        for arc, lit in cm.arcs[r].items():
            vals[lit.index] = int(arc in on)
    carried_by = {k: next((r for r, lit in cm.carrier[k].items() if vals[lit.index]), None) for k in cm.carrier}
    for same, first, k1, k2 in cm.pair_orders:
        if len(p.robots) > 1:
            vals[same.index] = int(carried_by[k1] is not None and carried_by[k1] == carried_by[k2])
        vals[first.index] = int(vals[cm.slot_pickup[k1].index] <= vals[cm.slot_pickup[k2].index])
    # departures (blocking without robots): as late as the next operation allows
    for (j, o), d in cm.departure.items():
        nxt = (j, o + 1)
        vals[d.index] = vals[cm.start[nxt].index] - p.station(machine_of[nxt]).setup
    for size, lo, hi in cm.sizes:
        vals[size.index] = max(0, _expr_value(vals, hi) - _expr_value(vals, lo))
    # derived booleans, in creation order (an "or" may use earlier "and"s)
    for var, how, lits in cm.derived:
        got = [_literal_value(vals, lit) for lit in lits]
        vals[var.index] = int(all(got) if how == "and" else any(got))
    ends = []
    for j, job in enumerate(p.jobs):
        last = len(job.operations) - 1
        ends.append(vals[cm.start[(j, last)].index] + job.operations[last].processing)
        if p.has_transport and p.return_to_end:
            ends.append(vals[cm.dropoff[(j, last + 1)].index])
    assert cm.makespan is not None
    vals[cm.makespan.index] = max(ends)
    return vals


def _expr_value(vals: dict[int, int], expr: Any) -> int:
    if isinstance(expr, int):
        return expr
    flat = cp_model_helper.FlatIntExpr(expr)
    return int(flat.offset + sum(c * vals[v.index] for v, c in zip(flat.vars, flat.coeffs)))


def _literal_value(vals: dict[int, int], lit: Any) -> int:
    i = lit.index
    return vals[i] if i >= 0 else 1 - vals[-i - 1]


def add_hint(cm: TransportCpModel, schedule: Schedule) -> str:
    """Replace the model's hint by ``schedule``; returns "" or why it could not be used."""
    cm.model.clear_hints()
    try:
        vals = schedule_values(cm, schedule)
    except (KeyError, ValueError) as exc:
        return f"warm start not usable as a hint: {exc}"
    items = sorted(vals.items())  # (variable index, value): in one call each, not one per variable
    hint = cm.model.proto.solution_hint
    hint.vars.extend([index for index, _ in items])
    hint.values.extend([int(v) for _, v in items])
    return ""


def extract(cm: TransportCpModel, solver: cp_model.CpSolver) -> Schedule:
    """The solver's incumbent as a Schedule (operations and moves)."""
    p = cm.problem
    ops = []
    for (j, o), s in cm.start.items():
        mach = next(mm for mm, lit in cm.assign[(j, o)].items() if solver.boolean_value(lit))
        st = solver.value(s)
        ops.append(OperationRun(p.jobs[j].id, o, mach, st, st + p.jobs[j].operations[o].processing))
    machine_of = {(r.job, r.operation): r.machine for r in ops}
    moves = []
    keys = []
    for sl in cm.slots:
        k = sl.key
        if k in cm.present and not solver.boolean_value(cm.present[k]):
            continue
        keys.append(k)
        job = p.jobs[sl.job]
        origin = (sl.buffer if sl.leg == 2 else job.start) if sl.origin_op is None else machine_of[(job.id, sl.origin_op)]
        dest = (sl.buffer if sl.leg == 1 else job.end) if sl.dest_op is None else machine_of[(job.id, sl.dest_op)]
        r = next(rr for rr, lit in cm.carrier[k].items() if solver.boolean_value(lit))
        moves.append(
            Move(p.robots[r].id, job.id, str(origin), str(dest), solver.value(cm.slot_pickup[k]), solver.value(cm.slot_dropoff[k]))
        )
    ops.sort(key=lambda r: (r.start, r.job, r.operation))
    rank = _sequence(cm, solver, keys)
    order = sorted(range(len(moves)), key=lambda i: (moves[i].start, rank[keys[i]]))
    return Schedule(operations=tuple(ops), moves=tuple(moves[i] for i in order), metadata={"method": "cpsat"})


def _sequence(cm: TransportCpModel, solver: cp_model.CpSolver, keys: list[SlotKey]) -> dict[SlotKey, int]:
    """A rank per made move that follows each robot's route (its circuit arcs) and each
    job's chain (slot order), so that moves at one instant are listed in the order the
    model sequenced them.

    Why: the validator rebuilds a robot's route and a job's trip from the moves sorted by
    (start, end), keeping the listed order on ties; several zero-length moves at one
    instant listed in slot order could give another route than the model's, and the validator
    would reject CP-SAT's own schedule. (Both orders agree with the times, so a
    topological order of the two exists; slot order should the values form a cycle.)"""
    made = set(keys)
    after: dict[SlotKey, set[SlotKey]] = {k: set() for k in keys}
    by_node = {cm.node[k]: k for k in made if k in cm.node}
    for arcs in cm.arcs.values():
        for (u, v), lit in arcs.items():
            if u != DEPOT and v != DEPOT and u in by_node and v in by_node and solver.boolean_value(lit):
                after[by_node[v]].add(by_node[u])
    last: dict[int, SlotKey] = {}
    for k in sorted(keys, key=lambda k: k[:3]):  # (job, transition, leg): a job's moves in chain order
        if k[0] in last:
            after[k].add(last[k[0]])
        last[k[0]] = k
    try:
        order = list(graphlib.TopologicalSorter(after).static_order())
    except graphlib.CycleError:
        order = keys
    return {k: i for i, k in enumerate(order)}


def objective_on_values(cm: TransportCpModel, solver: cp_model.CpSolver) -> float:
    """The model's objective (whatever it is now) evaluated on the solver's values,
    independently of CP-SAT's own objective value."""
    proto = cm.model.proto
    if proto.has_floating_point_objective():
        fo = proto.floating_point_objective
        return float(fo.offset + sum(c * solver.value(_var(cm, v)) for v, c in zip(fo.vars, fo.coeffs)))
    o = proto.objective
    raw = o.offset + sum(c * solver.value(_var(cm, v)) for v, c in zip(o.vars, o.coeffs))
    return float((o.scaling_factor or 1.0) * raw)


def _var(cm: TransportCpModel, ref: int) -> Any:
    """The variable (or negated literal) of proto reference ``ref``."""
    if ref >= 0:
        return cm.model.get_int_var_from_proto_index(ref)
    return 1 - cm.model.get_int_var_from_proto_index(-ref - 1)
