"""The three problem kinds, their schedules, and a dispatch by kind name."""

from __future__ import annotations

from robosched.problems.coalition import CoalitionProblem, CoalitionRobot, CoalitionTask, RobotFailure
from robosched.problems.schedule import Assignment, Move, OperationRun, Schedule
from robosched.problems.temporal import Event, Proximity, STNEdge, TemporalProblem, TemporalTask, Wait
from robosched.problems.transport import (
    Job,
    MoveConflict,
    Operation,
    Station,
    TransportProblem,
    TransportRobot,
    Zone,
)

Problem = TemporalProblem | CoalitionProblem | TransportProblem
KINDS: dict[str, type] = {
    "temporal": TemporalProblem,
    "coalition": CoalitionProblem,
    "transport": TransportProblem,
}

__all__ = [
    "KINDS",
    "Assignment",
    "CoalitionProblem",
    "CoalitionRobot",
    "CoalitionTask",
    "Event",
    "Job",
    "Move",
    "MoveConflict",
    "Operation",
    "OperationRun",
    "Problem",
    "Proximity",
    "RobotFailure",
    "STNEdge",
    "Schedule",
    "Station",
    "TemporalProblem",
    "TemporalTask",
    "TransportProblem",
    "TransportRobot",
    "Wait",
    "Zone",
]
