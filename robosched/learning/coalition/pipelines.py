"""Method ``dbgm+cpsat``: the DBGM schedule at once, then CP-SAT with it as a complete hint.

Like ``gnn+cpsat`` for temporal problems: the learned policy answers in milliseconds;
:func:`robosched.formulations.cpsat.coalition.add_hint` turns its schedule into a hint
for every variable, so CP-SAT starts from that incumbent. The trace has both stages on
one clock (a ``dbgm`` point, then CP-SAT's ``cpsat`` points); the time limit covers both.
If DBGM gets stuck, CP-SAT runs cold (with a caller's ``warm_start`` if given). The
result's objective is never worse than DBGM's: CP-SAT keeps the hinted solution, and
should it return nothing in the time left, the DBGM schedule stands.
"""

from __future__ import annotations

import os
import time
from dataclasses import replace
from typing import Any

from robosched.formulations.cpsat import coalition as cpsat_coalition
from robosched.learning import handoff
from robosched.learning.coalition import policy
from robosched.problems.coalition import CoalitionProblem
from robosched.result import Result, Status
from robosched.settings import SolveSettings

METHOD = "dbgm+cpsat"
#: the most of the time limit the DBGM stage (its rollout and sampled rollouts) may take;
#: CP-SAT gets the rest. Why: sampling alone may fill any limit (18 tasks: 32 rollouts took
#: 0.5-1 s on two shared cores), which left CP-SAT nothing and ended past the limit
DBGM_SHARE = 0.5


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: CoalitionProblem,
    settings: SolveSettings,
    *,
    checkpoint: str | os.PathLike[str] | None = None,
    **options: Any,
) -> Result:
    """DBGM (options ``matching``, ``subteams``, ``portfolio``, ``samples``, ``noise``), then CP-SAT (the other options are
    CP-SAT parameters). DBGM gets at most :data:`DBGM_SHARE` of the limit, CP-SAT what is
    left (not started with less than :data:`~robosched.learning.handoff.EXACT_MIN_S`)."""
    t0 = settings.started
    matching = options.pop("matching", policy.DEFAULT_MATCHING)
    subteams = options.pop("subteams", policy.DEFAULT_SUBTEAMS)
    portfolio = options.pop("portfolio", False)
    samples = options.pop("samples", policy.DEFAULT_SAMPLES)
    noise = options.pop("noise", policy.DEFAULT_NOISE)
    policy.check_options(matching, subteams)
    first = policy.solve(
        problem, settings.stage(float(settings.time_limit) * DBGM_SHARE), matching=matching,
        subteams=subteams, checkpoint=checkpoint, portfolio=portfolio, samples=samples, noise=noise,
    )
    dbgm_time = time.perf_counter() - t0
    if first.status is Status.INFEASIBLE:
        return replace(first, method=METHOD, runtime_s=dbgm_time)
    metrics = {"dbgm_s": dbgm_time, "dbgm_objective": first.objective, "matching": matching, "subteams": subteams}
    remaining = settings.left()
    if remaining < handoff.EXACT_MIN_S:
        return handoff.without_solver(first, method=METHOD, stage="dbgm", t0=t0, left=remaining, metrics=metrics)
    # the cpsat method's own path (presolve, build, the hint, the search): its time limit
    # covers the model's building too
    hint = first.schedule if first.schedule is not None else settings.warm_start
    second = cpsat_coalition.solve(problem, settings.stage(remaining, warm_start=hint), **options)
    if second.status is Status.INFEASIBLE and second.solver_status == "presolve":
        return replace(second, method=METHOD)
    return handoff.join(
        first, second, method=METHOD, stage="dbgm", t0=t0, first_time=dbgm_time, remaining=remaining, metrics=metrics,
    )
