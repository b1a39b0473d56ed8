"""Methods that start from another registered method's schedule: the temporal MILP with
its ``start_heuristic`` option.

Why above the formulations: choosing and running a method by name is the registry's
job (:mod:`robosched.solve`), so a formulation only ever receives the schedule, as a
``warm_start`` (the way ``gnn+milp`` hands its rollout to the MILP).
"""

from __future__ import annotations

import time
from typing import Any

from robosched.formulations.milp import temporal as milp_temporal
from robosched.formulations.milp.common import check_highs_options
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result

#: the options of :func:`temporal_milp` that are not HiGHS's
OWN_OPTIONS = (*milp_temporal.OWN_OPTIONS, "start_heuristic")


def heuristic_start(
    problem: TemporalProblem, start_heuristic: str, *, time_limit: float, seed: int
) -> Schedule | None:
    """The validated schedule of registered method ``start_heuristic`` on ``problem``,
    run within a tenth of ``time_limit`` (at most 5 s) on one thread; ``None`` if it has none."""
    from robosched.solve import solve

    budget = min(5.0, 0.1 * float(time_limit))
    h = solve(problem, start_heuristic, time_limit=budget, seed=seed, threads=1)
    return h.schedule if h.schedule is not None and h.status.has_schedule else None


# registered in robosched.methods; the call is robosched.methods.registry.Method
def temporal_milp(
    problem: TemporalProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    solver: str = "highs",
    horizon: int | None = None,
    start_heuristic: str | None = None,
    **solver_options: Any,
) -> Result:
    """The ``milp`` method of the temporal kind: :func:`robosched.formulations.milp.temporal.solve`,
    first seeded by ``start_heuristic`` where given.

    ``start_heuristic`` (e.g. ``"priority"`` or ``"tercio"``, any registered temporal
    method): when no ``warm_start`` is given, run it first (within a tenth of the time
    limit, at most 5 s) and use its validated schedule as MIP start and horizon. HiGHS
    often proves a tight bound early but struggles to find incumbents on this model, so
    this helps a lot; it is off by default so that "milp" measures the formulation alone.
    """
    t0 = time.perf_counter()  # the heuristic's time counts against the limit
    check_highs_options(solver_options, OWN_OPTIONS, solver)  # before any work
    if warm_start is None and start_heuristic:
        warm_start = heuristic_start(problem, start_heuristic, time_limit=time_limit, seed=seed)
    return milp_temporal.solve(problem, time_limit=time_limit, warm_start=warm_start, seed=seed, threads=threads,
                               log=log, solver=solver, horizon=horizon, started=t0, **solver_options)


__all__ = ["OWN_OPTIONS", "heuristic_start", "temporal_milp"]
