"""The job and machine constraint families of the transport CP-SAT model: operations,
job flow, moves, buffers, machine no-overlap, disruptions and the makespan.

Why apart from the robot families (:mod:`.robots`): these hold for every transport
instance, with or without robots, and read only the operation and move variables.
"""

from __future__ import annotations

from collections import defaultdict
from typing import Any

from ortools.sat.python import cp_model

from robosched.analysis.transport import MoveSpec, merged, shared_machines, trivial_lower_bound
from robosched.formulations.cpsat.transport.variables import Slot, TransportCpModel, sized_interval
from robosched.problems.transport import TransportProblem


def operations(cm: TransportCpModel) -> None:
    """Each operation: its processing start and fixed-size interval, exactly one eligible
    machine, and that machine's set-up before it starts."""
    p, m, H = cm.problem, cm.model, cm.horizon
    for j, job in enumerate(p.jobs):
        for o, op in enumerate(job.operations):
            key = (j, o)
            s = m.new_int_var(0, H, f"start_{j}_{o}")
            cm.start[key] = s
            cm.op_interval[key] = m.new_fixed_size_interval_var(s, op.processing, f"op_{j}_{o}")
            lits = {mach: m.new_bool_var(f"on_{j}_{o}_{mach}") for mach in op.machines}
            cm.assign[key] = lits
            m.add_exactly_one(lits.values())
            for mach, lit in lits.items():
                m.add(s >= p.station(mach).setup).only_enforce_if(lit)


def job_flow(cm: TransportCpModel) -> None:
    """A job's operations in order: one that stays on its machine follows at once; the
    models never choose one machine for consecutive operations (a restriction, see
    :mod:`~robosched.analysis.transport`); without robots the job reaches its
    next machine at once (blocking: it leaves exactly when the next set-up begins)."""
    p, m, H = cm.problem, cm.model, cm.horizon
    for j, job in enumerate(p.jobs):
        n = len(job.operations)
        for o in range(1, n):
            if merged(p, j, o):  # WLOG at once: the machine is held in between anyway
                m.add(cm.start[(j, o)] == cm.start[(j, o - 1)] + job.operations[o - 1].processing)
            for mach in shared_machines(p, j, o):
                m.add_bool_or([~cm.assign[(j, o - 1)][mach], ~cm.assign[(j, o)][mach]])
        if p.has_transport:
            continue
        if p.blocking:
            for o in range(n - 1):
                d = m.new_int_var(0, H, f"depart_{j}_{o}")
                cm.departure[(j, o)] = d
                m.add(d >= cm.start[(j, o)] + job.operations[o].processing)
        for o in range(1, n):
            prev_end = cm.start[(j, o - 1)] + job.operations[o - 1].processing
            arrival = cm.departure[(j, o - 1)] if p.blocking else prev_end
            for mach, lit in cm.assign[(j, o)].items():
                ready = cm.start[(j, o)] - p.station(mach).setup
                if p.blocking:
                    m.add(ready == arrival).only_enforce_if(lit)
                else:
                    m.add(ready >= arrival).only_enforce_if(lit)


def moves(cm: TransportCpModel) -> None:
    """Each move of a job's chain: pick-up and drop-off, at least the loaded travel of the
    stations chosen, after the operation it leaves, before the set-up of the one it
    serves; and the robot moves that make it (direct, or via a buffer where offered)."""
    p, m, H = cm.problem, cm.model, cm.horizon
    if not p.has_transport:
        return
    for j, specs in enumerate(cm.moves):
        job = p.jobs[j]
        n = len(job.operations)
        for spec in specs:
            k = spec.index
            key = spec.key
            a = m.new_int_var(0, H, f"pick_{j}_{k}")
            b = m.new_int_var(0, H, f"drop_{j}_{k}")
            cm.pickup[key], cm.dropoff[key] = a, b
            cm.move_interval[key] = sized_interval(cm, a, b, None, f"move_{j}_{k}")
            least = min(p.loaded_time(x, y) for x in spec.origins for y in spec.destinations)
            m.add(b - a >= least)
            for x in spec.origins:
                for y in spec.destinations:
                    t = p.loaded_time(x, y)
                    if t > least:
                        enf = cm.station_literals(spec, "origin", x) + cm.station_literals(spec, "dest", y)
                        m.add(b - a >= t).only_enforce_if(enf)
            if k < n:  # brings the job to op k: set-up then processing after arrival
                for mach, lit in cm.assign[(j, k)].items():
                    m.add(cm.start[(j, k)] - p.station(mach).setup >= b).only_enforce_if(lit)
            if spec.origin_op is not None:  # picks the job up after the op there ends
                o = spec.origin_op
                m.add(a >= cm.start[(j, o)] + job.operations[o].processing)
            _add_slots(cm, spec, cm.buffer_visits and buffer_visits_allowed(p, spec) and bool(_visit_buffers(cm, spec)))


