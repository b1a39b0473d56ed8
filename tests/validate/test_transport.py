"""The transport validator: routes, set-up, blocking, buffers, robots, zones, conflicts."""

from __future__ import annotations

from dataclasses import replace

import pytest

from robosched.problems import (
    Job,
    Move,
    MoveConflict,
    Operation,
    OperationRun,
    Schedule,
    Station,
    TransportProblem,
    TransportRobot,
    Zone,
)
from robosched.problems.transport import quickest_routes
from robosched.validate import makespan, validate
from tests.helpers.transport_routes import detour, detour_schedule
from tests.helpers.transport_zero import inside, inside_schedule, revisit, revisit_schedule

STATIONS = (
    Station("IN", "tray"),
    Station("M1", "machine", setup=2),
    Station("M2", "machine"),
    Station("B1", "buffer", capacity=1),
    Station("OUT", "tray"),
)


def matrix(off: int) -> tuple[tuple[int, ...], ...]:
    n = len(STATIONS)
    return tuple(tuple(0 if i == j else off for j in range(n)) for i in range(n))


def problem(**changes: object) -> TransportProblem:
    base = TransportProblem(
        stations=STATIONS,
        jobs=(
            Job("J1", (Operation(("M1",), 5), Operation(("M2",), 4)), start="IN", end="OUT"),
            Job("J2", (Operation(("M2",), 3),), start="IN", end="OUT"),
        ),
        robots=(TransportRobot("U1", "IN"), TransportRobot("U2", "OUT")),
        loaded=matrix(3),
        empty=matrix(2),
        blocking=True,
        return_to_end=True,
        zones=(Zone("tray", frozenset({"IN", "OUT"})),),
    )
    return replace(base, **changes)  # type: ignore[arg-type]


OPS = [OperationRun("J1", 0, "M1", 5, 10), OperationRun("J2", 0, "M2", 6, 9), OperationRun("J1", 1, "M2", 13, 17)]


def move_table(table: str) -> list[Move]:
    """Moves written as a table, one a line: robot, job, origin, destination, start, end."""
    rows = [line.split() for line in table.strip().splitlines()]
    return [Move(robot, job, origin, to, int(start), int(end)) for robot, job, origin, to, start, end in rows]


MOVES = move_table("""
    U1 J1 IN M1   0  3
    U2 J2 IN M2   3  6
    U2 J2 M2 OUT  9 12
    U1 J1 M1 M2  10 13
    U1 J1 M2 OUT 17 20
""")


def sched(ops: list[OperationRun] | None = None, moves: list[Move] | None = None) -> Schedule:
    return Schedule(operations=tuple(OPS if ops is None else ops), moves=tuple(MOVES if moves is None else moves))


def swap(items: list, index: int, new: object) -> list:
    out = list(items)
    out[index] = new
    return out


def test_hand_checked_schedule_is_feasible() -> None:
    assert validate(problem(), sched()) == []
    assert makespan(problem(), sched()) == 20


@pytest.mark.parametrize(
    ("schedule", "constraint", "ids"),
    [
        (sched(moves=swap(MOVES, 1, Move("U2", "J2", "IN", "M2", 3, 5))), "loaded_travel", ("U2", "J2")),
        (sched(moves=swap(MOVES, 1, Move("U2", "J2", "IN", "M2", 1, 4))), "robot_travel", ("U2", "J2")),
        (sched(moves=swap(MOVES, 1, Move("U2", "J2", "IN", "M2", 2, 5))), "zone", ("tray", "U1", "U2")),
        (sched(ops=swap(OPS, 0, OperationRun("J1", 0, "M1", 4, 9))), "setup", ("J1", "0")),
        (sched(moves=swap(MOVES, 3, Move("U1", "J1", "M1", "M2", 9, 12))), "job_route", ("J1", "U1")),
        (sched(moves=swap(MOVES, 0, Move("U1", "J1", "IN", "M2", 0, 3))), "job_route", ("J1", "M2")),
        (sched(moves=MOVES[:4]), "return_to_end", ("J1",)),
        (sched(ops=swap(OPS, 0, OperationRun("J1", 0, "M2", 5, 10))), "eligibility", ("J1", "0", "M2")),
        (sched(ops=swap(OPS, 1, OperationRun("J2", 0, "M2", 6, 10))), "processing", ("J2", "0")),
        (sched(ops=OPS[:2]), "missing_operation", ("J1", "1")),
        (sched(moves=swap(MOVES, 1, Move("U7", "J2", "IN", "M2", 3, 6))), "unknown_id", ("U7", "J2", "U7")),
    ],
)
def test_each_constraint_is_caught_with_its_ids(schedule: Schedule, constraint: str, ids: tuple[str, ...]) -> None:
    found = validate(problem(), schedule)
    assert any(v.constraint == constraint and v.ids == ids for v in found), found


