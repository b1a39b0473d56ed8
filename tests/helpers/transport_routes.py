"""Small transport instances on the travel semantics: a robot drives (loaded or empty) by
the quickest route, so the matrices count through their metric closure; the exact models'
pairwise rows between two moves of a robot must not assume the moves are consecutive; and
moves at one instant must be listed in the order the model sequenced them. Shared by the
validator and exact-model tests."""

from __future__ import annotations

from robosched.problems.schedule import Move, OperationRun, Schedule
from robosched.problems.transport import Job, Operation, RobotFailure, Station, TransportProblem, TransportRobot

TRAYS_AND_M0 = (Station("IN", "tray"), Station("OUT", "tray"), Station("M0"))


def _jobs(*processing: tuple[int, ...]) -> tuple[Job, ...]:
    """Jobs J0, J1, ... from IN to OUT, each a run of operations on M0."""
    return tuple(
        Job(f"J{j}", tuple(Operation(("M0",), t) for t in times), "IN", "OUT") for j, times in enumerate(processing)
    )


def loaded_shortcut() -> TransportProblem:
    """Two zero-length jobs on M0, one robot. The empty drive back from M0 to IN takes 8
    (the empty matrix keeps the triangle inequality), but carrying J0 on to OUT takes 1 and
    OUT is next to IN: the route J0 in, J0 out, J1 in, J1 out has makespan 4. A pairwise
    row with the direct empty drive between J0's first move and J1's first (not
    consecutive: J0's delivery comes between) cut it and proved 11."""
    return TransportProblem(
        stations=TRAYS_AND_M0,
        jobs=_jobs((0,), (0,)),
        robots=(TransportRobot("R0", "IN"),),
        loaded=((0, 1, 1), (1, 0, 1), (1, 1, 0)),
        empty=((0, 0, 8), (0, 0, 8), (8, 8, 0)),
        return_to_end=True,
    )


def detour() -> TransportProblem:
    """One job on M0 (processing 1); the direct empty drive from IN to M0 takes 9 and the
    loaded move from IN to M0 takes 7, but both go quicker through OUT (1 + 1 empty, 2 + 2
    loaded): the robot, starting at M0, reaches IN at 2 and J0 reaches M0 at 6 (makespan
    7; 17 by the direct times)."""
    return TransportProblem(
        stations=TRAYS_AND_M0,
        jobs=_jobs((1,)),
        robots=(TransportRobot("R0", "M0"),),
        loaded=((0, 2, 7), (2, 0, 2), (2, 2, 0)),
        empty=((0, 1, 9), (1, 0, 1), (9, 1, 0)),
    )


def detour_schedule(pick: int, length: int) -> Schedule:
    """``detour()``'s only job carried from IN to M0 over [pick, pick + length], then processed."""
    return Schedule(
        operations=(OperationRun("J0", 0, "M0", pick + length, pick + length + 1),),
        moves=(Move("R0", "J0", "IN", "M0", pick, pick + length),),
    )


def zero_instant_two_robots() -> TransportProblem:
    """Zero-length operations and (almost) no travel, two robots, blocking: the optimum
    makes every move at time 0, so each robot's route and each job's trip is an order of
    zero-length moves at one instant (listed by slot and robot, the validator read a job
    picked up at M0 before it got there)."""
    zero = ((0, 0, 0), (0, 0, 0), (1, 0, 0))
    return TransportProblem(
        stations=TRAYS_AND_M0,
        jobs=_jobs((0, 0), (0, 0, 0), (0, 0, 0)),
        robots=(TransportRobot("R0", "IN"), TransportRobot("R1", "IN")),
        loaded=zero,
        empty=zero,
        blocking=True,
        return_to_end=True,
    )


def zero_instant_one_robot() -> TransportProblem:
    """Zero-length moves at one instant with one robot and a blocking M0 (the robot must
    not swap jobs there at one instant); OUT to M0 takes 1 directly, 0 through IN. In slot
    order the validator saw M0 hold two jobs, and the direct drive in a pairwise row proved
    3 where 2 is reached."""
    mat = ((0, 0, 0), (0, 0, 1), (0, 0, 0))
    return TransportProblem(
        stations=TRAYS_AND_M0,
        jobs=_jobs((0, 0), (1, 0, 1), (0,), (0,)),
        robots=(TransportRobot("R0", "IN"),),
        loaded=mat,
        empty=mat,
        blocking=True,
        return_to_end=True,
    )


def reach_through_a_move(failure: int | None = None) -> TransportProblem:
    """J1 waits at IN2 where the robot starts, J0 at IN; both run 1 on M0. The empty drive
    IN2 -> IN takes 8, but carrying J1 to M0 takes 1 and M0 is next to IN (0): J0 is
    picked up at 1 and the optimum is 3. Taking the empty drive as J0's earliest pick-up
    gave the bound 10 and, with the robot failing at ``failure`` (5), a false "no robot
    can reach J0" infeasibility."""
    eight = tuple(tuple(0 if a == b else 8 for b in range(3)) for a in range(3))
    return TransportProblem(
        stations=(Station("IN", "tray"), Station("IN2", "tray"), Station("M0")),
        jobs=(Job("J0", (Operation(("M0",), 1),), "IN"), Job("J1", (Operation(("M0",), 1),), "IN2")),
        robots=(TransportRobot("R0", "IN2"),),
        loaded=tuple(tuple(0 if a == b else 1 for b in range(3)) for a in range(3)),
        empty=(*eight[:2], (0, 8, 0)),
        failures=() if failure is None else (RobotFailure("R0", failure),),
    )
