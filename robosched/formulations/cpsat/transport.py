"""CP-SAT model of the transport kind: a (flexible) job shop whose jobs robots carry.

Why this shape: each operation is a fixed-size master interval with one presence literal
per eligible machine (the OR-Tools flexible job-shop pattern); each machine's *occupancy*
(non-blocking: ``[start - setup, end]``; blocking: from the job's arrival to its pick-up)
is an optional interval in that machine's ``NoOverlap``. With robots, every job has a fixed
chain of moves (see :mod:`robosched.formulations.transport_chain`); a move is an interval
``[pick-up, drop-off]`` at least as long as the loaded travel, with one literal per robot.
Each robot's moves form an ``AddCircuit`` through a depot node (its start station) whose
arc literals carry the sequence-dependent empty travel, so a schedule fixes every literal
and a warm start becomes a *complete* hint. Zones are a ``NoOverlap`` over the moves that
touch them (a robot's own moves never overlap, so only other robots' moves are affected);
move conflicts are pairwise ``NoOverlap``.

Buffers: with ``buffers=True`` a job may rest in one buffer between two consecutive
operations (an optional pair of moves instead of the direct one, the stay in a
``Cumulative`` of the buffer's capacity). Off by default: on the IFAC cell (ifac-fixed,
1 thread, 30 s, hinted with the no-buffer optimum 425) the first solution came after 17 s
and nothing better than 425 was found; the model has ~4x the robot-circuit nodes.
Either way, where an instance has buffers the model is a restriction, so the result is
``optimal`` only when it meets a bound valid for the instance itself (robot-free
relaxation and robot workload, :mod:`robosched.formulations.cpsat.transport_relax`, added
as a redundant constraint by :func:`solve`).

Warm start: the default hint is the always-feasible serial plan
(:func:`~robosched.formulations.transport_chain.serial_schedule`); with blocking, CP-SAT
alone may find no schedule at all in 20 s on the IFAC cell. A classic job shop (no robots,
no blocking) gets no default hint: there it only slows CP-SAT down (:func:`needs_serial_hint`).

Custom formulations::

    cm = build(problem)                          # every variable is in cm
    cm.model.add(cm.start[(0, 0)] >= 20)         # job 0 may not start before 20
    result = solve_model(cm, time_limit=10)      # or change cm.model's objective first
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from ortools.sat.python import cp_model, cp_model_helper

from robosched import progress
from robosched.contract import CUSTOM, enforce
from robosched.formulations.cpsat.run import is_maximization, model_fingerprint
from robosched.formulations.cpsat.run import run as run_cpsat
from robosched.formulations.cpsat.transport_relax import instance_lower_bound, relaxation_helps
from robosched.formulations.transport_chain import (
    MoveSpec,
    handover_gap,
    job_moves,
    merged,
    restriction,
    serial_schedule,
    shared_machines,
    trivial_lower_bound,
)
from robosched.problems.schedule import Move, OperationRun, Schedule
from robosched.problems.transport import TransportProblem
from robosched.result import Result, Status, TracePoint
from robosched.threads import resolve_threads
from robosched.validate import objective_value, validate

OpKey = tuple[int, int]  # (job index, operation index)
MoveKey = tuple[int, int]  # (job index, move index)

DEPOT = 0
#: the most (pairs of moves of different jobs) x robots for which :func:`_robot_pairs` is
#: added: Bilge-Ulusoy with the return trip has at most 28 moves (about 700 on 2 robots)
ROBOT_PAIRS_MAX = 20_000
SlotKey = tuple[int, int, int, str]  # (job, transition, leg, buffer or "")


@dataclass(frozen=True, slots=True)
class Slot:
    """One move a robot may make for a job's transition: the direct move (leg 0), or the
    legs to (1) and from (2) a buffer. Same attributes as :class:`MoveSpec`, so station
    literals and travel rules treat both alike."""

    job: int
    index: int
    leg: int
    buffer: str | None
    origin_op: int | None
    dest_op: int | None
    origins: tuple[str, ...]
    destinations: tuple[str, ...]

    @property
    def key(self) -> SlotKey:
        return (self.job, self.index, self.leg, self.buffer or "")


def _follows(s1: Slot, s2: Slot) -> bool:
    """Whether a robot may make ``s2`` right after ``s1`` (a job's moves happen in order)."""
    if s1.job != s2.job:
        return True
    if (s2.index, s2.leg) <= (s1.index, s1.leg):
        return False
    if s1.index == s2.index:  # the same transition: only to-buffer then from the same buffer
        return s1.leg == 1 and s2.leg == 2 and s1.buffer == s2.buffer
    return True


@dataclass
class TransportCpModel:
    """The CP-SAT model and every variable, keyed by job / operation / move / robot index."""

    problem: TransportProblem
    model: cp_model.CpModel
    horizon: int
    start: dict[OpKey, cp_model.IntVar] = field(default_factory=dict)  # processing start
    assign: dict[OpKey, dict[str, cp_model.IntVar]] = field(default_factory=dict)  # machine literals
    op_interval: dict[OpKey, cp_model.IntervalVar] = field(default_factory=dict)
    occupancy: dict[OpKey, dict[str, cp_model.IntervalVar]] = field(default_factory=dict)
    departure: dict[OpKey, cp_model.IntVar] = field(default_factory=dict)  # blocking without robots
    moves: list[list[MoveSpec]] = field(default_factory=list)
    pickup: dict[MoveKey, cp_model.IntVar] = field(default_factory=dict)
    dropoff: dict[MoveKey, cp_model.IntVar] = field(default_factory=dict)
    move_interval: dict[MoveKey, cp_model.IntervalVar] = field(default_factory=dict)
    # the moves robots make: one direct slot per transition, plus buffer legs where allowed
    slots: list[Slot] = field(default_factory=list)
    slot_pickup: dict[SlotKey, cp_model.IntVar] = field(default_factory=dict)
    slot_dropoff: dict[SlotKey, cp_model.IntVar] = field(default_factory=dict)
    slot_interval: dict[SlotKey, cp_model.IntervalVar] = field(default_factory=dict)
    present: dict[SlotKey, cp_model.IntVar] = field(default_factory=dict)  # optional slots only
    visit: dict[tuple[int, int, str], cp_model.IntVar] = field(default_factory=dict)  # (job, transition, buffer)
    carrier: dict[SlotKey, dict[int, cp_model.IntVar]] = field(default_factory=dict)  # robot literals
    robot_interval: dict[SlotKey, dict[int, cp_model.IntervalVar]] = field(default_factory=dict)
    # per robot: node index of each slot (depot = 0), arcs (tail, head) -> literal, "unused" literal
    node: dict[SlotKey, int] = field(default_factory=dict)
    arcs: dict[int, dict[tuple[int, int], cp_model.IntVar]] = field(default_factory=dict)
    unused: dict[int, cp_model.IntVar] = field(default_factory=dict)
    # (same robot, first before second, first slot, second slot): the literals of _robot_pairs
    pair_orders: list[tuple[cp_model.IntVar, cp_model.IntVar, SlotKey, SlotKey]] = field(default_factory=list)
    # derived booleans: a move touches a zone / matches a conflict pattern (only where not fixed)
    zone_touch: dict[tuple[str, SlotKey], cp_model.IntVar] = field(default_factory=dict)
    pattern_match: dict[tuple[tuple[str, str], SlotKey], cp_model.IntVar] = field(default_factory=dict)
    # how derived booleans are defined, in creation order: (var, "and"|"or", literals)
    derived: list[tuple[cp_model.IntVar, str, list[Any]]] = field(default_factory=list)
    # size variables of variable-length intervals: (size, start expression, end expression)
    sizes: list[tuple[cp_model.IntVar, Any, Any]] = field(default_factory=list)
    makespan: cp_model.IntVar | None = None
    buffer_visits: bool = False  # built with optional buffer visits
    # what build() left: the objective (text, floating-point?) and the constraint count,
    # so that a solve can tell a user-replaced objective and added constraints
    built_objective: tuple[str, bool] | None = None
    built_constraints: int = 0
    # build()'s model (run.model_fingerprint): rows, variables or domains added after it
    # make an infeasibility proof one within the internal horizon only
    built_fingerprint: str = ""

    def keep_as_built(self) -> None:
        """Count the model as it is now as build()'s (for rows robosched itself adds)."""
        self.built_constraints = len(self.model.proto.constraints)
        self.built_fingerprint = model_fingerprint(self.model)

    def changed(self) -> bool:
        """Whether the model has rows, variables or domains build() did not make."""
        return bool(self.built_fingerprint) and model_fingerprint(self.model) != self.built_fingerprint

    def objective_replaced(self) -> bool:
        """Whether the model's objective is no longer the makespan build() set."""
        return self.built_objective is None or _objective_signature(self.model) != self.built_objective

    # ------------------------------------------------------------------ helpers
    def station_literals(self, spec: MoveSpec | Slot, end: str, station: str) -> list[cp_model.IntVar] | None:
        """Literals meaning "the move's origin (end='origin') / destination is ``station``":
        ``[]`` when that is certain, ``None`` when impossible."""
        op = spec.origin_op if end == "origin" else spec.dest_op
        candidates = spec.origins if end == "origin" else spec.destinations
        if station not in candidates:
            return None
        if op is None or len(candidates) == 1:
            return []
        return [self.assign[(spec.job, op)][station]]


def _objective_signature(model: cp_model.CpModel) -> tuple[str, bool]:
    proto = model.proto
    fp = proto.has_floating_point_objective()
    return (str(proto.floating_point_objective) if fp else str(proto.objective)), fp


def _interval(cm: TransportCpModel, lo: Any, hi: Any, presence: Any, name: str) -> cp_model.IntervalVar:
    """An interval [lo, hi] of variable length (CP-SAT wants the size as one variable)."""
    size = cm.model.new_int_var(0, cm.horizon, f"{name}_size")
    cm.sizes.append((size, lo, hi))
    if presence is None:
        return cm.model.new_interval_var(lo, size, hi, name)
    return cm.model.new_optional_interval_var(lo, size, hi, presence, name)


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


def build(problem: TransportProblem, *, buffers: bool = False, robot_workload: bool = False) -> TransportCpModel:
    """The CP-SAT model with makespan minimisation set; add constraints before solving.

    ``buffers``: let a job rest in one buffer between two consecutive operations (an
    optional pair of moves machine -> buffer -> machine instead of the direct move).
    The model is the constraint families of :data:`CONSTRAINT_FAMILIES`, in that order;
    ``robot_workload=True`` adds the redundant :func:`_robot_workload` (off by default:
    measured in its docstring)."""
    cm = TransportCpModel(problem, cp_model.CpModel(), problem.horizon())
    cm.buffer_visits = buffers and problem.has_transport and bool(problem.buffers)
    cm.moves = job_moves(problem)
    for family in CONSTRAINT_FAMILIES:
        family(cm)
    if robot_workload:
        _robot_workload(cm)
    cm.built_objective = _objective_signature(cm.model)
    cm.keep_as_built()
    return cm


def _operations(cm: TransportCpModel) -> None:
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


def _job_flow(cm: TransportCpModel) -> None:
    """A job's operations in order: one that stays on its machine follows at once; the
    models never choose one machine for consecutive operations (a restriction, see
    :mod:`~robosched.formulations.transport_chain`); without robots the job reaches its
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


def _moves(cm: TransportCpModel) -> None:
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
            cm.move_interval[key] = _interval(cm, a, b, None, f"move_{j}_{k}")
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
            _add_slots(cm, spec, cm.buffer_visits and buffer_visits_allowed(p, spec))


def _buffers(cm: TransportCpModel) -> None:
    """Jobs resting in a buffer, from the drop-off of the leg in to the pick-up of the leg
    out, within the buffer's capacity."""
    stays: dict[str, list[cp_model.IntervalVar]] = defaultdict(list)
    for (j, k, buf), v in cm.visit.items():
        lo, hi = cm.slot_dropoff[(j, k, 1, buf)], cm.slot_pickup[(j, k, 2, buf)]
        stays[buf].append(_interval(cm, lo, hi, v, f"stay_{j}_{k}_{buf}"))
    for buf, ivs in stays.items():
        cap = cm.problem.station(buf).effective_capacity
        if cap is not None and len(ivs) > cap:
            cm.model.add_cumulative(ivs, [1] * len(ivs), cap)


def _machine_no_overlap(cm: TransportCpModel) -> None:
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
                    iv = _interval(cm, lo, hi, cm.assign[key][mach], f"occ_{j}_{o}_{mach}")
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


def _robot_assignment(cm: TransportCpModel) -> None:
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
        cm.robot_interval[key] = {r: _interval(cm, a, b, lit, f"rmove_{key}_{r}") for r, lit in lits.items()}
    if len(robots) > 1:
        m.add_cumulative([cm.slot_interval[sl.key] for sl in slots], [1] * len(slots), len(robots))


def interchangeable_robots(problem: TransportProblem) -> list[list[int]]:
    """Groups (two or more, by index) of robots that no schedule can tell apart: the same
    start station and the same failure time (none, or equal). Swapping two of them in a
    valid schedule gives a valid schedule with the same makespan; robots are otherwise
    alike (one travel matrix; zones and move conflicts name stations, not robots)."""
    groups: dict[tuple[str, int | None], list[int]] = {}
    for i, r in enumerate(problem.robots):
        groups.setdefault((r.start, problem.failure_time(r.id)), []).append(i)
    return [g for g in groups.values() if len(g) > 1]


def _anchor_slot(cm: TransportCpModel) -> Slot | None:
    """The move that symmetry breaking places: the first job's first move, never optional."""
    slot = next((sl for sl in cm.slots if sl.leg == 0), None)
    return slot if slot is not None and slot.key not in cm.present else None


def break_robot_symmetry(cm: TransportCpModel) -> bool:
    """Add: of each group of :func:`interchangeable_robots`, only the group's first robot
    may make the first job's first move. Valid for the instance (relabel two robots of a
    group in any schedule), not for a model the caller has tied to robots (a move pinned
    to a robot), which is why :func:`build` leaves it out and :func:`solve` adds it; a
    hint must be relabelled to match (:func:`canonical_robots`). Returns whether anything
    was added.

    Why: CP-SAT's own symmetry detection finds none in this model (its log on
    Bilge-Ulusoy: no generators), and two identical robots double the assignments a
    proof by exhaustion must close. This replaces a stronger form kept in :func:`build`
    before: "the first move goes to robot 0" whenever the robots shared a start, which
    ignored failures (EX12 with V1 failing at 0 was reported infeasible)."""
    anchor = _anchor_slot(cm)
    groups = interchangeable_robots(cm.problem) if cm.problem.has_transport else []
    if anchor is None or not groups:
        return False
    for group in groups:
        for r in group[1:]:
            cm.model.add(cm.carrier[anchor.key][r] == 0)
    return True


def canonical_robots(cm: TransportCpModel, schedule: Schedule) -> Schedule:
    """``schedule`` with interchangeable robots relabelled so that it satisfies
    :func:`break_robot_symmetry` (the robot of the first job's first move, where it is
    not its group's first, swaps names with that one); otherwise ``schedule`` itself."""
    p = cm.problem
    anchor = _anchor_slot(cm)
    if anchor is None or not schedule.moves:
        return schedule
    job_id = p.jobs[anchor.job].id
    first = min((mv for mv in schedule.moves if mv.job == job_id), key=lambda mv: (mv.start, mv.end), default=None)
    if first is None:
        return schedule
    r = next((i for i, robot in enumerate(p.robots) if robot.id == first.robot), None)  # None: unknown, add_hint says so
    for group in interchangeable_robots(p):
        if r in group[1:]:
            a, b = first.robot, p.robots[group[0]].id
            swap = {a: b, b: a}
            moves = tuple(replace(mv, robot=swap.get(mv.robot, mv.robot)) for mv in schedule.moves)
            return replace(schedule, moves=moves)
    return schedule


def _robot_travel(cm: TransportCpModel) -> None:
    """Each robot makes one move at a time, in a route from its start station (a circuit
    through a depot node) whose arcs carry the sequence-dependent empty travel."""
    p, m = cm.problem, cm.model
    if not p.has_transport:
        return
    slots = cm.slots
    for r, robot in enumerate(p.robots):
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
                if s1 is s2 or not _follows(s1, s2):
                    continue
                lit = m.new_bool_var(f"arc_{r}_{cm.node[s1.key]}_{cm.node[s2.key]}")
                arcs[(cm.node[s1.key], cm.node[s2.key])] = lit
                _travel(cm, lit, s1, None, s2)
        m.add_circuit([(u, v, lit) for (u, v), lit in arcs.items()])
        cm.arcs[r] = {k: v for k, v in arcs.items() if k[0] != k[1]}


def _robot_pairs(cm: TransportCpModel) -> None:
    """Redundant: two moves of different jobs on one robot are ordered, with the empty
    drive (:func:`~robosched.formulations.transport_chain.handover_gap`, least over the
    stations the moves may use) between them. Per pair one "same robot" literal (it forces
    equal robot literals) and one order literal. Direct moves only: with buffer visits a
    direct move is optional (the pair counts when both are made), and the legs to and
    from buffers are left to the circuit (they would make the IFAC cell's model 2.3x
    larger).

    Why: the robots' circuits say the same for consecutive moves only, and the drive to a
    later move follows from the chain through every move in between, which the search
    sees only once the whole route is fixed. The pairwise form is the classic disjunctive
    one: each order decided at once pushes the two moves' times. Measured (issue 12,
    Bilge-Ulusoy with the return trip, all 40, 60 s, 2 threads, seed 0,
    benchmarks/README.md): 35 proven against 26 without it (EX21, EX24, EX34, EX54, EX61,
    EX64, EX72, EX73, EX84 newly, in 7-50 s), mean gap 3.5% against 8.0%, no schedule
    worse. Left out above :data:`ROBOT_PAIRS_MAX` pairs x robots (the family grows with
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
        g12 = min(handover_gap(p, x, y, False) for x in s1.destinations for y in s2.origins)
        g21 = min(handover_gap(p, x, y, False) for x in s2.destinations for y in s1.origins)
        m.add(cm.slot_pickup[s2.key] >= cm.slot_dropoff[s1.key] + g12).only_enforce_if([same, first, *made])
        m.add(cm.slot_pickup[s1.key] >= cm.slot_dropoff[s2.key] + g21).only_enforce_if([same, ~first, *made])


def _zones(cm: TransportCpModel) -> None:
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


def _move_conflicts(cm: TransportCpModel) -> None:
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


def _disruptions(cm: TransportCpModel) -> None:
    """Robot failures and machine breakdowns (issue 14; the problem module's rules): a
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


def _makespan(cm: TransportCpModel) -> None:
    """The objective: the makespan, the end of the last operation or, with
    ``return_to_end``, of the last delivery to an end station (the validator's
    definition); minimised. With robots it is also at least the trivial bound.

    Without robots the trivial bound (longest job, busiest machine) is left out: CP-SAT
    derives both at the root anyway, and any bound on the makespan (a constraint or its
    domain) stops its presolve from rewriting ``makespan == max(ends)`` as precedences
    ``makespan >= end``, which weakens its bound badly (abz5, 1 thread, 2 s: 894 against
    1052; la16 proven in 0.6 s only without it)."""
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


def _robot_workload(cm: TransportCpModel) -> None:
    """Redundant, per robot: the makespan is at least the robot's busy time, i.e. its
    empty drive from its start, the loaded and empty travel of its moves (an arc between
    two moves of one job also waits for the operations in between), plus the set-up and
    processing its job still needs after its last drop-off.

    Why: CP-SAT's LP then sees the robots' workload on the circuit's arc literals, so the
    bound can move as the search fixes arcs (the static form of this bound,
    :func:`~robosched.formulations.cpsat.transport_relax.robot_bound`, is the bound that
    stays at 92 on Bilge-Ulusoy EX41). Constants only (least loaded / empty times over the
    stations a move may use), so it is valid for every schedule of the model. A first
    drive also waits for the job's earlier operations and moves, a last drop-off is
    followed by the job's remaining set-ups, processing and moves.

    Not in :data:`CONSTRAINT_FAMILIES` (opt-in: ``build(..., robot_workload=True)``,
    ``solve(..., robot_workload=True)``). Measured (issue 12, Bilge-Ulusoy without the
    return trip, 60 s, 2 threads, seed 0, another benchmark on the second core; two runs
    each, benchmarks/results/transport_bilge_ulusoy_open_no-return_2t{,_workload}{,_run1}.csv):
    on the 5 open instances the bound rises a little and steadily (EX41 92 -> 94, EX44
    101 -> 102, EX71 92 -> 94; EX74 106 and EX104 136 unchanged), none closes; makespans
    move within the run-to-run noise (EX41 112 -> 112-113, EX44 121-124 -> 124, EX71 116-117
    -> 114-115, EX104 157-159 -> 157) except EX74, worse in every run (128-129 ->
    130-135). The 5 proven samples (EX11, EX24, EX34, EX62, EX83) stay proven; times vary
    as much between two default runs (EX24 38 s / 30 s) as with it (57 s / 23 s)."""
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
        t = min(p.empty_time(rb.start, job.start) for rb in p.robots)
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


# The model, one function per constraint family, in the order build() adds them (as
# PyJobShop's ortools Constraints): later families use the variables of earlier ones.
CONSTRAINT_FAMILIES: tuple[Callable[[TransportCpModel], None], ...] = (
    _operations,
    _job_flow,
    _moves,
    _buffers,
    _machine_no_overlap,
    _robot_assignment,
    _robot_travel,
    _robot_pairs,
    _zones,
    _move_conflicts,
    _disruptions,
    _makespan,
)


def buffer_visits_allowed(problem: TransportProblem, spec: MoveSpec) -> bool:
    """Buffer visits are offered between two operations (not from the start station nor
    to the end station: trays hold any number of jobs, so resting there is free)."""
    return bool(problem.buffers) and spec.origin_op is not None and spec.dest_op is not None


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
    for buf in p.buffers:
        v = m.new_bool_var(f"visit_{key[0]}_{key[1]}_{buf.id}")
        cm.visit[(key[0], key[1], buf.id)] = v
        options.append(v)
        to_b = Slot(spec.job, spec.index, 1, buf.id, spec.origin_op, None, spec.origins, (buf.id,))
        from_b = Slot(spec.job, spec.index, 2, buf.id, None, spec.dest_op, (buf.id,), spec.destinations)
        cm.slots.extend([to_b, from_b])
        legs += [(to_b, v), (from_b, v)]
    m.add_exactly_one(options)
    for sl, lit in legs:
        k = sl.key
        a = m.new_int_var(0, H, f"spick_{k}")
        b = m.new_int_var(0, H, f"sdrop_{k}")
        cm.slot_pickup[k], cm.slot_dropoff[k], cm.present[k] = a, b, lit
        cm.slot_interval[k] = _interval(cm, a, b, lit, f"slot_{k}")
        for x in sl.origins:
            for y in sl.destinations:
                enf = [lit, *(cm.station_literals(sl, "origin", x) or []), *(cm.station_literals(sl, "dest", y) or [])]
                m.add(b - a >= p.loaded_time(x, y)).only_enforce_if(enf)
        if sl.leg in (0, 1):
            m.add(a == tp).only_enforce_if(lit)
        if sl.leg in (0, 2):
            m.add(b == td).only_enforce_if(lit)
    for buf in p.buffers:  # the job rests in the buffer between the two legs
        k1, k2 = (key[0], key[1], 1, buf.id), (key[0], key[1], 2, buf.id)
        m.add(cm.slot_pickup[k2] >= cm.slot_dropoff[k1]).only_enforce_if(cm.present[k1])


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
    return _interval(cm, a, e, b, f"{name}_iv_{label}")


def _matching(cm: TransportCpModel, slots: list[Slot], pattern: tuple[str, str]) -> list[tuple[SlotKey, cp_model.IntervalVar]]:
    out = []
    for sl in slots:
        iv = _conditional_interval(cm, sl, [pattern], cm.pattern_match, pattern, f"conf_{pattern[0]}_{pattern[1]}")
        if iv is not None:
            out.append((sl.key, iv))
    return out


# ---------------------------------------------------------------------- warm start
def schedule_values(
    cm: TransportCpModel, schedule: Schedule, made_out: dict[SlotKey, Move] | None = None,
) -> dict[int, int]:
    """Every model variable's value in ``schedule``, keyed by variable index: a complete
    hint (raises KeyError/ValueError if the schedule does not fit the model's structure,
    e.g. a buffer visit the model does not offer, or a missing move). ``made_out``, if
    given, receives which schedule move each robot slot is (to fix a prefix: issue 14)."""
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
    robot_moves: dict[int, list[tuple[int, int, SlotKey]]] = defaultdict(list)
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
            robot_moves[r].append((mv.start, mv.end, k))
    for r in range(len(p.robots)):
        seq = [key for _, _, key in sorted(robot_moves.get(r, []))]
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
    for index, v in sorted(vals.items()):
        cm.model.add_hint(cm.model.get_int_var_from_proto_index(index), v)
    return ""


# ---------------------------------------------------------------------- solving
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
    for sl in cm.slots:
        k = sl.key
        if k in cm.present and not solver.boolean_value(cm.present[k]):
            continue
        job = p.jobs[sl.job]
        origin = (sl.buffer if sl.leg == 2 else job.start) if sl.origin_op is None else machine_of[(job.id, sl.origin_op)]
        dest = (sl.buffer if sl.leg == 1 else job.end) if sl.dest_op is None else machine_of[(job.id, sl.dest_op)]
        r = next(rr for rr, lit in cm.carrier[k].items() if solver.boolean_value(lit))
        moves.append(
            Move(p.robots[r].id, job.id, str(origin), str(dest), solver.value(cm.slot_pickup[k]), solver.value(cm.slot_dropoff[k]))
        )
    ops.sort(key=lambda r: (r.start, r.job, r.operation))
    moves.sort(key=lambda mv: (mv.start, mv.robot))
    return Schedule(operations=tuple(ops), moves=tuple(moves), metadata={"method": "cpsat"})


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


def solve_model(
    cm: TransportCpModel,
    *,
    time_limit: float = 10.0,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    log_callback: Any = None,
    lower_bound: int | None = None,
    **options: Any,
) -> Result:
    """Solve a built (possibly user-modified) model; the status is honest about the bound.

    Runs through :func:`robosched.formulations.cpsat.run.run` (parameters, trace, status;
    ``threads=None``: :func:`robosched.threads.default_threads`). ``lower_bound``: a
    makespan bound valid for the *instance* (e.g. from
    :func:`~robosched.formulations.cpsat.transport_relax.relaxation_bound`); it is added to
    the model as a redundant constraint and is the reported bound where the model is a
    restriction (then a schedule that meets it is still proven optimal).

    A model whose objective was replaced after :func:`build` is reported as solved:
    objective and bound are that objective's, ``metrics["objective_source"] == "custom"``
    and ``metrics["custom_objective_on_schedule"]`` is it evaluated on the schedule.
    """
    from robosched.problems.common import check_time_limit

    time_limit = check_time_limit(time_limit, "time_limit")
    p = cm.problem
    assert cm.makespan is not None
    custom = cm.objective_replaced()
    added = cm.changed()
    instance_lb = trivial_lower_bound(p)
    if lower_bound is not None:
        instance_lb = max(instance_lb, int(lower_bound))
        cm.model.add(cm.makespan >= instance_lb)  # valid for every schedule of the instance
    # (without a lower_bound, the trivial one is not added: see _makespan; it still counts
    # below, where a schedule that meets it is proven optimal)
    out = run_cpsat(cm.model, time_limit=time_limit, seed=seed, threads=threads, log=log, log_callback=log_callback,
              defaults=default_parameters(p, resolve_threads(threads)), options=options, source="cpsat")
    restricted = restriction(p, cm.buffer_visits)
    status, bound, trace, notes = out.status, out.bound, out.trace, [out.message]
    schedule = extract(cm, out.solver) if out.has_solution else None
    metrics: dict[str, Any] = {}
    if out.hint:  # what CP-SAT did with the model's hint (the caller's add_hint)
        metrics["warm_start"] = out.hint
    if custom:
        metrics["objective_source"] = CUSTOM
        if is_maximization(cm.model):
            metrics["objective_sense"] = "maximize"
        if schedule is not None:
            metrics["custom_objective_on_schedule"] = objective_on_values(cm, out.solver)
        notes.append("objective replaced by the user: objective and bound are the model's")
    elif not restricted:  # the instance's bounds are valid for the model too
        if status is not Status.INFEASIBLE:
            bound = float(instance_lb) if bound is None else max(bound, float(instance_lb))
        if out.has_solution and out.objective is not None and out.objective <= bound and status is not Status.OPTIMAL:
            status, notes = Status.OPTIMAL, []  # the schedule meets a valid bound: a proof
    else:  # the model's own bound is not valid for the instance: the instance's is
        bound = float(instance_lb)
        trace = tuple(replace(t, bound=bound) for t in trace)
        if out.has_solution and out.objective is not None:
            status = Status.OPTIMAL if out.objective <= bound else Status.FEASIBLE
            notes = [] if status is Status.OPTIMAL else notes
            if status is Status.FEASIBLE:
                notes.append(f"{restricted}: its optimum is an upper bound only; bound from the robot-free relaxation")
    if status is Status.INFEASIBLE:
        if restricted:
            status = Status.UNKNOWN
            notes = [f"no schedule found in the restricted model ({restricted})"]
        elif added:
            status = Status.UNKNOWN
            notes = [
                f"infeasible within the internal horizon {cm.horizon}: the model has rows, variables or domains "
                "that build() did not make, and that horizon is provably safe for the instance alone, so this is "
                "no proof"
            ]
        else:
            notes = [_infeasibility_reason(p)]
    result = Result("cpsat", status, objective=out.objective, bound=bound, runtime_s=out.runtime_s,
                    schedule=schedule, solver_status=out.solver_status,
                    message="; ".join(x for x in notes if x), trace=trace, metrics=metrics)
    return enforce(p, result)


# Robot-free instances smaller than this are proven in milliseconds either way, and there
# dynamic precedences double CP-SAT's time (ft06, 36 operations: 16 -> 30 ms; la01, 50:
# 124 -> 170 ms); from 10 x 10 on they pay (see default_parameters).
DYNAMIC_PRECEDENCE_MIN_OPERATIONS = 100


def default_parameters(problem: TransportProblem, threads: int = 1) -> dict[str, Any]:
    """CP-SAT parameters the model sets before the caller's options (which override them),
    for a solve on ``threads`` workers.

    With robots: no LP relaxation in the search (``linearization_level=0``). The robots'
    circuits and the enforced travel precedences give an LP that is large and weak (on
    Bilge-Ulusoy EX41 its bound stays at the instance bound, 92, against the optimum 112)
    and costs most of the search: 24k conflicts in 30 s with it. Without it the search
    proves by exhaustion what the LP never bounds. Measured (issue 12, 1 thread, 60 s,
    seed 0; benchmarks/README.md): EX41, EX44 and EX104 without the return trip proven in
    15-22 s (open at 60 s with the LP, 1 or 2 threads), EX14 with the return trip proven
    in 18 s; 10 s runs on generated cells (seed 4242): ifac-random 6 of 6 better (mean
    515 against 1066), bilge-ulusoy-random 6 of 10 proven against 3, none worse.

    With robots and 2 workers: both run the full search (``num_full_subsolvers=2``, the
    ``fixed`` strategy left out: the model sets no search strategy), instead of CP-SAT's
    one full search beside one thread of interleaved LNS. Measured (issue 12, 2 threads,
    seed 0): Bilge-Ulusoy without the return trip at 60 s, EX41, EX44 and EX104 proven in
    12-24 s (open with one full search); 10 s on the generated cells above, ifac-random
    mean 526 against 574 (better on 4 of 6, equal on 1), bilge-ulusoy-random 6 of 10
    proven against 4. Other worker counts keep CP-SAT's own portfolio (not measured).

    Without blocking: dynamic precedences in the ``NoOverlap`` constraints of machines and
    robots (``use_dynamic_precedence_in_disjunctive``): CP-SAT then reasons on "A before
    B" literals it creates during search. Measured (1 thread, benchmarks/README.md,
    issue 12): on 8 classic job shops open at 10 s it was better on every one, ft10 and
    la36 proven in 4 s and 6 s (open without), geometric-mean gap to the optima 3.6%
    instead of 5.9%; on 8 hard Bilge-Ulusoy runs at 60 s, better on 4 (EX71 118 vs 126,
    EX21 with the return trip 119 vs 130), equal on 3, worse on 1 (157 vs 155), no proof
    gained or lost. Not on small robot-free instances
    (:data:`DYNAMIC_PRECEDENCE_MIN_OPERATIONS`), nor with blocking (not measured there).
    A classic job shop keeps its LP: there its bound is what proves optima."""
    params: dict[str, Any] = {}
    if problem.has_transport:
        params["linearization_level"] = 0
        if threads == 2:
            params.update(num_full_subsolvers=2, ignore_subsolvers=["fixed"])
    if problem.blocking:
        return params
    n_ops = sum(len(job.operations) for job in problem.jobs)
    if not problem.has_transport and n_ops < DYNAMIC_PRECEDENCE_MIN_OPERATIONS:
        return params
    return {**params, "use_dynamic_precedence_in_disjunctive": True}


def _infeasibility_reason(p: TransportProblem) -> str:
    if p.blocking:
        return "blocking deadlock: no order of jobs on the machines lets every job move on (proven by CP-SAT)"
    return "proven infeasible by CP-SAT"


def solve(
    problem: TransportProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    **options: Any,
) -> Result:
    """Build, hint from ``warm_start`` (complete hint; default: the serial plan of
    :func:`~robosched.formulations.transport_chain.serial_schedule` where
    :func:`needs_serial_hint`), solve; see :func:`solve_model`. Options
    ``relaxation=False`` and ``buffers=False`` switch off the instance bound and the buffer
    visits; ``robot_workload=True`` adds the redundant per-robot workload constraint
    (:func:`_robot_workload`, off by default); ``robot_symmetry=False`` leaves out
    :func:`break_robot_symmetry` (``metrics["robot_symmetry"]``: "broken", "none" where no
    two robots are alike, "off"); other options are CP-SAT parameters (over
    :func:`default_parameters`).

    Unless ``relaxation=False``, a robot-free relaxation and the robots' workload first give
    a valid lower bound (at most a tenth of the time limit, 2 s at most), added as a
    redundant constraint: it often closes the gap early. It runs only where it can help
    (:func:`~robosched.formulations.cpsat.transport_relax.relaxation_helps`: with robots);
    ``metrics["relaxation"]`` says whether it ran ("ran", "skipped: ...", "off"), and
    ``relaxation_bound`` / ``relaxation_s`` what it gave and cost.

    Option ``return_bound=True`` (off by default; with the return trip only): first spend
    up to a quarter of the time limit on the tails model
    (:func:`~robosched.formulations.cpsat.transport_return.tails_relaxation`), a much
    stronger bound there (``metrics["return_bound"]``), whose schedule, when no usable
    warm start is given, hints everything but the final deliveries
    (``metrics["return_hint"]``); measured in benchmarks/README.md.

    When CP-SAT finds no schedule in time, the hinted schedule (or the serial plan, hinted
    or not) is returned (it is valid): ``source="warm_start"`` for the user's,
    ``"fallback"`` for the serial plan; it is ``optimal`` only when it meets the bound.
    """
    t0 = time.perf_counter()
    lb = None
    bound_metrics: dict[str, Any] = {}
    if not options.pop("relaxation", True):
        bound_metrics["relaxation"] = "off"
    elif not relaxation_helps(problem):
        bound_metrics["relaxation"] = "skipped: no robots and an exact model (the relaxation is the model itself)"
    else:
        lb = instance_lower_bound(problem, time_limit=min(2.0, 0.1 * time_limit), threads=threads, seed=seed)
        bound_metrics.update(relaxation="ran", relaxation_bound=lb, relaxation_s=round(time.perf_counter() - t0, 3))
    tails = None
    if options.pop("return_bound", False) and problem.has_transport and problem.return_to_end:
        # our own small module, imported here because it builds on this one
        from robosched.formulations.cpsat.transport_return import hint_without_returns, tails_relaxation

        t1 = time.perf_counter()
        tails = tails_relaxation(problem, time_limit=0.25 * time_limit, threads=threads, seed=seed)
        lb = tails.bound if lb is None else max(lb, tails.bound)
        bound_metrics.update(return_bound=tails.bound, return_bound_s=round(time.perf_counter() - t1, 3))
    cm = build(problem, buffers=bool(options.pop("buffers", False)),
               robot_workload=bool(options.pop("robot_workload", False)))
    if options.pop("robot_symmetry", True):
        bound_metrics["robot_symmetry"] = "broken" if break_robot_symmetry(cm) else "none"
        cm.keep_as_built()  # ours, not the user's
    else:
        bound_metrics["robot_symmetry"] = "off"
    start = warm_start
    note = add_hint(cm, canonical_robots(cm, warm_start)) if warm_start is not None else "unused"
    if note:  # no usable warm start: the serial plan, always feasible
        start = serial_schedule(problem)
        if tails is not None and tails.schedule is not None and not cm.buffer_visits:
            # the tails model's plan, CP-SAT adding the final deliveries, is hinted instead
            # of the serial plan (which stays the fallback schedule)
            bound_metrics["return_hint"] = hint_without_returns(cm, canonical_robots(cm, tails.schedule)) > 0
        if needs_serial_hint(problem) and not bound_metrics.get("return_hint"):
            add_hint(cm, canonical_robots(cm, start))
        note = "" if warm_start is None else note
    left = max(0.01, time_limit - (time.perf_counter() - t0))
    res = solve_model(cm, time_limit=left, seed=seed, threads=threads, log=log, lower_bound=lb, **options)
    if res.status is Status.UNKNOWN and res.schedule is None and start is not None and _valid(problem, start):
        # no CP-SAT solution (time limit, interrupt): the hinted schedule is still one
        obj = float(objective_value(problem, start))
        own = start is warm_start
        if res.solver_status == "MODEL_INVALID":  # CP-SAT refused to search at all
            why = res.message or "CP-SAT rejected the model"
            when = ""
        else:
            why = "interrupted" if progress.stop_requested() else "time limit"
            when = " before CP-SAT's first solution"
        res = replace(
            res,
            status=Status.OPTIMAL if res.bound is not None and obj <= res.bound else Status.FEASIBLE,
            objective=obj,
            schedule=start,
            source="warm_start" if own else "fallback",
            message=f"{why}{when}: returning the {'warm start' if own else 'serial plan'}",
            trace=(TracePoint(time.perf_counter() - t0, obj, res.bound, "hint"),),
        )
    metrics = {**dict(res.metrics), **bound_metrics}
    if warm_start is None:  # the hint was robosched's own (the serial or tails plan), not a warm start
        metrics.pop("warm_start", None)
    elif note:  # the warm start could not be turned into a hint
        metrics["warm_start"] = "not used"
    res = replace(res, runtime_s=time.perf_counter() - t0, metrics=metrics)
    if note:
        res = replace(res, message="; ".join(x for x in (res.message, note) if x))
    return res


def needs_serial_hint(problem: TransportProblem) -> bool:
    """Whether CP-SAT should start from the serial plan when the user gave no warm start.

    With robots or blocking, CP-SAT alone may find no schedule at all in 20 s (the IFAC
    cell), so the serial plan is hinted. A classic job shop (no robots, no blocking) has
    schedules everywhere and CP-SAT finds one at once; hinting the serial plan, whose
    makespan is the sum of all processing, only misleads it (la16, 1 thread: proven in
    3.6 s with the hint, 0.6 s without). It stays the fallback schedule either way."""
    return problem.has_transport or problem.blocking


def _valid(problem: TransportProblem, schedule: Schedule) -> bool:
    return not validate(problem, schedule)


__all__ = [
    "CONSTRAINT_FAMILIES",
    "DYNAMIC_PRECEDENCE_MIN_OPERATIONS",
    "Slot",
    "TransportCpModel",
    "add_hint",
    "break_robot_symmetry",
    "build",
    "canonical_robots",
    "default_parameters",
    "extract",
    "interchangeable_robots",
    "needs_serial_hint",
    "objective_on_values",
    "schedule_values",
    "solve",
    "solve_model",
]
