"""Method ``gnn+cpsat``: the GNN schedule at once, then CP-SAT warm-started from it.

Why: the GNN answers in milliseconds; handed to CP-SAT as a complete hint it gives the
exact model an incumbent from the start, so the anytime curve begins at the GNN's
makespan instead of at CP-SAT's first solution. The trace shows both stages: one point
with stage ``"gnn"``, then CP-SAT's points (stage ``"cpsat"``) on the same clock. The
time limit covers both. If the GNN fails, CP-SAT runs cold with the time that is left.
"""

from __future__ import annotations

import os
import time
from dataclasses import replace
from typing import Any

from robosched.formulations.cpsat import temporal as cpsat_temporal
from robosched.learning import policy
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status, TracePoint

METHOD = "gnn+cpsat"


def solve(
    problem: TemporalProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    checkpoint: str | os.PathLike[str] | None = None,
    **options: Any,
) -> Result:
    """GNN rollout, then ``robosched.formulations.cpsat.temporal.solve`` with its schedule
    as the warm start (a caller's ``warm_start`` is used instead when the GNN fails).
    Option ``max_backtracks`` goes to the GNN stage, the other options to CP-SAT."""
    t0 = time.perf_counter()
    max_backtracks = options.pop("max_backtracks", policy.DEFAULT_BACKTRACKS)
    first = policy.solve(
        problem, time_limit=time_limit, seed=seed, threads=threads, log=log, checkpoint=checkpoint,
        max_backtracks=max_backtracks,
    )
    gnn_time = time.perf_counter() - t0
    if first.status is Status.INFEASIBLE:
        return replace(first, method=METHOD, runtime_s=gnn_time)
    hint = first.schedule if first.schedule is not None else warm_start
    remaining = max(0.05, float(time_limit) - gnn_time)
    second = cpsat_temporal.solve(
        problem, time_limit=remaining, warm_start=hint, seed=seed, threads=threads, log=log, **options
    )
    trace = [TracePoint(gnn_time, first.objective, None, "gnn")] if first.objective is not None else []
    trace += [TracePoint(gnn_time + p.time, p.objective, p.bound, "cpsat") for p in second.trace]
    runtime = time.perf_counter() - t0
    metrics = {**dict(second.metrics), "gnn_s": gnn_time, "gnn_makespan": first.objective}
    message = second.message
    if first.schedule is None:
        message = f"gnn failed ({first.message}); cpsat ran cold" + (f"; {message}" if message else "")
    result = replace(
        second, method=METHOD, runtime_s=runtime, trace=tuple(trace), metrics=metrics, message=message
    )
    if not second.status.has_schedule and second.status is not Status.INFEASIBLE and first.schedule is not None:
        # CP-SAT gave nothing usable in the time left: the GNN schedule stands
        result = replace(
            result, status=Status.FEASIBLE, schedule=first.schedule, objective=first.objective,
            message=f"cpsat found no better schedule in {remaining:.2f} s; {second.message}",
        )
    return result
