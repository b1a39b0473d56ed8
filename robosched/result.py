"""The one result type every method returns (exact, heuristic or learned).

The contract (see README): ``instance, kind, method, status, objective, bound, gap,
runtime_s, schedule``. ``status`` is ours (``optimal``/``feasible``/``infeasible``/
``unknown``); ``solver_status`` keeps the backend's own termination word beside it, and
``bound`` is kept even when no schedule was found. ``source`` says where the schedule
came from: ``"solver"`` (the method's own search), ``"warm_start"`` (the user's start,
returned because the solver found nothing better in time) or ``"fallback"`` (a plan the
method built to have something, e.g. the transport serial plan); the report counts only
``"solver"`` schedules as solved by the method. The contract is enforced for every
method in one place, :mod:`robosched.contract`, which also stamps
``instance_fingerprint`` (:mod:`robosched.identity`): the content of the instance the
result was checked against, so a result file is never taken for another instance of the
same name.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from robosched.problems.schedule import Schedule


class Status(enum.StrEnum):
    OPTIMAL = "optimal"
    FEASIBLE = "feasible"
    INFEASIBLE = "infeasible"
    UNKNOWN = "unknown"

    @property
    def has_schedule(self) -> bool:
        return self in (Status.OPTIMAL, Status.FEASIBLE)


@dataclass(frozen=True, slots=True)
class TracePoint:
    """An anytime improvement: at ``time`` s the incumbent was ``objective``, bound ``bound``."""

    time: float
    objective: float | None
    bound: float | None
    stage: str = ""


SOURCES = ("solver", "warm_start", "fallback")


def relative_gap(objective: float | None, bound: float | None) -> float | None:
    """(objective - bound) / |objective|, 0 when both are 0; ``None`` if either is missing.

    Never clipped: a negative gap (a bound above the objective) is a bug to show, and
    :mod:`robosched.contract` turns such a result into ``unknown``.
    """
    if objective is None or bound is None or math.isnan(objective) or math.isnan(bound):
        return None
    if objective == bound:
        return 0.0
    if objective == 0:
        return None
    return (objective - bound) / abs(objective)


@dataclass(frozen=True)
class Result:
    method: str
    status: Status
    kind: str = ""
    instance: str = ""
    objective: float | None = None
    bound: float | None = None
    runtime_s: float = 0.0
    schedule: Schedule | None = None
    solver_status: str = ""
    message: str = ""
    trace: tuple[TracePoint, ...] = ()
    metrics: Mapping[str, Any] = field(default_factory=dict)
    source: str = "solver"
    instance_fingerprint: str = ""  # robosched.identity.fingerprint of the instance; "" in older files

    @property
    def gap(self) -> float | None:
        """:func:`relative_gap`; for a maximised (custom) objective, (bound - objective) / |objective|."""
        if self.metrics.get("objective_sense") == "maximize" and self.objective is not None and self.bound is not None:
            return relative_gap(-self.objective, -self.bound)
        return relative_gap(self.objective, self.bound)

    def to_dict(self) -> dict[str, Any]:
        return {
            "instance": self.instance,
            "instance_fingerprint": self.instance_fingerprint,
            "kind": self.kind,
            "method": self.method,
            "status": str(self.status),
            "objective": self.objective,
            "bound": self.bound,
            "gap": self.gap,
            "runtime_s": self.runtime_s,
            "solver_status": self.solver_status,
            "message": self.message,
            "source": self.source,
            "metrics": dict(self.metrics),
            "trace": [
                {"time": p.time, "objective": p.objective, "bound": p.bound, "stage": p.stage} for p in self.trace
            ],
            "schedule": None if self.schedule is None else self.schedule.to_dict(),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Result:
        sched = data.get("schedule")
        return cls(
            method=str(data.get("method", "")),
            status=Status(data.get("status", "unknown")),
            kind=str(data.get("kind", "")),
            instance=str(data.get("instance", "")),
            objective=_claimed_number(data, "objective"),
            bound=_claimed_number(data, "bound"),
            runtime_s=float(data.get("runtime_s", 0.0)),
            schedule=None if sched is None else Schedule.from_dict(sched),
            solver_status=str(data.get("solver_status", "")),
            message=str(data.get("message", "")),
            trace=tuple(
                TracePoint(p["time"], p.get("objective"), p.get("bound"), p.get("stage", ""))
                for p in data.get("trace", [])
            ),
            metrics=dict(data.get("metrics", {})),
            source=str(data.get("source", "solver")),
            instance_fingerprint=_claimed_fingerprint(data),
        )


def _claimed_number(data: Mapping[str, Any], key: str) -> float | None:
    """A result file's ``objective`` or ``bound``: a number or null. Anything else (text,
    a boolean, NaN) is refused here, so checks of the file's claims never meet it."""
    from robosched.errors import InputError

    value = data.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or (isinstance(value, float) and math.isnan(value)):
        raise InputError(key, f"must be a number or null, got {value!r}"[:200])
    try:
        float(value)
    except OverflowError:
        raise InputError(key, "is too large for a number robosched computes with") from None
    return value


def _claimed_fingerprint(data: Mapping[str, Any]) -> str:
    """A result file's ``instance_fingerprint``: text, or missing in files older than it."""
    from robosched.errors import InputError

    value = data.get("instance_fingerprint") or ""
    if not isinstance(value, str):
        raise InputError("instance_fingerprint", f"must be text, got {value!r}"[:200])
    return value
