"""The fixed chain of moves each transport job needs, shared by the CP-SAT and MILP models.

With robots, a job is carried start station -> machine of op 0 -> machine of op 1 -> ...
(-> end station when ``return_to_end``). Move ``k < n_ops`` brings the job to operation
``k``; the return move (``k == n_ops``) takes it from the last machine to ``job.end``.
Origins and destinations are *candidate* station lists because an operation may have
several eligible machines (flexible job shop); both models pick one with a literal per
(operation, machine) and key loaded / empty travel on those literals.

Buffers: the MILP never visits them; the CP-SAT model (with ``buffers=True``) offers at
most one buffer visit between two consecutive operations. Both are restrictions where an instance has buffers
(with blocking a buffer frees a machine; even without, a job can be staged nearer its next
machine while a robot is idle), so :func:`restriction` says so and the models then report
only bounds that are valid for the instance itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from robosched.problems.schedule import Move, OperationRun, Schedule
from robosched.problems.transport import TransportProblem


@dataclass(frozen=True, slots=True)
class MoveSpec:
    """Move ``index`` of job ``job`` (indices into ``problem.jobs``)."""

    job: int
    index: int
    origin_op: int | None  # operation whose machine is the origin; None: the job's start station
    dest_op: int | None  # operation whose machine is the destination; None: the job's end station
    origins: tuple[str, ...]
    destinations: tuple[str, ...]

    @property
    def key(self) -> tuple[int, int]:
        return (self.job, self.index)


def station_choice(spec: Any, end: str, station: str) -> list[tuple[int, int]] | None:
    """The operations ``(job, op)`` whose machine choice decides that the move's origin
    (``end="origin"``) or destination is ``station``: ``[]`` when that is certain, ``None``
    when impossible. ``spec`` is a :class:`MoveSpec` or anything with its attributes (the
    CP-SAT model's robot slots); both exact models turn the answer into their own
    variables (CP-SAT's assignment literal, the MILP's binary)."""
    op = spec.origin_op if end == "origin" else spec.dest_op
    candidates = spec.origins if end == "origin" else spec.destinations
    if station not in candidates:
        return None
    if op is None or len(candidates) == 1:
        return []
    return [(spec.job, op)]


def job_moves(problem: TransportProblem) -> list[list[MoveSpec]]:
    """Per job, its moves in order (empty lists when the instance has no robots)."""
    out: list[list[MoveSpec]] = []
    for j, job in enumerate(problem.jobs):
        moves: list[MoveSpec] = []
        if problem.has_transport:
            n = len(job.operations)
            assert job.start is not None
            for k in range(n):
                if merged(problem, j, k):
                    continue  # the job stays on the machine: no move
                origins = (job.start,) if k == 0 else tuple(job.operations[k - 1].machines)
                moves.append(
                    MoveSpec(j, k, None if k == 0 else k - 1, k, origins, tuple(job.operations[k].machines))
                )
            if problem.return_to_end:
                assert job.end is not None
                moves.append(MoveSpec(j, n, n - 1, None, tuple(job.operations[n - 1].machines), (job.end,)))
        out.append(moves)
    return out


def merged(problem: TransportProblem, j: int, k: int) -> bool:
    """Whether operation ``k`` of job ``j`` must follow ``k - 1`` on the same machine
    (both have that one machine): with robots the job then stays there, nothing is
    carried, and no set-up is needed (the validator's rule)."""
    if k == 0 or not problem.has_transport:
        return False
    a, b = problem.jobs[j].operations[k - 1], problem.jobs[j].operations[k]
    return len(a.machines) == 1 and a.machines == b.machines


def shared_machines(problem: TransportProblem, j: int, k: int) -> set[str]:
    """Machines that operations ``k - 1`` and ``k`` of job ``j`` could share by choice
    (empty when they are :func:`merged` or cannot meet)."""
    if k == 0 or not problem.has_transport or merged(problem, j, k):
        return set()
    a, b = problem.jobs[j].operations[k - 1], problem.jobs[j].operations[k]
    return set(a.machines) & set(b.machines)


def handover_gap(problem: TransportProblem, x: str, y: str, same_job: bool) -> int:
    """The least time between a robot's drop-off at ``x`` and its next pick-up at ``y``.

    The empty drive, and at least 1 when the robot would drop one job at a station that
    holds one job (a blocking machine, or a buffer) and take another job away from it at
    the same instant: with one gripper it drops first, so the station would hold two
    (the validator's ``robot_swap`` rule; conservative for buffers of capacity above 1).
    """
    t = problem.empty_time(x, y)
    if x == y and not same_job:
        kind = problem.station(x).kind
        if kind == "buffer" or (kind == "machine" and problem.blocking):
            t = max(t, 1)
    return t


def reach_time(problem: TransportProblem, start: str, station: str) -> int:
    """The least time before a robot that starts at ``start`` can pick up a job at
    ``station``, whatever it carries first: the direct empty drive, or a route through
    other moves (:meth:`~robosched.problems.transport.TransportProblem.chain_time`), which
    is quicker where loaded times are below the empty ones.

    Why not the empty drive alone: a job's first pick-up need not be its robot's first
    move, so a bound or an infeasibility proof that took the empty drive would be wrong
    on such instances."""
    return min(problem.empty_time(start, station), problem.chain_time(start, station))


def restriction(problem: TransportProblem, buffer_visits: bool = False) -> str:
    """Why the exact models may miss schedules of ``problem`` ("" when they are exact).

    Buffers: a model without buffer visits (``buffer_visits=False``, the MILP) or with at
    most one visit between consecutive operations (the CP-SAT model) may miss schedules
    that rest jobs in buffers. Flexible machines: when two consecutive operations of a job
    *may* run on the same machine by choice, the models forbid that choice (when both
    must, they handle it exactly: the job stays). Then a model's optimum is only an upper
    bound and its lower bound is not valid for the instance.
    """
    reasons = []
    if problem.has_transport and problem.buffers:
        if buffer_visits:
            reasons.append("the CP-SAT model offers at most one buffer visit between consecutive operations")
        else:
            reasons.append("the model does not visit buffers")
    if any(shared_machines(problem, j, k) for j, job in enumerate(problem.jobs) for k in range(len(job.operations))):
        reasons.append("the exact models never choose one machine for consecutive operations of a job")
    return "; ".join(reasons)


def serial_schedule(problem: TransportProblem) -> Schedule:
    """A plan that runs the jobs one after another, robot 0 carrying all of them (machine
    choices: the first eligible one that differs from the previous operation's).

    Why: with blocking, finding *any* schedule can be hard for a solver (deadlocks); this
    one is always feasible for the exact models (one job in the system at a time, one
    robot, no buffers), so it is their default warm start, and its makespan bounds every
    event of an optimal schedule (the MILP's big-M)."""
    ops: list[OperationRun] = []
    moves: list[Move] = []
    t = 0
    at = {r.id: r.start for r in problem.robots}  # where each robot is
    robot = problem.robots[0] if problem.has_transport else None

    def carry(job: str, where: str, to: str) -> int:
        """One move by the first robot that can still make it (robot failures)."""
        nonlocal robot
        usable = [r for r in problem.robots
                  if (problem.failure_time(r.id) or 10**12) > t + problem.empty_time(at[r.id], where)]
        robot = usable[0] if usable else robot  # none left: the plan breaks (callers validate)
        assert robot is not None
        pick = t + problem.empty_time(at[robot.id], where)
        drop = pick + problem.loaded_time(where, to)
        moves.append(Move(robot.id, job, where, to, pick, drop))
        at[robot.id] = to
        return drop

    for j, job in enumerate(problem.jobs):
        where, prev = job.start, None
        for k, op in enumerate(job.operations):
            if merged(problem, j, k):
                machine = prev or op.machines[0]
                start = problem.earliest_processing(machine, t, 0, op.processing)
                if start != t:  # a breakdown in between: a new stay, with its set-up
                    start = problem.earliest_processing(machine, t + problem.station(machine).setup,
                                                        problem.station(machine).setup, op.processing)
                ops.append(OperationRun(job.id, k, machine, start, start + op.processing))
                t = start + op.processing
                continue
            machine = next((m for m in op.machines if m != prev), op.machines[0])
            if problem.has_transport:
                assert where is not None
                t = carry(job.id, where, machine)
            setup = problem.station(machine).setup
            start = problem.earliest_processing(machine, t + setup, setup, op.processing)
            ops.append(OperationRun(job.id, k, machine, start, start + op.processing))
            t = start + op.processing
            where = prev = machine
        if problem.has_transport and problem.return_to_end:
            assert job.end is not None and where is not None
            t = carry(job.id, where, job.end)
    return Schedule(operations=tuple(ops), moves=tuple(moves), metadata={"method": "serial"})


def failure_infeasibility(problem: TransportProblem) -> str | None:
    """A proof that robot failures leave some job no robot (every method's presolve, issue
    14): the job must be picked up at its start station, and every robot fails no later
    than it could get there (a failed robot starts no move). None when there is none."""
    if not problem.has_transport or not problem.failures or len(problem.failures) < len(problem.robots):
        return None
    for job in problem.jobs:
        assert job.start is not None
        reach = {r.id: reach_time(problem, r.start, job.start) for r in problem.robots}
        fails = {f.robot: f.time for f in problem.failures}
        if all(fails[r] <= reach[r] for r in reach):
            detail = ", ".join(f"{r} at {fails[r]}" for r in reach)
            return f"job {job.id!r} can never be picked up at {job.start!r}: every robot fails before it could get there ({detail})"
    return None


def serial_upper_bound(problem: TransportProblem) -> int:
    """The makespan of :func:`serial_schedule`."""
    sched = serial_schedule(problem)
    return max([o.end for o in sched.operations] + [m.end for m in sched.moves])


def trivial_lower_bound(problem: TransportProblem) -> int:
    """A bound valid for every feasible schedule: the longest job's processing + least set-up,
    and the busiest machine among operations that have no alternative. With robots an
    operation that may follow the previous one on its machine has no certain set-up (the
    job stays there: the validator's rule)."""
    best = 0
    load: dict[str, int] = {}
    for job in problem.jobs:
        total = 0
        for k, op in enumerate(job.operations):
            stays = problem.has_transport and k > 0 and bool(set(op.machines) & set(job.operations[k - 1].machines))
            setup = 0 if stays else min(problem.station(m).setup for m in op.machines)
            total += op.processing + setup
            if len(op.machines) == 1:
                load[op.machines[0]] = load.get(op.machines[0], 0) + op.processing + setup
        best = max(best, total)
    return max([best, *load.values()])




__all__ = ["MoveSpec", "failure_infeasibility", "handover_gap", "job_moves", "merged", "reach_time", "restriction", "serial_schedule", "serial_upper_bound", "shared_machines", "trivial_lower_bound"]
