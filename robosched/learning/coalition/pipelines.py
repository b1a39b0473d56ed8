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

from robosched.learning import handoff
from robosched.learning.coalition import policy
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Schedule
from robosched.result import Result, Status

METHOD = "dbgm+cpsat"


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: CoalitionProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    checkpoint: str | os.PathLike[str] | None = None,
    **options: Any,
) -> Result:
    """DBGM (options ``matching``, ``subteams``, ``portfolio``, ``samples``, ``noise``), then CP-SAT (the other options are
    CP-SAT parameters)."""
    from robosched.analysis.coalition import presolve_infeasible
    from robosched.formulations.cpsat.coalition import add_hint, build, solve_model

    t0 = time.perf_counter()
    matching = options.pop("matching", policy.DEFAULT_MATCHING)
    subteams = options.pop("subteams", policy.DEFAULT_SUBTEAMS)
    portfolio = options.pop("portfolio", False)
    samples = options.pop("samples", policy.DEFAULT_SAMPLES)
    noise = options.pop("noise", policy.DEFAULT_NOISE)
    policy.check_options(matching, subteams)
    first = policy.solve(
        problem, time_limit=time_limit, seed=seed, threads=threads, log=log, matching=matching, subteams=subteams,
        checkpoint=checkpoint, portfolio=portfolio, samples=samples, noise=noise,
    )
    dbgm_time = time.perf_counter() - t0
    if first.status is Status.INFEASIBLE:
        return replace(first, method=METHOD, runtime_s=dbgm_time)
    presolved = presolve_infeasible(problem, "cpsat")
    if presolved is not None:
        return replace(presolved, method=METHOD)
    hint = first.schedule if first.schedule is not None else warm_start
    cm = build(problem)
    if hint is not None:
        cm.notes.extend(add_hint(cm, hint))
    remaining = max(0.05, float(time_limit) - (time.perf_counter() - t0))
    second = solve_model(cm, time_limit=remaining, seed=seed, threads=threads, log=log, **options)
    return handoff.join(
        first, second, method=METHOD, stage="dbgm", t0=t0, first_time=dbgm_time, remaining=remaining,
        metrics={"dbgm_s": dbgm_time, "dbgm_objective": first.objective, "matching": matching, "subteams": subteams},
    )