def test_blocking_holds_the_machine_until_pick_up() -> None:
    # J2 stays on M2 until 14 while J1 arrives there at 13: only a blocking shop objects.
    moves = swap(MOVES, 2, Move("U2", "J2", "M2", "OUT", 14, 17))
    moves = swap(moves, 4, Move("U1", "J1", "M2", "OUT", 17, 20))
    found = validate(problem(), sched(moves=moves))
    assert [v.constraint for v in found] == ["machine_capacity"]
    assert set(found[0].ids) == {"M2", "J1", "J2"}
    assert validate(problem(blocking=False), sched(moves=moves)) == []


def test_buffer_capacity_and_left_in_buffer() -> None:
    # the hand-checked schedule with both jobs passing through the one-place buffer B1
    ops = swap(OPS, 2, OperationRun("J1", 1, "M2", 18, 22))
    to_buffer = [replace(m, destination="B1") for m in MOVES[2:4]]  # J2 off M2, then J1 off M1
    from_buffer = [Move("U1", "J1", "B1", "M2", 14, 17), Move("U2", "J2", "B1", "OUT", 20, 23)]
    moves = [*MOVES[:2], *to_buffer, *from_buffer, replace(MOVES[4], start=23, end=26)]
    found = validate(problem(), sched(ops, moves))
    assert [v.constraint for v in found] == ["buffer_capacity"]
    assert found[0].ids == ("B1", "J2", "J1")
    # Without its last move J2 would be left in the buffer.
    found = validate(problem(), sched(ops, moves[:5] + moves[6:]))
    assert any(v.constraint == "job_route" and v.ids == ("J2", "B1") for v in found)


def test_move_conflicts_only_between_robots() -> None:
    p = problem(zones=(), move_conflicts=(MoveConflict(("IN", "M1"), ("IN", "M2")),))
    moves = swap(MOVES, 1, Move("U2", "J2", "IN", "M2", 2, 5))
    ops = swap(OPS, 1, OperationRun("J2", 0, "M2", 5, 8))
    moves = swap(moves, 2, Move("U2", "J2", "M2", "OUT", 8, 11))
    found = validate(p, sched(ops, moves))
    assert [(v.constraint, v.ids) for v in found] == [("move_conflict", ("U1", "U2", "J1", "J2"))]


def test_classic_job_shop_without_robots() -> None:
    p = TransportProblem(
        stations=(Station("M0"), Station("M1")),
        jobs=(Job("A", (Operation(("M0",), 3), Operation(("M1",), 2))), Job("B", (Operation(("M1",), 2),))),
    )
    good = Schedule(
        operations=(
            OperationRun("A", 0, "M0", 0, 3),
            OperationRun("A", 1, "M1", 3, 5),
            OperationRun("B", 0, "M1", 0, 2),
        )
    )
    assert validate(p, good) == []
    assert makespan(p, good) == 5
    early = Schedule(
        operations=(
            OperationRun("A", 0, "M0", 0, 3),
            OperationRun("A", 1, "M1", 2, 4),
            OperationRun("B", 0, "M1", 4, 6),
        )
    )
    assert any(v.constraint == "job_order" and v.ids == ("A", "1") for v in validate(p, early))
    clash = Schedule(
        operations=(
            OperationRun("A", 0, "M0", 0, 3),
            OperationRun("A", 1, "M1", 3, 5),
            OperationRun("B", 0, "M1", 4, 6),
        )
    )
    found = validate(p, clash)
    assert [v.constraint for v in found] == ["machine_capacity"]
    moved = Schedule(operations=good.operations, moves=(Move("U", "A", "M0", "M1", 3, 4),))
    assert any(v.constraint == "structure" for v in validate(p, moved))


