"""Methods that start from another registered method's schedule: the temporal MILP with
its ``start_heuristic`` option.

Why above the formulations: choosing and running a method by name is the registry's
job (:mod:`robosched.solve`), so a formulation only ever receives the schedule, as a
``warm_start`` (the way ``gnn+milp`` hands its rollout to the MILP).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from robosched.formulations.milp import temporal as milp_temporal
from robosched.formulations.milp.common import check_highs_options
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result
from robosched.settings import SolveSettings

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
    settings: SolveSettings,
    *,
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
    check_highs_options(solver_options, OWN_OPTIONS, solver)  # before any work
    if settings.warm_start is None and start_heuristic:  # its time counts against the limit (settings.started)
        start = heuristic_start(problem, start_heuristic, time_limit=settings.time_limit, seed=settings.seed)
        settings = replace(settings, warm_start=start)
    return milp_temporal.solve(problem, settings, solver=solver, horizon=horizon, **solver_options)


__all__ = ["OWN_OPTIONS", "heuristic_start", "temporal_milp"]