def buffers(cm: TransportCpModel) -> None:
    """Jobs resting in a buffer, from the drop-off of the leg in to the pick-up of the leg
    out, within the buffer's capacity."""
    stays: dict[str, list[cp_model.IntervalVar]] = defaultdict(list)
    for (j, k, buf), v in cm.visit.items():
        lo, hi = cm.slot_dropoff[(j, k, 1, buf)], cm.slot_pickup[(j, k, 2, buf)]
        stays[buf].append(sized_interval(cm, lo, hi, v, f"stay_{j}_{k}_{buf}"))
    for buf, ivs in stays.items():
        cap = cm.problem.station(buf).effective_capacity
        if cap is not None and len(ivs) > cap:
            cm.model.add_cumulative(ivs, [1] * len(ivs), cap)


def machine_no_overlap(cm: TransportCpModel) -> None:
    """Each machine holds one job at a time: its occupancy intervals (non-blocking:
    set-up + processing; blocking: arrival to pick-up) never overlap."""
    p, m = cm.problem, cm.model
    by_machine: dict[str, list[cp_model.IntervalVar]] = defaultdict(list)
    for j, job in enumerate(p.jobs):
        for o, op in enumerate(job.operations):
            key = (j, o)
            cm.occupancy[key] = {}
            for mach in op.machines:
                lo, hi = _occupancy_bounds(cm, j, o, mach)
                if p.blocking:
                    iv = sized_interval(cm, lo, hi, cm.assign[key][mach], f"occ_{j}_{o}_{mach}")
                else:  # [start - setup, end]: fixed length (no set-up when the job stays on)
                    setup = 0 if merged(p, j, o) else p.station(mach).setup
                    iv = m.new_optional_fixed_size_interval_var(
                        lo, op.processing + setup, cm.assign[key][mach], f"occ_{j}_{o}_{mach}"
                    )
                cm.occupancy[key][mach] = iv
                by_machine[mach].append(iv)
    for ivs in by_machine.values():
        if len(ivs) > 1:
            m.add_no_overlap(ivs)


def disruptions(cm: TransportCpModel) -> None:
    """Robot failures and machine breakdowns (the problem module's rules): a
    failed robot picks nothing up at or after its failure; an operation, with the set-up
    of a new stay, is never worked on in a down window of its machine (before it or
    after it, on that machine's literal)."""
    p, m = cm.problem, cm.model
    for r, robot in enumerate(p.robots):
        f = p.failure_time(robot.id)
        if f is None:
            continue
        for sl in cm.slots:
            m.add(cm.slot_pickup[sl.key] <= f - 1).only_enforce_if(cm.carrier[sl.key][r])
    if not p.breakdowns:
        return
    for (j, o), lits in cm.assign.items():
        proc = p.jobs[j].operations[o].processing
        s = cm.start[(j, o)]
        for mach, lit in lits.items():
            setup = 0 if merged(p, j, o) else p.station(mach).setup
            if setup + proc == 0:
                continue
            for a, b in p.downtimes(mach):
                before = m.new_bool_var(f"before_{j}_{o}_{mach}_{a}")
                m.add(s + proc <= a).only_enforce_if([lit, before])
                m.add(s - setup >= b).only_enforce_if([lit, ~before])


def makespan(cm: TransportCpModel) -> None:
    """The objective: the makespan, the end of the last operation or, with
    ``return_to_end``, of the last delivery to an end station (the validator's
    definition); minimised. With robots it is also at least the trivial bound.

    Without robots the trivial bound (longest job, busiest machine) is left out: CP-SAT
    derives both at the root anyway, and any bound on the makespan (a constraint or its
    domain) stops its presolve from rewriting ``makespan == max(ends)`` as precedences
    ``makespan >= end``, which weakens its bound badly (see
    docs/studies/transport-classic.md)."""
    p, m = cm.problem, cm.model
    ends: list[Any] = []
    for j, job in enumerate(p.jobs):
        last = len(job.operations) - 1
        ends.append(cm.start[(j, last)] + job.operations[last].processing)
        if p.has_transport and p.return_to_end:
            ends.append(cm.dropoff[(j, last + 1)])
    cm.makespan = m.new_int_var(0, cm.horizon, "makespan")
    m.add_max_equality(cm.makespan, ends)
    if p.has_transport:
        m.add(cm.makespan >= trivial_lower_bound(p))
    m.minimize(cm.makespan)