def test_one_robot_cannot_swap_jobs_on_a_blocking_machine() -> None:
    # U1 brings J2 to M2 at 12 and takes J1 off M2 at 12: the gripper is full, so M2
    # would hold both jobs at that instant. Another robot doing the pick-up is fine.
    p = problem(
        jobs=(
            Job("J1", (Operation(("M2",), 3),), start="IN", end="OUT"),
            Job("J2", (Operation(("M2",), 3),), start="IN", end="OUT"),
        )
    )
    ops = [OperationRun("J1", 0, "M2", 3, 6), OperationRun("J2", 0, "M2", 12, 15)]
    swap_moves = move_table("""
        U1 J1 IN M2   0  3
        U2 J2 IN B1   3  6
        U1 J2 B1 M2   9 12
        U1 J1 M2 OUT 12 15
        U2 J2 M2 OUT 15 18
    """)
    found = validate(p, sched(ops, swap_moves))
    assert [(v.constraint, v.ids) for v in found] == [("robot_swap", ("U1", "M2", "J2", "J1"))]
    assert validate(replace(p, blocking=False), sched(ops, swap_moves)) == []
    handed = [*swap_moves[:3], Move("U2", "J1", "M2", "OUT", 12, 15), Move("U1", "J2", "M2", "OUT", 15, 18)]
    assert validate(p, sched(ops, handed)) == []
    assert validate(p, sched(ops, handed)) == []


def test_an_earlier_zero_length_stay_is_not_part_of_the_next_one() -> None:
    # J1 leaves M0 at 0 after a zero-length operation and is back at 0 for another at 1:
    # its second stay is [1, 1], not [0, 1] (which would overlap J2's [0, 1)).
    assert validate(revisit(False), revisit_schedule()) == []


@pytest.mark.parametrize("blocking", [False, True])
@pytest.mark.parametrize(
    ("a_start", "zero_at", "clash"),
    [(0, 1, True), (1, 2, True), (1, 1, False), (0, 2, False), (0, 3, False)],
)
def test_a_zero_length_operation_touches_a_stay_but_never_falls_inside(
    blocking: bool, a_start: int, zero_at: int, clash: bool
) -> None:
    # the exact models' rule (NoOverlap, disjunctions): A on M0 over [a_start, a_start + 2)
    found = validate(inside(blocking), inside_schedule(a_start, zero_at))
    assert [(v.constraint, v.ids) for v in found] == ([("machine_capacity", ("M0", "A", "B"))] if clash else [])


@pytest.mark.parametrize(
    ("pick", "length", "broken"),
    [(2, 4, []), (1, 4, ["robot_travel"]), (2, 3, ["loaded_travel"]), (9, 7, [])],
)
def test_robots_drive_by_the_quickest_route(pick: int, length: int, broken: list[str]) -> None:
    # empty M0 -> IN: 9 directly, 2 through OUT; loaded IN -> M0: 7 directly, 4 through OUT
    found = validate(detour(), detour_schedule(pick, length))
    assert [v.constraint for v in found] == broken


def test_quickest_routes_keep_zero_drives_and_round_trips() -> None:
    # zero entries are drives of no time (not missing edges); the diagonal stays unless a
    # round trip through another station is quicker
    assert quickest_routes(((0, 5, 0), (0, 0, 9), (1, 0, 3))) == ((0, 0, 0), (0, 0, 0), (0, 0, 0))
    assert quickest_routes(((4, 2), (1, 0))) == ((3, 2), (1, 0))
    assert quickest_routes(((4, 2), (1, 0)), stay=False) == ((3, 2), (1, 3))
