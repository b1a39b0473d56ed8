"""Priority-rule dispatching for transport problems, on the shared dispatcher.

Rules (option ``rule``), none needing due dates:

- ``"mwkr"`` (default) most work remaining: the job with the most processing left first;
- ``"spt"`` shortest processing time of the operation the hop serves (hops to buffers or
  the end station count as 0, so they go first);
- ``"lwkr"`` least work remaining;
- ``"mor"`` most operations remaining (the one served included);
- ``"fdd_mwkr"`` smallest ratio of flow due date to work remaining, FDD/MWKR (FDD: the
  job's processing up to and including the operation served; hops with no work left,
  to the end station, go first).

Option ``scheme`` (see :data:`~robosched.heuristics.transport_dispatch.SCHEMES`): which
hops the rule picks among. The default, :func:`default_scheme`, is ``"non-delay"``
without robots and ``"active"`` with them, as measured (see
docs/studies/transport-classic.md).
"""

from __future__ import annotations

from robosched.errors import InputError
from robosched.heuristics.common import heuristic_result
from robosched.heuristics.transport_dispatch import SCHEMES, Hop, Rule, dispatch, lower_bound
from robosched.problems import TransportProblem
from robosched.result import Result
from robosched.settings import SolveSettings


def _fdd_mwkr(h: Hop) -> tuple:
    if h.remaining_work == 0:
        return (0.0,)
    return ((h.done_work + h.next_work) / h.remaining_work,)


RULES: dict[str, Rule] = {
    "mwkr": lambda h: (-h.remaining_work,),
    "spt": lambda h: (h.next_work,),
    "lwkr": lambda h: (h.remaining_work,),
    "mor": lambda h: (-h.ops_left,),
    "fdd_mwkr": _fdd_mwkr,
}


def default_scheme(problem: TransportProblem) -> str:
    """Non-delay without robots: on classic job shops it is what job_shop_lib does and
    is better for every rule. Active with robots: there non-delay is better for SPT but
    worse for MOR, FIFO and FDD/MWKR on Bilge-Ulusoy (without the return trip), so the
    dispatcher's original scheme stays (see docs/studies/transport-classic.md)."""
    return "active" if problem.has_transport else "non-delay"


def check_scheme(problem: TransportProblem, scheme: str | None) -> str:
    """``scheme`` checked, or the problem's default."""
    if scheme is None:
        return default_scheme(problem)
    if scheme not in SCHEMES:
        raise InputError("scheme", f"unknown generation scheme {scheme!r} (one of {', '.join(SCHEMES)})")
    return scheme


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TransportProblem,
    settings: SolveSettings,
    *,
    rule: str = "mwkr",
    scheme: str | None = None,
) -> Result:
    key = RULES.get(rule)
    if key is None:
        raise InputError("rule", f"unknown priority rule {rule!r} (one of {', '.join(RULES)})")
    scheme = check_scheme(problem, scheme)
    t0 = settings.started
    out = dispatch(problem, key, scheme, deadline=settings.deadline())
    return heuristic_result(
        problem, "priority", out.schedule, t0, message=out.message, bound=lower_bound(problem),
        metrics={"rule": rule, "scheme": scheme},
    )
