"""Priority-rule dispatching for transport problems, on the shared dispatcher.

Rules (option ``rule``): ``"mwkr"`` (default) most work remaining — the job with the most
processing left goes first; ``"spt"`` shortest processing time of the operation the hop
serves (hops to buffers or the end station count as 0, so they go first); ``"lwkr"``
least work remaining. The rule picks among the hops that can start earliest.
"""

from __future__ import annotations

import time

from robosched.errors import InputError
from robosched.heuristics.common import heuristic_result
from robosched.heuristics.transport_dispatch import dispatch, lower_bound
from robosched.problems import Schedule, TransportProblem
from robosched.result import Result

RULES = {
    "mwkr": lambda h: (-h.remaining_work,),
    "spt": lambda h: (h.next_work,),
    "lwkr": lambda h: (h.remaining_work,),
}


def solve(
    problem: TransportProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    rule: str = "mwkr",
) -> Result:
    key = RULES.get(rule)
    if key is None:
        raise InputError("rule", f"unknown priority rule {rule!r} (one of {', '.join(RULES)})")
    t0 = time.perf_counter()
    out = dispatch(problem, key)
    return heuristic_result(
        problem, "priority", out.schedule, t0, message=out.message, bound=lower_bound(problem), metrics={"rule": rule}
    )
