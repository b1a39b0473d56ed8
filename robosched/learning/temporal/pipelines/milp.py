"""Method ``gnn+milp``: the GNN schedule as the temporal MILP's MIP start.

Why: the temporal MILP's bound is good but HiGHS finds poor incumbents or none on
larger instances, so its gap is mostly the missing incumbent (see
docs/studies/temporal-milp-start.md). The GNN's
complete schedule (validated) gives HiGHS an incumbent at once and the big-M horizon of
that schedule, so the gap becomes the distance from that incumbent (and what HiGHS
improves on it) to the MILP's bound. Plain ``milp`` stays the formulation alone, so the
two can be compared; ``milp -O start_heuristic=gnn`` is the same start with the
heuristic's smaller budget. The trace has the ``gnn`` point, then HiGHS's points; the
time limit covers both; if the GNN fails the MILP runs cold.

Then, by default, a large-neighbourhood search on the same MILP (option ``lns``, default
``true``; :mod:`robosched.formulations.milp.temporal_lns`). Why: HiGHS proves this
model's bound at its root (on the held-out medium and large instances measured it equals
CP-SAT's proven optimum), yet its branch and bound barely moves the start. So the MILP
stage gets a share of the time (option ``bound_share``, default a quarter, and at least
3 s or half of what is left) for its bound, and the rest goes to HiGHS re-optimising a
few tasks at a time from the incumbent, stopping as soon as it meets that bound (a proof:
``optimal``). Its points are ``lns`` in the trace. Where the GNN's rollout dead-ends,
sampled rollouts (up to half the time left) look for a start first. ``-O lns=false``
gives the GNN start and one MILP solve alone.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import replace
from typing import Any

from robosched import errors, seeded
from robosched.errors import InputError
from robosched.formulations.milp import temporal_lns
from robosched.formulations.milp.common import check_highs_options
from robosched.learning import handoff
from robosched.learning.temporal import policy
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status, TracePoint
from robosched.settings import SolveSettings

METHOD = "gnn+milp"
BOUND_SHARE = 0.25  # of the time after the rollout, for the MILP's own solve (its bound)
FALLBACK_SAMPLES = 64  # sampled rollouts tried when the GNN's own rollout dead-ends


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TemporalProblem,
    settings: SolveSettings,
    *,
    checkpoint: str | os.PathLike[str] | None = None,
    **options: Any,
) -> Result:
    """GNN rollout (option ``max_backtracks``), then the MILP with its schedule as MIP
    start (a caller's ``warm_start`` when the GNN fails), then the MILP's neighbourhood
    search (options ``lns``, ``bound_share``); other options go to the MILP."""
    t0 = settings.started
    max_backtracks = options.pop("max_backtracks", policy.DEFAULT_BACKTRACKS)
    lns = options.pop("lns", True)
    if not isinstance(lns, bool):
        raise InputError("lns", f"must be true or false, got {lns!r}")
    share = errors.share(options.pop("bound_share", BOUND_SHARE), "bound_share")
    # the rest goes to the MILP: a misspelt name is refused before the GNN runs
    check_highs_options(options, (*seeded.OWN_OPTIONS, "max_backtracks", "lns", "bound_share"),
                        options.get("solver", "highs"))
    # the whole limit: the MILP needs a start more than time (HiGHS alone rarely finds one
    # from 90 tasks on), and gets what the rollout leaves (not started with under EXACT_MIN_S)
    first = policy.solve(problem, settings.stage(settings.time_limit), checkpoint=checkpoint,
                         max_backtracks=max_backtracks)
    fallback = False
    if first.status is Status.UNKNOWN and first.solver_status != "TIME_LIMIT" and lns and settings.warm_start is None:
        # a dead end: sampled rollouts (up to half the time left) until one completes, since
        # the search needs a start and HiGHS alone rarely finds one from 90 tasks on
        budget = 0.5 * (float(settings.time_limit) - (time.perf_counter() - t0))
        if budget > 0.5:
            sampled = policy.solve_sampled(problem, time_limit=budget, seed=settings.seed, threads=settings.threads,
                                           checkpoint=checkpoint, max_backtracks=max_backtracks,
                                           samples=FALLBACK_SAMPLES)
            if sampled.schedule is not None:
                first, fallback = sampled, True
    gnn_time = time.perf_counter() - t0
    if first.status is Status.INFEASIBLE:  # a proof (the STN alone is inconsistent): nothing to start
        return replace(first, method=METHOD, runtime_s=gnn_time)
    start = first.schedule if first.schedule is not None else settings.warm_start
    metrics = {"gnn_s": gnn_time, "gnn_objective": first.objective, "gnn_sampled_start": fallback}
    remaining = settings.left()
    if remaining < handoff.EXACT_MIN_S:
        return handoff.without_solver(first, method=METHOD, stage="gnn", t0=t0, left=remaining, metrics=metrics,
                                      solver="milp")
    milp_time = max(share * remaining, min(3.0, 0.5 * remaining)) if lns else remaining
    second = seeded.temporal_milp(problem, settings.stage(milp_time, warm_start=start), **options)
    result = handoff.join(
        first, second, method=METHOD, stage="gnn", t0=t0, first_time=gnn_time, remaining=milp_time,
        metrics=metrics, solver="milp",
    )
    if lns and result.status is Status.FEASIBLE:
        result = _neighbourhood_search(problem, result, t0=t0, time_limit=float(settings.time_limit), seed=settings.seed,
                                       threads=settings.threads)
    return result


def _neighbourhood_search(
    problem: TemporalProblem, result: Result, *, t0: float, time_limit: float, seed: int, threads: int | None,
) -> Result:
    """``result`` improved by the MILP's neighbourhood search in the time left; optimal
    when the search meets the MILP's proven bound."""
    left = time_limit - (time.perf_counter() - t0)
    if left < 0.1 or result.schedule is None:
        return result
    t_lns = time.perf_counter() - t0
    out = temporal_lns.improve(problem, result.schedule, time_limit=left, bound=result.bound, seed=seed,
                               threads=1 if threads is None else threads)
    trace = list(result.trace) + [TracePoint(t_lns + p.time, p.objective, result.bound, "lns") for p in out.trace]
    metrics = {**dict(result.metrics), "lns_s": round(time.perf_counter() - t0 - t_lns, 3), "lns_rounds": out.rounds,
               "lns_improvements": out.improvements, "lns_objective": out.makespan}
    changes: dict[str, Any] = {"trace": tuple(trace), "metrics": metrics, "runtime_s": time.perf_counter() - t0}
    if result.objective is None or out.makespan < result.objective:
        changes.update(schedule=out.schedule, objective=out.makespan,
                       message=f"neighbourhood search improved the MILP's incumbent to {out.makespan:g}")
    if result.bound is not None and out.makespan <= math.ceil(result.bound - 1e-6):
        changes.update(status=Status.OPTIMAL,
                       message=f"the neighbourhood search met the MILP's proven bound {result.bound:g}")
    return replace(result, **changes)
