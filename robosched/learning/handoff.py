"""Joining a learned policy's schedule and the CP-SAT run it seeded into one result.

Why one place: ``dbgm+cpsat``, ``dqn+cpsat`` and ``gnn+milp`` end the same way. The trace holds both
stages on one clock (the policy's point, then CP-SAT's points shifted by when CP-SAT
started), the metrics add the policy's time and objective, a failed policy is said in
the message (CP-SAT then ran cold), and the policy's schedule stands when CP-SAT found
nothing better in the time left, so the result is never worse than the policy's.
(``gnn+cpsat`` adds horizon cuts with their own proofs and keeps its own ending.)
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

from robosched.heuristics.common import TIME_LIMIT_MESSAGE
from robosched.result import Result, Status, TracePoint

#: a solver stage is not begun with less than this left of the limit: building its model
#: alone takes longer, so it could only end past the limit (and find nothing)
EXACT_MIN_S = 0.05


def without_solver(
    first: Result, *, method: str, stage: str, t0: float, left: float, metrics: dict[str, Any], solver: str = "cpsat",
) -> Result:
    """The ``method`` result when the policy stage ``first`` left less than
    :data:`EXACT_MIN_S` for the ``solver`` stage, which is then not started: the policy's
    schedule (``feasible``), or ``unknown`` with the heuristics' time-limit message (the
    instance may well be feasible: running out of time proves nothing)."""
    skipped = f"{solver} not started: {left:.2f} s of the limit left after {stage}"
    base = {"method": method, "runtime_s": time.perf_counter() - t0, "metrics": {**dict(first.metrics), **metrics}}
    if first.schedule is not None:
        return replace(first, status=Status.FEASIBLE, bound=None, message=skipped, **base)
    reason = first.message or "no schedule"
    message = reason if reason.startswith(TIME_LIMIT_MESSAGE) else f"{TIME_LIMIT_MESSAGE} ({stage}: {reason})"
    return replace(first, status=Status.UNKNOWN, objective=None, bound=None, solver_status="TIME_LIMIT",
                   message=f"{message}; {skipped}", **base)


def join(
    first: Result,
    second: Result,
    *,
    method: str,
    stage: str,
    t0: float,
    first_time: float,
    remaining: float,
    metrics: dict[str, Any],
    solver: str = "cpsat",
) -> Result:
    """The ``method`` result of policy stage ``first`` (named ``stage``, done after
    ``first_time`` s) and solver stage ``second`` (``solver``: ``cpsat``, or ``milp`` for
    ``gnn+milp``; given ``remaining`` s), both timed from ``t0``; ``metrics`` are added
    to the solver's."""
    offset = time.perf_counter() - t0 - second.runtime_s
    trace = [TracePoint(first_time, first.objective, None, stage)] if first.objective is not None else []
    trace += [TracePoint(offset + p.time, p.objective, p.bound, solver) for p in second.trace]
    message = second.message
    if first.schedule is None:
        message = f"{stage} got no schedule ({first.message}); {solver} ran cold" + (f"; {message}" if message else "")
    result = replace(
        second, method=method, runtime_s=time.perf_counter() - t0, trace=tuple(trace),
        metrics={**dict(second.metrics), **metrics}, message=message,
    )
    worse = first.objective is not None and second.objective is not None and second.objective > first.objective + 1e-9
    if first.schedule is not None and (not second.status.has_schedule or worse):
        result = replace(
            result, status=Status.FEASIBLE, schedule=first.schedule, objective=first.objective,
            bound=second.bound if second.status.has_schedule else None, source=first.source,
            message=f"{solver} found no better schedule in {remaining:.2f} s; {second.message}".rstrip("; "),
        )
    return result
