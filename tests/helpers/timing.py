"""A solve timed on the wall clock, for the tests that hold a method to its time limit.

Why a helper: the first call of a method in a process pays for imports and one-off set-up
(on the method's clock, so its limit leaves less time for the search), so a test that measures
the limit itself warms up first, the same way every time; and the measured span is the
``solve`` call alone."""

from __future__ import annotations

import time
from typing import Any

from robosched.problems import Problem
from robosched.result import Result
from robosched.solve import solve

WARM_UP_LIMIT_S = 0.01


def timed_solve(
    problem: Problem, method: str, time_limit: float, *, warm_up: bool = False, **options: Any
) -> tuple[Result, float]:
    """``solve(problem, method, time_limit=time_limit, **options)`` and the seconds it took;
    with ``warm_up``, one unmeasured solve at :data:`WARM_UP_LIMIT_S` seconds first."""
    if warm_up:
        solve(problem, method, time_limit=WARM_UP_LIMIT_S, **options)
    t0 = time.perf_counter()
    result = solve(problem, method, time_limit=time_limit, **options)
    return result, time.perf_counter() - t0
