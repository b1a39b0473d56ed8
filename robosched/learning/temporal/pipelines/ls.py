"""Method ``gnn+ls``: the GNN's schedule, then the critical-path local search on it.

Why: the policy's losses are spread over many decisions (CP-SAT completions of its own
partial schedules lose a little at every step of the second half), and one
decision is never revisited by a rollout. A local search over whole schedules revisits
them in milliseconds each (:mod:`robosched.heuristics.temporal_local_search`). It needs
no solver, so the method stays a learned one: the policy's schedule, polished.

The search stops at the time limit or when ``patience`` perturbations in a row found
nothing better. The trace shows both stages on one clock: the GNN's point, then one point
per better schedule (stage ``"ls"``). Where the policy's rollout dead-ends, its sampled
rollouts (Gumbel noise on Q) look for a start first (``metrics.start``: ``"gnn"`` or
``"gnn-sampled"``). If none completes, the search repairs a greedy list schedule that
may miss deadlines (``"repair"``: the policy played no part in that schedule); if that
meets no schedule either, the result is the GNN's (a reason, no schedule). Instances with
general STN edges, which the search's decoder does not cover, get the GNN's schedule as
it is, and the message says so. Robot failures are covered: a task on a failing robot
ends by the failure time.
"""

from __future__ import annotations

import os
import time
from dataclasses import replace
from typing import Any

from robosched.errors import InputError, closest
from robosched.heuristics import temporal_local_search as local_search
from robosched.learning.handoff import EXACT_MIN_S, without_solver
from robosched.learning.temporal import policy
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status, TracePoint
from robosched.settings import SolveSettings

METHOD = "gnn+ls"
#: the most of the time limit the GNN stage may take (its backtracking search can use a
#: whole limit on a dead end; what is left goes to the search)
GNN_SHARE = 0.5
#: where the policy's rollout dead-ends: up to FALLBACK_SAMPLES sampled rollouts, in at
#: most FALLBACK_SHARE of the limit, stopping at the first complete one
FALLBACK_SAMPLES = 64
FALLBACK_SHARE = 0.25
_GNN_OPTIONS = ("max_backtracks", "refresh", "samples", "noise")
#: seconds per task the search leaves for what follows it (its schedule's and the
#: contract's validation: about 0.1 s each at 2,000 tasks)
TAIL_S_PER_TASK = 1e-4


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TemporalProblem,
    settings: SolveSettings,
    *,
    checkpoint: str | os.PathLike[str] | None = None,
    patience: int = local_search.DEFAULT_PATIENCE,
    **options: Any,
) -> Result:
    """The ``gnn`` method (options ``max_backtracks``, ``refresh``, ``samples``, ``noise``
    go to it; ``warm_start`` is not needed), then
    :func:`~robosched.heuristics.temporal_local_search.search` from its schedule (a repair
    from scratch where no rollout completed) for the rest of ``time_limit``, stopping after ``patience`` fruitless perturbations (default
    :data:`~robosched.heuristics.temporal_local_search.DEFAULT_PATIENCE`)."""
    if isinstance(patience, bool) or not isinstance(patience, int) or patience < 1:
        raise InputError("patience", f"must be an integer >= 1, got {patience!r}")
    unknown = sorted(set(options) - set(_GNN_OPTIONS))
    if unknown:
        names = (*_GNN_OPTIONS, "patience")
        raise InputError("options", f"unknown gnn+ls option(s): {', '.join(unknown)}{closest(unknown[0], names)}")
    if not isinstance(problem, TemporalProblem):
        raise InputError("kind", "the gnn+ls method schedules temporal problems only")
    t0 = settings.started
    first = policy.solve(
        problem, settings.stage(float(settings.time_limit) * GNN_SHARE),
        checkpoint=checkpoint, **options,
    )
    start = "gnn"
    if first.schedule is None and first.status is Status.UNKNOWN and first.solver_status != "TIME_LIMIT":
        # the policy's own rollout dead-ended: its sampled rollouts look for a start (the
        # policy still, with Gumbel noise on Q), in up to FALLBACK_SHARE of the limit (not
        # where it ran out of time: a sampled rollout would too)
        budget = min(float(settings.time_limit) * FALLBACK_SHARE, settings.left())
        if budget > 0.05:
            gnn_options = {k: v for k, v in options.items() if k in ("max_backtracks", "noise")}
            sampled = policy.solve_sampled(problem, time_limit=budget, seed=settings.seed, threads=settings.threads,
                                           checkpoint=checkpoint, samples=FALLBACK_SAMPLES, **gnn_options)
            if sampled.schedule is not None:
                first, start = sampled, "gnn-sampled"
    gnn_time = time.perf_counter() - t0
    if first.schedule is None and (first.status is not Status.UNKNOWN or not local_search.supported(problem)):
        return replace(first, method=METHOD, runtime_s=gnn_time)
    if first.schedule is not None and not local_search.supported(problem):
        return replace(
            first, method=METHOD, runtime_s=gnn_time,
            metrics={**dict(first.metrics), "gnn_s": gnn_time, "gnn_makespan": first.objective, "start": start},
            message="the local search does not cover general STN edges; the GNN's schedule as it is",
        )
    left = settings.left()
    if left < EXACT_MIN_S:  # a search (or a repair) begun now could only end past the limit
        return without_solver(first, method=METHOD, stage="gnn", t0=t0, left=left, solver="the local search",
                              metrics={"gnn_s": gnn_time, "gnn_makespan": first.objective, "start": start})
    if first.schedule is None:
        # no rollout of the policy completed: the search repairs a greedy list schedule
        # (its moves, with the deadline overruns first in its key); the policy played no part
        start = "repair"
    left = max(0.0, settings.left() - TAIL_S_PER_TASK * len(problem.tasks))
    out = local_search.search(problem, first.schedule, time_limit=left, patience=patience, seed=settings.seed)
    if out.schedule is None:
        return replace(
            first, method=METHOD, runtime_s=time.perf_counter() - t0,
            message=f"{first.message}; the local search's repair of a greedy start met no schedule in time",
        )
    metrics = {**dict(first.metrics), "gnn_s": gnn_time, "gnn_makespan": first.objective, "start": start}
    gnn_trace = [TracePoint(p.time, p.objective, p.bound, "gnn") for p in first.trace]
    trace = gnn_trace + [TracePoint(gnn_time + s, float(m), None, "ls") for s, m in out.found]
    assert out.makespan is not None
    if settings.log:
        print(f"gnn+ls ({start}): {first.objective} -> {out.makespan} in {out.seconds:.3f} s "
              f"({out.decodings} decodings, {out.rounds} perturbations)")
    metrics.update(ls_s=out.seconds, ls_decodings=out.decodings, ls_rounds=out.rounds,
                   ls_improvements=out.improvements)
    schedule = Schedule(out.schedule.assignments, metadata={"method": METHOD})
    return Result(
        status=Status.FEASIBLE, objective=float(out.makespan), schedule=schedule, solver_status="COMPLETE",
        trace=tuple(trace), metrics=metrics, method=METHOD, kind="temporal", instance=problem.name,
        runtime_s=time.perf_counter() - t0,
    )
