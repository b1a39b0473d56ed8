"""The coalition validator: one broken schedule per constraint type, metrics, good schedules."""

from __future__ import annotations

import pytest

from robosched.problems import Assignment, RobotFailure, Schedule
from robosched.validate import metrics, validate
from tests.helpers.coalition import good, problem


def replace_row(task: str, robots: tuple[str, ...], start: int, end: int) -> Schedule:
    rows = [a for a in good().assignments if a.task != task] + [Assignment(task, robots, start, end)]
    return Schedule(tuple(rows))


def test_hand_checked_schedule_and_metrics() -> None:
    assert validate(problem(), good()) == []
    m = metrics(problem(), good())
    assert m["makespan"] == 6
    # excess payload: t1 14-12=2, t2 5-4=1, t3 19-18=1
    assert m["resource_cost"] == 4
    assert m["resource_cost_normalized"] == pytest.approx(4 / ((14 + 12) + (5 + 4) + (19 + 18)))
    # available robot-time 3*6=18, busy big 6, small 5, arm 0 -> idle 7
    assert m["idle_time"] == 7
    assert m["idle_rate"] == pytest.approx(7 / 18)
    assert m["weighted"] == pytest.approx(6 + 0.5 * 4)


@pytest.mark.parametrize(
    ("schedule", "constraint", "ids"),
    [
        (replace_row("t2", ("arm",), 0, 3), "capability", ("t2", "arm")),
        (replace_row("t1", ("arm",), 0, 4), "capability", ("t1", "arm")),
        (replace_row("t3", ("big",), 4, 6), "payload", ("t3", "big")),
        (replace_row("t3", ("big", "small", "arm"), 4, 6), "team_size", ("t3", "big", "small", "arm")),
        (replace_row("t3", ("big", "small"), 3, 5), "precedence", ("t1", "t3")),
        (replace_row("t2", ("small",), 0, 4), "duration", ("t2",)),
        (replace_row("t2", ("big",), 1, 4), "robot_overlap", ("big", "t1", "t2")),
        (replace_row("t2", ("ghost",), 0, 3), "unknown_robot", ("t2", "ghost")),
        (Schedule(good().assignments[:2]), "missing_task", ("t3",)),
    ],
)
def test_each_constraint_is_caught_with_its_ids(schedule: Schedule, constraint: str, ids: tuple[str, ...]) -> None:
    found = validate(problem(), schedule)
    assert any(v.constraint == constraint and v.ids == ids for v in found), found


def test_failure_makes_later_work_invalid() -> None:
    p = problem((RobotFailure("small", 5),))
    found = validate(p, good())
    assert [(v.constraint, v.ids) for v in found] == [("failure", ("small", "t3"))]
    # Replacing the failed robot by a subteam member that is still available fixes it.
    fixed = replace_row("t3", ("big", "arm"), 4, 6)
    assert validate(p, fixed) == []
    # Idle time counts a failed robot only while it is available.
    assert metrics(p, fixed)["idle_time"] == (6 - 6) + (5 - 3) + (6 - 2)
