"""The hand-made coalition instance (three robots, three tasks, one needing a team) and its
good schedule, which the validator's and the DBGM paper metrics' tests both check by hand."""

from __future__ import annotations

from robosched.problems import Assignment, CoalitionProblem, CoalitionRobot, CoalitionTask, RobotFailure, Schedule


def problem(failures: tuple[RobotFailure, ...] = ()) -> CoalitionProblem:
    """Robots big, small and arm; t3 needs a team (big + small or big + arm) after t1."""
    return CoalitionProblem(
        capabilities=("move", "grasp"),
        robots=(
            CoalitionRobot("big", {"move", "grasp"}, 14),
            CoalitionRobot("small", {"move"}, 5),
            CoalitionRobot("arm", {"grasp"}, 10),
        ),
        tasks=(
            CoalitionTask("t1", 4, {"move", "grasp"}, 12),
            CoalitionTask("t2", 3, {"move"}, 4),
            CoalitionTask("t3", 2, {"grasp"}, 18),  # needs a team: big + small or big + arm
        ),
        precedence=(("t1", "t3"),),
        max_team_size=2,
        failures=failures,
        resource_weight=0.5,
    )


def good() -> Schedule:
    """A feasible schedule of :func:`problem` without failures (makespan 6)."""
    return Schedule(
        (
            Assignment("t1", ("big",), 0, 4),
            Assignment("t2", ("small",), 0, 3),
            Assignment("t3", ("big", "small"), 4, 6),
        )
    )
