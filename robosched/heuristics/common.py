"""What every heuristic hands back: one way to turn a schedule (or a failure) into a Result.

Why here: all baselines must report the same way — status ``feasible`` (a heuristic never
proves optimality), the kind's objective computed by the independent validator module,
one trace point, and an explicit ``unknown`` with the reason when it finds no schedule.
The schedule is checked with :func:`robosched.validate.validate` before it is labelled
feasible, so even a direct call (outside :func:`robosched.solve.solve`) never returns an
infeasible schedule as feasible.
"""

from __future__ import annotations

import time
from typing import Any

from robosched.contract import bound_below_objective
from robosched.problems import Problem, Schedule
from robosched.result import Result, Status, TracePoint

#: A heuristic's message when its time limit ends the run before every task is placed: the
#: instance may well be feasible, so the status is ``unknown``, never ``infeasible``.
TIME_LIMIT_MESSAGE = "time limit reached before a complete schedule"


def past(deadline: float | None) -> bool:
    """Whether ``deadline`` (a :func:`time.perf_counter` value; ``None``: none) has passed."""
    return deadline is not None and time.perf_counter() >= deadline


def no_schedule_result(
    problem: Problem, method: str, status: Status, elapsed: float, message: str, **fields: Any
) -> Result:
    """A result without a schedule: ``method`` on ``problem`` ended with ``status`` after
    ``elapsed`` seconds, ``message`` saying why; ``fields`` fill the rest of the
    :class:`~robosched.result.Result` (``solver_status``, ``trace``, ...). One constructor,
    so a heuristic that proves or finds nothing and a command stopped before its solver
    returned name the instance, kind and runtime the same way."""
    return Result(
        method=method, status=status, kind=problem.kind, instance=problem.name, runtime_s=elapsed, message=message,
        **fields,
    )


def infeasible_result(problem: Problem, method: str, started: float, reason: str,
                      metrics: dict | None = None) -> Result:
    """``infeasible`` with ``reason``: only for a reason that is a proof (a cheap presolve
    check such as a task no robot can end before it fails), never for a heuristic that
    got stuck (that is ``unknown``, see :func:`heuristic_result`)."""
    elapsed = time.perf_counter() - started
    return no_schedule_result(
        problem, method, Status.INFEASIBLE, elapsed, reason,
        solver_status="presolve", trace=(TracePoint(elapsed, None, None, method),), metrics=dict(metrics or {}),
    )


def heuristic_result(
    problem: Problem,
    method: str,
    schedule: Schedule | None,
    started: float,
    *,
    message: str = "",
    bound: float | None = None,
    metrics: dict[str, Any] | None = None,
) -> Result:
    """A ``feasible`` Result for a validated ``schedule``, else ``unknown`` with ``message``.

    ``started`` is the :func:`time.perf_counter` value when the heuristic began.
    """
    from robosched.validate import objective_value, validate

    elapsed = time.perf_counter() - started
    extra = dict(metrics or {})
    if schedule is None:
        return no_schedule_result(
            problem, method, Status.UNKNOWN, elapsed, message or "the heuristic found no schedule",
            bound=bound, solver_status="no_schedule", trace=(TracePoint(elapsed, None, bound, method),), metrics=extra,
        )
    violations = validate(problem, schedule)
    if violations:  # a bug in the heuristic: never label it feasible
        listed = "; ".join(str(v) for v in violations[:5])
        return heuristic_result(
            problem, method, None, started, message=f"internal error, schedule rejected: {listed}", bound=bound
        )
    value = objective_value(problem, schedule)
    result = Result(
        method=method,
        status=Status.FEASIBLE,
        kind=problem.kind,
        instance=problem.name,
        objective=value,
        bound=bound,
        runtime_s=elapsed,
        schedule=schedule,
        solver_status="heuristic",
        message=message,
        trace=(TracePoint(elapsed, value, bound, method),),
        metrics=extra,
    )
    # A cheap bound above the heuristic's own schedule is a bug in the bound: reported
    # (status unknown, both numbers in the message), never silently dropped.
    return bound_below_objective(result)