def _occupancy_bounds(cm: TransportCpModel, j: int, o: int, machine: str) -> tuple[Any, Any]:
    """(start, end) expressions of op (j, o)'s occupancy of ``machine``."""
    p = cm.problem
    job = p.jobs[j]
    setup = p.station(machine).setup
    s = cm.start[(j, o)]
    proc = job.operations[o].processing
    stays = merged(p, j, o)  # continues on the machine of op o - 1: no set-up, no arrival
    if not p.blocking:
        return (s if stays else s - setup), s + proc
    n = len(job.operations)
    if p.has_transport:
        arrival: Any = s if stays else cm.dropoff[(j, o)]
        departure: Any = cm.pickup[(j, o + 1)] if (j, o + 1) in cm.pickup else s + proc
    else:
        arrival = s - setup  # the validator's rule: a job arrives when its set-up begins
        departure = cm.departure[(j, o)] if o < n - 1 else s + proc
    return arrival, departure


def buffer_visits_allowed(problem: TransportProblem, spec: MoveSpec) -> bool:
    """Buffer visits are offered between two operations (not from the start station nor
    to the end station: trays hold any number of jobs, so resting there is free)."""
    return bool(problem.buffers) and spec.origin_op is not None and spec.dest_op is not None


def _visit_buffers(cm: TransportCpModel, spec: MoveSpec) -> list[str]:
    """The buffers transition ``spec`` may visit: all, or those of ``cm.visits_only``."""
    ids = [b.id for b in cm.problem.buffers]
    if cm.visits_only is None:
        return ids
    return [b for b in ids if (spec.job, spec.dest_op, b) in cm.visits_only]


def _add_slots(cm: TransportCpModel, spec: MoveSpec, with_buffers: bool) -> None:
    """The robot moves of transition ``spec``: the direct move, or via one buffer."""
    p, m, H = cm.problem, cm.model, cm.horizon
    key = spec.key
    direct = Slot(spec.job, spec.index, 0, None, spec.origin_op, spec.dest_op, spec.origins, spec.destinations)
    cm.slots.append(direct)
    if not with_buffers:  # the transition's own variables are the move's
        cm.slot_pickup[direct.key], cm.slot_dropoff[direct.key] = cm.pickup[key], cm.dropoff[key]
        cm.slot_interval[direct.key] = cm.move_interval[key]
        return
    tp, td = cm.pickup[key], cm.dropoff[key]
    options = [m.new_bool_var(f"direct_{key[0]}_{key[1]}")]
    legs: list[tuple[Slot, Any]] = [(direct, options[0])]
    allowed = _visit_buffers(cm, spec)
    for buf_id in allowed:
        v = m.new_bool_var(f"visit_{key[0]}_{key[1]}_{buf_id}")
        cm.visit[(key[0], key[1], buf_id)] = v
        options.append(v)
        to_b = Slot(spec.job, spec.index, 1, buf_id, spec.origin_op, None, spec.origins, (buf_id,))
        from_b = Slot(spec.job, spec.index, 2, buf_id, None, spec.dest_op, (buf_id,), spec.destinations)
        cm.slots.extend([to_b, from_b])
        legs += [(to_b, v), (from_b, v)]
    m.add_exactly_one(options)
    for sl, lit in legs:
        k = sl.key
        a = m.new_int_var(0, H, f"spick_{k}")
        b = m.new_int_var(0, H, f"sdrop_{k}")
        cm.slot_pickup[k], cm.slot_dropoff[k], cm.present[k] = a, b, lit
        cm.slot_interval[k] = sized_interval(cm, a, b, lit, f"slot_{k}")
        for x in sl.origins:
            for y in sl.destinations:
                enf = [lit, *(cm.station_literals(sl, "origin", x) or []), *(cm.station_literals(sl, "dest", y) or [])]
                m.add(b - a >= p.loaded_time(x, y)).only_enforce_if(enf)
        if sl.leg in (0, 1):
            m.add(a == tp).only_enforce_if(lit)
        if sl.leg in (0, 2):
            m.add(b == td).only_enforce_if(lit)
    for buf_id in allowed:  # the job rests in the buffer between the two legs
        k1, k2 = (key[0], key[1], 1, buf_id), (key[0], key[1], 2, buf_id)
        m.add(cm.slot_pickup[k2] >= cm.slot_dropoff[k1]).only_enforce_if(cm.present[k1])
