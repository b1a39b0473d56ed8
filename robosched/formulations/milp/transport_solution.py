"""The solution side of the transport MILP: a schedule as a complete MIP start, and the
solver's values back as a schedule.

Why apart from the model: both directions read only the index structures ``build()``
keeps in ``m._meta``, and must change together.
"""

from __future__ import annotations

from collections import defaultdict
from itertools import pairwise
from typing import Any

import pyomo.environ as pyo

from robosched.analysis.transport import trivial_lower_bound
from robosched.problems.schedule import Move, OperationRun, Schedule
from robosched.problems.transport import TransportProblem


def set_start(m: pyo.ConcreteModel, schedule: Schedule) -> str:
    """Set *every* variable from ``schedule`` (a complete MIP start); "" or why not."""
    meta = m._meta
    p: TransportProblem = meta["problem"]
    jidx = {job.id: j for j, job in enumerate(p.jobs)}
    ridx = {r.id: i for i, r in enumerate(p.robots)}
    try:
        machine_of: dict[tuple[int, int], str] = {}
        for run in schedule.operations:
            key = (jidx[run.job], run.operation)
            machine_of[key] = run.machine
            m.S[key].set_value(run.start)
        for j, o, mach in m.x:
            m.x[j, o, mach].set_value(int(machine_of[(j, o)] == mach))
        for j, o in meta["dep"]:
            m.D[j, o].set_value(m.S[j, o + 1].value - p.station(machine_of[(j, o + 1)]).setup)
        per_job: dict[int, list[Move]] = defaultdict(list)
        for mv in schedule.moves:
            per_job[jidx[mv.job]].append(mv)
        robot_of: dict[Any, int] = {}
        seq: dict[int, list[tuple[int, int, Any]]] = defaultdict(list)
        for j, specs in enumerate(meta["moves"]):
            got = sorted(per_job.get(j, []), key=lambda mv: (mv.start, mv.end))
            if len(got) != len(specs):
                return f"warm start not usable: job {p.jobs[j].id} has {len(got)} moves, the model expects {len(specs)}"
            for s, mv in zip(specs, got):
                m.P[s.key].set_value(mv.start)
                m.Q[s.key].set_value(mv.end)
                robot_of[s.key] = ridx[mv.robot]
                seq[ridx[mv.robot]].append((mv.start, mv.end, s.key))
    except (KeyError, ValueError) as exc:
        return f"warm start not usable: {exc}"
    for key in m.P:
        for r in range(len(p.robots)):
            m.w[key, r].set_value(int(robot_of[key] == r))
            m.first[r, key].set_value(0)
            m.last[r, key].set_value(0)
    on = set()
    for r, items in seq.items():
        order = [k for _, _, k in sorted(items)]
        m.first[r, order[0]].set_value(1)
        m.last[r, order[-1]].set_value(1)
        on.update(pairwise(order))
    for a, b in meta["arcs"]:
        m.succ[a, b].set_value(int((a, b) in on))
    for ja, oa, jb, ob, mach in meta["uidx"]:
        m.u[ja, oa, jb, ob, mach].set_value(int(m.S[ja, oa].value <= m.S[jb, ob].value))
    for tag, j, k in meta["touch_def"]:
        conds = meta["touch_def"][(tag, j, k)]
        m.touch[tag, j, k].set_value(int(any(all(round(t.value) == 1 for t in cc) for cc in conds)))
    for a, b in meta["pairs"]:
        m.v[a[0], a[1], b[0], b[1]].set_value(int(m.P[a].value <= m.P[b].value))
    ends = [pyo.value(m.S[j, len(job.operations) - 1]) + job.operations[-1].processing for j, job in enumerate(p.jobs)]
    if p.has_transport and p.return_to_end:
        ends += [m.Q[j, len(job.operations)].value for j, job in enumerate(p.jobs)]
    m.makespan.set_value(max([*ends, trivial_lower_bound(p)]))
    return ""


def extract(m: pyo.ConcreteModel) -> Schedule:
    """The loaded solution as a Schedule (times rounded to the integers they are)."""
    meta = m._meta
    p: TransportProblem = meta["problem"]
    ops = []
    machine_of = {}
    for j, o in m.S:
        mach = max(p.jobs[j].operations[o].machines, key=lambda mm: m.x[j, o, mm].value or 0)
        st = round(m.S[j, o].value)
        machine_of[(j, o)] = mach
        ops.append(OperationRun(p.jobs[j].id, o, mach, st, st + p.jobs[j].operations[o].processing))
    moves = []
    for s in meta["specs"]:
        job = p.jobs[s.job]
        origin = job.start if s.origin_op is None else machine_of[(s.job, s.origin_op)]
        dest = job.end if s.dest_op is None else machine_of[(s.job, s.dest_op)]
        r = max(range(len(p.robots)), key=lambda rr: m.w[s.key, rr].value or 0)
        moves.append(Move(p.robots[r].id, job.id, str(origin), str(dest), round(m.P[s.key].value), round(m.Q[s.key].value)))
    ops.sort(key=lambda r: (r.start, r.job, r.operation))
    moves.sort(key=lambda mv: (mv.start, mv.robot))
    return Schedule(operations=tuple(ops), moves=tuple(moves), metadata={"method": "milp"})


__all__ = ["extract", "set_start"]
