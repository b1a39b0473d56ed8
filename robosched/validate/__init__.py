"""One independent validator per problem kind, and the metrics computed from schedules.

``validate(problem, schedule)`` lists every violated constraint; an empty list means
feasible. Makespan, resource cost and idle rate are computed here, once, and used
everywhere (results, reports, tests).
"""

from __future__ import annotations

from typing import Any

from robosched.problems import CoalitionProblem, Problem, Schedule, TemporalProblem, TransportProblem
from robosched.validate.coalition import coalition_metrics, validate_coalition
from robosched.validate.temporal import temporal_metrics, validate_temporal
from robosched.validate.transport import transport_metrics, validate_transport
from robosched.validate.violation import Violation


def validate(problem: Problem, schedule: Schedule) -> list[Violation]:
    """Every violated constraint of ``schedule`` for ``problem`` (empty: feasible)."""
    if isinstance(problem, TemporalProblem):
        return validate_temporal(problem, schedule)
    if isinstance(problem, CoalitionProblem):
        return validate_coalition(problem, schedule)
    if isinstance(problem, TransportProblem):
        return validate_transport(problem, schedule)
    raise TypeError(f"not a robosched problem: {type(problem).__name__}")


def metrics(problem: Problem, schedule: Schedule) -> dict[str, Any]:
    """Makespan for every kind; coalition adds resource cost, idle rate and weighted."""
    if isinstance(problem, TemporalProblem):
        return temporal_metrics(problem, schedule)
    if isinstance(problem, CoalitionProblem):
        return coalition_metrics(problem, schedule)
    return transport_metrics(problem, schedule)


def makespan(problem: Problem, schedule: Schedule) -> int:
    return int(metrics(problem, schedule)["makespan"])


def objective_value(problem: Problem, schedule: Schedule) -> float:
    """The value of the kind's objective (coalition: per ``problem.objective``)."""
    m = metrics(problem, schedule)
    if isinstance(problem, CoalitionProblem):
        key = {"makespan": "makespan", "resource_cost": "resource_cost", "weighted": "weighted"}[problem.objective]
        return float(m[key])
    return float(m["makespan"])


__all__ = ["Violation", "makespan", "metrics", "objective_value", "validate"]
