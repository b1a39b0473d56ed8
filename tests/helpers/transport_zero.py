"""Small transport instances with zero-length operations, shared by the dispatcher, validator
and exact-model tests: the rule under test is the one the exact models' ``NoOverlap`` and
disjunctions give a zero-length stay on a machine (it may touch another job's stay at its
start or end, not fall inside it)."""

from __future__ import annotations

from robosched.problems.schedule import Move, OperationRun, Schedule
from robosched.problems.transport import Job, Operation, Station, TransportProblem, TransportRobot, Zone


def revisit(blocking: bool) -> TransportProblem:
    """J1 runs a zero-length operation on M0, one on M1 and comes back to M0 for a third,
    all at time 0 with one robot and no travel, while J2 (zero, then 1 on M0) starts on M0
    at 0: J1's first stay on M0 must not be read as part of its second."""
    zero = tuple(tuple(0 for _ in range(4)) for _ in range(4))
    return TransportProblem(
        stations=(Station("IN", "tray"), Station("OUT", "tray"), Station("M0"), Station("M1")),
        jobs=(
            Job("J0", (Operation(("M0",), 0),), "IN", "OUT"),
            Job("J1", (Operation(("M0",), 0), Operation(("M1",), 0), Operation(("M0",), 0)), "IN", "OUT"),
            Job("J2", (Operation(("M0",), 0), Operation(("M0",), 1)), "IN", "OUT"),
        ),
        robots=(TransportRobot("R0", "IN"),),
        loaded=zero,
        empty=zero,
        blocking=blocking,
    )


def revisit_schedule() -> Schedule:
    """The schedule the MOR rule builds for ``revisit(False)``: valid (J1 is on M0 over
    [0, 0] and [1, 1], J2 over [0, 1))."""
    ops = [("J1", 0, "M0", 0), ("J1", 1, "M1", 0), ("J2", 0, "M0", 0), ("J0", 0, "M0", 1), ("J1", 2, "M0", 1)]
    moves = [("J1", "IN", "M0"), ("J1", "M0", "M1"), ("J2", "IN", "M0"), ("J0", "IN", "M0"), ("J1", "M1", "M0")]
    return Schedule(
        operations=(*(OperationRun(j, k, m, t, t) for j, k, m, t in ops), OperationRun("J2", 1, "M0", 0, 1)),
        moves=tuple(Move("R0", j, a, b, 0, 0) for j, a, b in moves),
    )


def inside(blocking: bool) -> TransportProblem:
    """A classic job shop: A runs 2 on M0; B runs 1 on M1, 0 on M0, 1 on M1. B's zero-length
    operation cannot fall inside A's, so the optimum is 3 (makespan 2 would put it there)."""
    return TransportProblem(
        stations=(Station("M0"), Station("M1")),
        jobs=(
            Job("A", (Operation(("M0",), 2),)),
            Job("B", (Operation(("M1",), 1), Operation(("M0",), 0), Operation(("M1",), 1))),
        ),
        blocking=blocking,
    )


def inside_schedule(a_start: int, zero_at: int) -> Schedule:
    """A on M0 from ``a_start``; B's zero-length operation on M0 at ``zero_at`` (B's other
    operations right before and after it)."""
    return Schedule(
        operations=(
            OperationRun("A", 0, "M0", a_start, a_start + 2),
            OperationRun("B", 0, "M1", zero_at - 1, zero_at),
            OperationRun("B", 1, "M0", zero_at, zero_at),
            OperationRun("B", 2, "M1", zero_at, zero_at + 1),
        )
    )


def buffer_swap() -> TransportProblem:
    """Blocking, two robots, buffer B0 of capacity 2, zero-length operations: a rule (MOR)
    once had R0 drop J4 at B0 at 6 while J2 arrived there, and take J1 away at that same
    instant (the validator's ``robot_swap``)."""
    ids = ("IN", "OUT", "M0", "M1", "M2", "B0", "B1")
    stations = [Station(s, "tray") for s in ids[:2]] + [Station(s) for s in ids[2:5]]
    stations += [Station("B0", "buffer", capacity=2), Station("B1", "buffer", capacity=1)]
    routes = {"J0": "M0:0 M0:0", "J1": "M0:5 M2:0 M0:0", "J2": "M1:0 M0:0", "J3": "M1:0", "J4": "M2:0 M0:0 M0:0"}
    jobs = [
        Job(j, tuple(Operation((op.split(":")[0],), int(op.split(":")[1])) for op in ops.split()), "IN", "OUT")
        for j, ops in routes.items()
    ]

    def matrix(entries: dict[tuple[str, str], int]) -> tuple[tuple[int, ...], ...]:
        return tuple(tuple(entries.get((a, b), 0) for b in ids) for a in ids)

    loaded = {("IN", "M1"): 1, ("IN", "M2"): 4, ("M2", "B0"): 1, ("M2", "B1"): 1, ("B0", "M2"): 1}
    empty = {("M1", "M0"): 1, ("B0", "M0"): 1, ("B0", "M1"): 1}
    return TransportProblem(
        stations=tuple(stations),
        jobs=tuple(jobs),
        robots=(TransportRobot("R0", "IN"), TransportRobot("R1", "IN")),
        loaded=matrix(loaded),
        empty=matrix(empty),
        blocking=True,
        return_to_end=True,
        zones=(Zone("z", frozenset({"IN", "OUT", "M0", "M1", "M2"})),),
    )
