"""One independent validator per problem kind, and the metrics computed from schedules.

``validate(problem, schedule)`` lists every violated constraint; an empty list means
feasible. Makespan, resource cost and idle rate are computed here, once, and used
everywhere (results, reports, tests).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any

from robosched.kinds import kind_of
from robosched.problems import CoalitionProblem, Problem, Schedule
from robosched.validate.violation import Violation

#: How many recent verdicts :func:`validate` keeps. Why: a heuristic checks its schedule
#: before it calls it feasible (so a direct call never returns an invalid one), and
#: :func:`robosched.contract.enforce` checks every result again inside ``solve()``; both
#: ask about the same two objects, so the second answer comes from here and each returned
#: schedule is validated once. Problems and schedules are immutable; the entries hold
#: them, so an id cannot be reused while its verdict is kept.
RECENT_VERDICTS = 4
_recent: OrderedDict[tuple[int, int], tuple[Problem, Schedule, tuple[Violation, ...]]] = OrderedDict()
_recent_lock = threading.Lock()


def validate(problem: Problem, schedule: Schedule) -> list[Violation]:
    """Every violated constraint of ``schedule`` for ``problem`` (empty: feasible).

    Why independent: it shares no code with any solver, so a solver's claim is checked,
    not repeated. The same two objects asked about again get the verdict already found
    (:data:`RECENT_VERDICTS`).

    Parameters
    ----------
    problem
        The instance the schedule is for.
    schedule
        A schedule of ``problem`` (from any method, or a file).

    Returns
    -------
    list of Violation
        One entry per violated constraint, each naming it; empty when feasible.

    Raises
    ------
    TypeError
        ``problem`` is not a robosched problem.
    """
    key = (id(problem), id(schedule))
    with _recent_lock:
        hit = _recent.get(key)
        if hit is not None and hit[0] is problem and hit[1] is schedule:
            _recent.move_to_end(key)
            return list(hit[2])
    found = list(_check(problem, schedule))
    with _recent_lock:
        _recent[key] = (problem, schedule, tuple(found))
        while len(_recent) > RECENT_VERDICTS:
            _recent.popitem(last=False)
    return found


def _check(problem: Problem, schedule: Schedule) -> list[Violation]:
    """The kind's validator, run now."""
    result: list[Violation] = kind_of(problem).load("validator")(problem, schedule)
    return result


def metrics(problem: Problem, schedule: Schedule) -> dict[str, Any]:
    """Makespan for every kind; coalition adds resource cost, idle rate and weighted.

    ``problem`` and ``schedule`` are as for :func:`validate`.

    Returns
    -------
    dict
        ``makespan`` for every kind, plus the kind's own measures (coalition:
        ``resource_cost``, ``idle_rate``, ``weighted`` and the paper's terms).
    """
    result: dict[str, Any] = kind_of(problem).load("metrics")(problem, schedule)
    return result


def makespan(problem: Problem, schedule: Schedule) -> int:
    """The schedule's makespan, as :func:`metrics` computes it."""
    return int(metrics(problem, schedule)["makespan"])


def objective_value(problem: Problem, schedule: Schedule) -> float:
    """The value of the kind's objective (coalition: per ``problem.objective``).

    Why here: a method's reported objective must equal this recomputation. ``problem`` and
    ``schedule`` are as for :func:`validate`.

    Returns
    -------
    float
        The makespan, or for coalition the metric ``problem.objective`` names.
    """
    m = metrics(problem, schedule)
    if isinstance(problem, CoalitionProblem):
        key = {"makespan": "makespan", "resource_cost": "resource_cost", "weighted": "weighted"}[problem.objective]
        return float(m[key])
    return float(m["makespan"])


__all__ = ["Violation", "makespan", "metrics", "objective_value", "validate"]
