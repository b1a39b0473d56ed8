"""FIFO for transport problems (the IFAC paper's baseline), made executable.

First in, first out: among the hops that can start earliest (see
:mod:`robosched.heuristics.transport_dispatch`), the job that has waited longest in its
current queue goes first — without robots, earliest arrival first at each machine. Unlike
the paper's FIFO it respects robots, empty and loaded travel, blocking, buffers, zones and
move conflicts, so its schedules pass the validator (the paper's could not be executed).
"""

from __future__ import annotations

from robosched.heuristics.common import heuristic_result
from robosched.heuristics.transport_dispatch import Hop, dispatch, lower_bound
from robosched.heuristics.transport_priority import check_scheme
from robosched.problems import TransportProblem
from robosched.result import Result
from robosched.settings import SolveSettings


def first_in(hop: Hop) -> tuple:
    return (hop.waiting_since,)


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TransportProblem,
    settings: SolveSettings,
    *,
    scheme: str | None = None,
) -> Result:
    """``scheme``: which hops FIFO picks among (as for the priority rules; on classic job
    shops both schemes gave the same schedules)."""
    scheme = check_scheme(problem, scheme)
    t0 = settings.started
    out = dispatch(problem, first_in, scheme, deadline=settings.deadline())
    return heuristic_result(
        problem, "fifo", out.schedule, t0, message=out.message, bound=lower_bound(problem), metrics={"scheme": scheme}
    )
