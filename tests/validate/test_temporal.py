"""The temporal validator: one broken schedule per constraint type, and hand-checked good ones."""

from __future__ import annotations

import pytest

from robosched.problems import (
    Assignment,
    Event,
    Proximity,
    Schedule,
    STNEdge,
    TemporalProblem,
    TemporalTask,
    Wait,
)
from robosched.validate import makespan, validate


def problem() -> TemporalProblem:
    # Tasks a, b on (0,0)/(0,1) are neighbours; c is far away at (2,2).
    return TemporalProblem(
        robots=("r0", "r1"),
        tasks=(
            TemporalTask("a", {"r0": 3, "r1": 4}, location=(0, 0)),
            TemporalTask("b", {"r0": 2, "r1": 2}, deadline=9, location=(0, 1)),
            TemporalTask("c", {"r1": 5}, release=1, location=(2, 2)),
        ),
        waits=(Wait("a", "c", 1),),
        stn_edges=(STNEdge(Event("a", "start"), Event("b", "finish"), 8),),
        proximity=Proximity(1.0, "manhattan"),
    )


def good() -> Schedule:
    # a on r0 [0,3]; b on r0 [3,5] (after a: neighbours); c on r1 [4,9] (wait 1 after a).
    return Schedule((Assignment("a", ("r0",), 0, 3), Assignment("b", ("r0",), 3, 5), Assignment("c", ("r1",), 4, 9)))


def with_row(task: str, robots: tuple[str, ...], start: int, end: int) -> Schedule:
    rows = [a for a in good().assignments if a.task != task] + [Assignment(task, robots, start, end)]
    return Schedule(tuple(rows))


def test_hand_checked_schedule_is_feasible() -> None:
    assert validate(problem(), good()) == []
    assert makespan(problem(), good()) == 9


def test_parallel_far_tasks_are_fine() -> None:
    # c far from a and b: may overlap them on another robot once its wait is met.
    s = Schedule((Assignment("a", ("r0",), 0, 3), Assignment("b", ("r0",), 3, 5), Assignment("c", ("r1",), 4, 9)))
    assert validate(problem(), s) == []


@pytest.mark.parametrize(
    ("schedule", "constraint", "ids"),
    [
        (with_row("b", ("r0",), 3, 6), "duration", ("b", "r0")),
        (with_row("c", ("r0",), 5, 10), "eligibility", ("c", "r0")),
        (with_row("c", ("r9",), 4, 9), "unknown_robot", ("c", "r9")),
        (with_row("c", ("r1", "r0"), 4, 9), "robot_count", ("c", "r1", "r0")),
        (with_row("b", ("r0",), 8, 10), "deadline", ("b",)),
        (with_row("c", ("r1",), 3, 8), "wait", ("a", "c")),
        (with_row("b", ("r1",), 1, 3), "proximity", ("a", "b")),
        (with_row("b", ("r0",), 2, 4), "robot_overlap", ("r0", "a", "b")),
        (Schedule((Assignment("a", ("r0",), 0, 3), Assignment("b", ("r0",), 3, 5))), "missing_task", ("c",)),
        (Schedule((*good().assignments, Assignment("z", ("r0",), 9, 10))), "unknown_task", ("z",)),
        (Schedule((*good().assignments, Assignment("a", ("r1",), 10, 14))), "duplicate_task", ("a",)),
        (with_row("a", ("r0",), -1, 2), "start", ("a",)),
    ],
)
def test_each_constraint_is_caught_with_its_ids(schedule: Schedule, constraint: str, ids: tuple[str, ...]) -> None:
    found = validate(problem(), schedule)
    assert any(v.constraint == constraint and v.ids == ids for v in found), found


def test_release_and_stn_edge() -> None:
    p = problem()
    s = Schedule((Assignment("a", ("r0",), 0, 3), Assignment("b", ("r0",), 3, 5), Assignment("c", ("r1",), 0, 5)))
    assert any(v.constraint == "release" and v.ids == ("c",) for v in validate(p, s))
    # b finishes 9 after a starts: X_b.finish - X_a.start = 9 > 8.
    s2 = Schedule((Assignment("a", ("r0",), 0, 3), Assignment("b", ("r0",), 7, 9), Assignment("c", ("r1",), 4, 9)))
    found = validate(p, s2)
    assert [v.constraint for v in found] == ["stn_edge"]
    assert found[0].ids == ("a", "b")


def test_every_violation_is_listed() -> None:
    s = Schedule((Assignment("a", ("r0",), 0, 3), Assignment("b", ("r0",), 1, 4), Assignment("c", ("r1",), 0, 4)))
    kinds = {v.constraint for v in validate(problem(), s)}
    assert {"duration", "robot_overlap", "release", "wait"} <= kinds


def test_origin_edges_act_as_deadlines() -> None:
    p = TemporalProblem(
        robots=("r",),
        tasks=(TemporalTask("x", {"r": 2}),),
        stn_edges=(STNEdge(Event(None), Event("x", "finish"), 3),),
    )
    assert validate(p, Schedule((Assignment("x", ("r",), 1, 3),))) == []
    assert validate(p, Schedule((Assignment("x", ("r",), 2, 4),)))[0].constraint == "stn_edge"
