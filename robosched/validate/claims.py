"""What a result file claims, checked against the instance (``robosched validate``).

Why: a result file is a statement (status, objective, bound, metrics) that anyone can
edit or that another version of robosched wrote. Validating only its schedule would let
``objective 1, bound 999, optimal`` pass beside a schedule of makespan 47. The rules are
the result contract's (:mod:`robosched.contract`, which enforces them on fresh results),
applied here to what the file says, with the objective recomputed from the schedule:

* the claimed objective equals the schedule's objective (on its lattice);
* the bound does not lie past the schedule's (validated) objective;
* ``optimal`` means the objective meets the bound, ``feasible`` and ``optimal`` need a
  schedule that the validator accepts, ``infeasible`` holds no schedule;
* every metric the kind's validator recomputes equals the file's value of it.

A custom objective (``metrics.objective_source == "custom"``) cannot be recomputed from
the instance: its claims are checked against the file's own evaluation of it
(``custom_objective_on_schedule``), and :func:`unverifiable` says so.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from robosched.contract import (
    CUSTOM,
    bound_beyond_objective,
    expected_objective,
    proves_optimal,
    same_objective,
)
from robosched.problems import Problem
from robosched.result import Result, Status


def false_claims(problem: Problem, result: Result) -> list[str]:
    """One line per claim of ``result`` that does not hold for ``problem`` (empty: all hold)."""
    schedule = result.schedule
    if result.status is Status.INFEASIBLE:
        return _infeasible_claims(result)
    if schedule is None:
        return [f"status: {result.status}, but the file holds no schedule"] if result.status.has_schedule else []
    from robosched.validate import metrics, validate

    if validate(problem, schedule):
        return [f"status: {result.status}, but the validator rejects its schedule"] if result.status.has_schedule else []
    out = _metric_claims(result.metrics, metrics(problem, schedule))
    expected, what = expected_objective(problem, result)
    if result.objective is None:
        if result.status.has_schedule:
            out.append(f"objective: none given for a {result.status} schedule ({what} is {_fmt(expected)})")
    elif expected is not None and not same_objective(result.objective, expected):
        out.append(f"objective: the file says {_fmt(result.objective)}, but {what} is {_fmt(expected)}")
    validated = replace(result, objective=expected if expected is not None else result.objective)
    if bound_beyond_objective(validated):
        out.append(
            f"bound: {_fmt(result.bound)} is past the schedule's objective {_fmt(validated.objective)}, "
            "which no bound can be"
        )
    if result.status is Status.OPTIMAL and (bound_beyond_objective(validated) or not proves_optimal(validated)):
        out.append(
            f"status: optimal, but the schedule's objective {_fmt(validated.objective)} is not the bound "
            f"{_fmt(result.bound)}"
        )
    return out


def unverifiable(result: Result) -> str | None:
    """A note where the objective cannot be recomputed from the instance (a custom one)."""
    if result.schedule is None or result.metrics.get("objective_source") != CUSTOM:
        return None
    return (
        "note: the objective is a custom model's; robosched cannot recompute it from the instance, so it "
        "is checked against the file's own custom_objective_on_schedule only"
    )


def _infeasible_claims(result: Result) -> list[str]:
    out = []
    if result.schedule is not None:
        out.append("status: infeasible, but the file holds a schedule")
    if result.objective is not None:
        out.append(f"status: infeasible, but the file gives objective {_fmt(result.objective)}")
    return out


def _metric_claims(claimed: Any, recomputed: dict[str, Any]) -> list[str]:
    """The recomputed metrics that the file states differently (metrics it does not
    state, and method-specific ones the validator does not compute, are not claims)."""
    out = []
    for key, value in recomputed.items():
        if key in claimed and not _same_metric(claimed[key], value):
            out.append(f"metrics.{key}: the file says {claimed[key]!r}, but the schedule's is {_fmt(value)}")
    return out


def _same_metric(claimed: Any, value: float) -> bool:
    number = isinstance(claimed, int | float) and not isinstance(claimed, bool)
    return number and not math.isnan(claimed) and same_objective(claimed, value)


def _fmt(x: object) -> str:
    """A value as written, to enough digits that two different values never print alike."""
    if x is None:
        return "none"
    if isinstance(x, int) or (isinstance(x, float) and x.is_integer() and abs(x) < 2**53):
        return str(int(x))
    return f"{float(x):.12g}"  # type: ignore[arg-type]


__all__ = ["false_claims", "unverifiable"]
