"""The settings every method takes: one frozen :class:`SolveSettings` value.

Why a module of its own, below the methods: formulations, heuristics and learned
policies all receive it, and none of them should import the method registry above them
to name the type.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from robosched.problems import Schedule


@dataclass(frozen=True)
class SolveSettings:
    """The arguments every method takes, checked once by :func:`robosched.solve.solve`.

    Why one value: the five common arguments and the clock they start are written once
    here, not repeated at the top of every method. ``threads`` is explicit (``None``
    already resolved to :func:`robosched.threads.default_threads`), so every backend runs
    with a known count; ``started`` is the :func:`time.perf_counter` value the time limit
    counts from (when the settings were made, unless given).
    """

    time_limit: float = 10.0
    warm_start: Schedule | None = None
    seed: int = 0
    threads: int = 1
    log: bool = False
    started: float = field(default_factory=time.perf_counter, compare=False)

    @classmethod
    def checked(cls, time_limit: float = 10.0, warm_start: Schedule | None = None, seed: int = 0,
                threads: int | None = None, log: bool = False) -> SolveSettings:
        """The settings with the time limit and thread count checked (``threads=None``:
        the default count); bad values raise :class:`~robosched.errors.InputError`."""
        from robosched.problems.common import check_time_limit
        from robosched.threads import resolve_threads

        return cls(check_time_limit(time_limit, "time_limit"), warm_start, seed, resolve_threads(threads), log)

    def deadline(self) -> float:
        """The :func:`time.perf_counter` value at which the run must stop: every method
        checks it inside its loops (model building counts too), so each returns within its
        limit with its best schedule so far or ``unknown``."""
        return self.started + float(self.time_limit)

    def left(self) -> float:
        """Seconds left of the time limit now, never negative. Why no floor: a stage given
        more than is left ends past the caller's limit; one given too little is not started
        (:data:`robosched.learning.handoff.EXACT_MIN_S`)."""
        return max(0.0, self.deadline() - time.perf_counter())

    def stage(self, time_limit: float, *, warm_start: Schedule | None = None) -> SolveSettings:
        """The settings for a stage that starts now with ``time_limit`` seconds (a hand-off
        calling another method): same seed, threads and log."""
        return SolveSettings(time_limit, warm_start, self.seed, self.threads, self.log)


__all__ = ["SolveSettings"]
