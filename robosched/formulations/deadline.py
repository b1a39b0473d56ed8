"""A build deadline: model building counts towards a method's time limit.

Why: building a CP-SAT or Pyomo model is Python work that no solver time limit bounds. At
1000 tasks x 50 robots the temporal MILP's pairwise rows alone took minutes, and CP-SAT's
model seconds, before the solver saw its limit. Each ``build()`` takes an optional
:class:`Deadline`; the build checks it between its constraint families (its ``FAMILIES``)
and every few rows inside the large ones, and raises :class:`BuildTimeout` once the time
is spent. A method's ``solve()`` turns that into status ``unknown`` (never ``infeasible``:
nothing was proved) with :attr:`BuildTimeout.message`. Without a deadline (a user's
``build()`` for a custom formulation) nothing changes.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

from robosched.result import Result, Status

#: inside a family's loop, the clock is read every this many rows
EVERY = 256

B = TypeVar("B")


class BuildTimeout(Exception):
    """The deadline passed while building: ``built`` of ``total`` constraint families were
    complete (``stage`` says where it stopped, for a message beyond the families, such as
    handing the model to HiGHS)."""

    def __init__(self, built: int, total: int, stage: str = "", why: str = "") -> None:
        self.built, self.total, self.stage, self.why = built, total, stage, why
        super().__init__(self.message)

    @property
    def message(self) -> str:
        """The result's message: where the time ran out, in families built."""
        if self.why:
            return self.why
        where = self.stage or "building the model"
        return f"time limit reached while {where} ({self.built} of {self.total} constraint families built)"


class Deadline:
    """A point on the ``time.perf_counter()`` clock after which a build gives up.

    ``at=None`` never expires (the custom-formulation path). :meth:`tick` is cheap enough
    for a family's inner loop: it reads the clock every :data:`EVERY` calls."""

    def __init__(self, at: float | None, total: int = 0) -> None:
        self.at = at
        self.total = total
        self.built = 0
        self.stage = ""
        self._n = 0

    @property
    def active(self) -> bool:
        return self.at is not None

    def left(self) -> float:
        """Seconds until the deadline (``inf`` without one)."""
        return float("inf") if self.at is None else self.at - time.perf_counter()

    def check(self) -> None:
        """Raise :class:`BuildTimeout` when the deadline has passed."""
        if self.at is not None and time.perf_counter() > self.at:
            raise BuildTimeout(self.built, self.total, self.stage)

    def tick(self) -> None:
        """:meth:`check`, every :data:`EVERY` calls (for a loop over rows or pairs)."""
        if self.at is None:
            return
        self._n += 1
        if self._n >= EVERY:
            self._n = 0
            self.check()

    def give_up(self, why: str) -> None:
        """Raise :class:`BuildTimeout` with ``why`` as its message (an estimate says the
        rest cannot fit, so waiting for the clock would only waste the time left)."""
        raise BuildTimeout(self.built, self.total, self.stage, why)

    def run(self, families: Iterable[tuple[str, Callable[[B], Any]]], b: B) -> None:
        """Run ``families`` in order on ``b``, checking the deadline before each."""
        families = tuple(families)
        self.total = len(families)
        for i, (_name, family) in enumerate(families):
            self.built = i
            self.check()
            family(b)
        self.built = len(families)


def families(*functions: Callable[[B], Any]) -> tuple[tuple[str, Callable[[B], Any]], ...]:
    """A build's ``FAMILIES`` table, ``(name, function)`` in the order given: each name is
    its function's, a leading underscore dropped, so the table cannot name a family other
    than the function it runs."""
    return tuple((f.__name__.lstrip("_"), f) for f in functions)


def deadline_of(deadline: Deadline | float | None) -> Deadline:
    """A :class:`Deadline` from what a ``build()`` was given: one, a ``perf_counter``
    time, or ``None`` (a fresh one that never expires, so it can count families)."""
    if isinstance(deadline, Deadline):
        return deadline
    return Deadline(None if deadline is None else float(deadline))


def timeout_result(
    method: str, kind: str, instance: str, t0: float, exc: BuildTimeout, *, bound: float | None = None
) -> Result:
    """Status ``unknown`` for a build that ran out of time: no schedule, no proof, the
    exception's message; ``runtime_s`` from ``t0``. ``solver_status`` says no solver ran."""
    return Result(
        method=method,
        status=Status.UNKNOWN,
        kind=kind,
        instance=instance,
        bound=bound,
        runtime_s=time.perf_counter() - t0,
        solver_status="BUILD_TIMEOUT",
        message=exc.message,
        metrics={"families_built": exc.built, "families": exc.total},
    )


def build_or_timeout(
    build: Callable[[float], B], at: float, method: str, kind: str, instance: str, t0: float
) -> B | Result:
    """``build(at)``, or where that build ran out of time its :func:`timeout_result`.

    Why: every method that builds under its limit answers a build cut short the same way,
    so the caller only tells a model from a :class:`~robosched.result.Result`."""
    try:
        return build(at)
    except BuildTimeout as exc:
        return timeout_result(method, kind, instance, t0, exc)


__all__ = ["EVERY", "BuildTimeout", "Deadline", "build_or_timeout", "deadline_of", "timeout_result"]
