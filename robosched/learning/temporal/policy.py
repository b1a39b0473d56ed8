"""Method ``gnn``: a shipped RoboGNN checkpoint's schedule for a temporal problem.

Which one: option ``checkpoint`` (a name of :data:`SHIPPED` or a file); by default the
distilled narrow network from :data:`FAST_FROM_TASKS` tasks on and the original one below
(:func:`default_checkpoint`; ``metrics.checkpoint`` says which ran).

The policy's rollout recovers from dead ends by a bounded backtracking search over its
own Q ranking (option ``max_backtracks``, default
:data:`~robosched.learning.temporal.rollout.DEFAULT_BACKTRACKS`; ``max_backtracks=0`` is the plain
greedy rollout); the search also stops at ``time_limit``.

The checkpoint (``checkpoints/temporal_gnn.pt``) is read with ``torch.load(...,
weights_only=True)``: a state_dict and plain dicts (format, version, training settings,
history), nothing executable. A failed rollout is ``unknown`` with the reason (the
instance may still be feasible); a problem whose temporal constraints alone have no
solution is ``infeasible`` (that is a proof), and so is one where robot failures leave
some task no robot that can end it in time. Robot failures are honoured: the rollout's
state offers a robot only tasks it can end before it fails. torch is imported with this
module (as ortools is with the CP-SAT models), so its import is not on the solve clock.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch  # noqa: F401  (imported with the method, like ortools for cpsat: not on the solve clock)

from robosched.analysis.temporal import failure_infeasibility
from robosched.errors import InputError, closest
from robosched.learning.temporal.rollout import DEFAULT_BACKTRACKS, rollout
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status, TracePoint
from robosched.settings import SolveSettings

METHOD = "gnn"
CHECKPOINT = Path(__file__).parent.with_name("checkpoints") / "temporal_gnn.pt"
#: the shipped checkpoints by name (option ``checkpoint``): ``default``, the imitation and
#: DAgger network of width 64; ``fast``, a width-32, 4-head network distilled from it
#: (:mod:`robosched.learning.temporal.distill`), whose forward pass takes under half the time
SHIPPED = {"default": CHECKPOINT, "fast": CHECKPOINT.with_name("temporal_gnn_fast.pt")}
#: from this many tasks a caller that names no checkpoint gets ``fast``, below it ``default``.
#: Why there: from ScheduleNet's large groups on the distilled network is as good or
#: better and faster; below, it is mixed and rollouts are fast anyway (see
#: docs/studies/temporal-distilled.md)
FAST_FROM_TASKS = 60


def default_checkpoint(problem: TemporalProblem) -> str:
    """The shipped network a caller gets for ``problem`` when it names none (see
    :data:`FAST_FROM_TASKS`)."""
    return "fast" if len(problem.tasks) >= FAST_FROM_TASKS else "default"


def load_model(path: str | os.PathLike[str] | None = None) -> tuple[Any, dict[str, Any]]:
    """The policy network of ``path`` (a shipped name of :data:`SHIPPED` or a file;
    default: the shipped checkpoint) and its settings."""
    from robosched.learning.checkpoint_io import load_model as load_checkpoint_model

    if isinstance(path, str) and path in SHIPPED:
        path = SHIPPED[path]
    return load_checkpoint_model(path, CHECKPOINT, "robosched.learning.temporal.train", "robosched train temporal")


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TemporalProblem,
    settings: SolveSettings,
    *,
    checkpoint: str | os.PathLike[str] | None = None,
    max_backtracks: int = DEFAULT_BACKTRACKS,
    refresh: int = 1,
    samples: int = 0,
    noise: float = 1.0,
    stop_at_first: bool = False,
    **options: Any,
) -> Result:
    """RoboGNN rollout with up to ``max_backtracks`` dead-end recoveries (0: greedy) within
    ``time_limit`` (``warm_start`` is not needed); ``samples``: that many more rollouts that
    rank by ``Q + noise * Gumbel`` (seeded by ``seed``), the best schedule kept, while time
    is left (0, the default: the policy's own deterministic schedule);
    ``refresh``: score the state every ``refresh`` decisions (see
    :func:`~robosched.learning.temporal.rollout.rollout`; 1, the default, every decision);
    ``stop_at_first``: stop sampling at the first complete schedule (for a caller that
    needs any start where the deterministic rollout dead-ends, e.g. ``gnn+milp``)."""
    if isinstance(max_backtracks, bool) or not isinstance(max_backtracks, int) or max_backtracks < 0:
        raise InputError("max_backtracks", f"must be an integer >= 0, got {max_backtracks!r}")
    if isinstance(refresh, bool) or not isinstance(refresh, int) or refresh < 1:
        raise InputError("refresh", f"must be an integer >= 1, got {refresh!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0:
        raise InputError("samples", f"must be an integer >= 0, got {samples!r}")
    if isinstance(noise, bool) or not isinstance(noise, int | float) or not noise > 0:
        raise InputError("noise", f"must be a number > 0, got {noise!r}")
    if not isinstance(stop_at_first, bool):
        raise InputError("stop_at_first", f"must be true or false, got {stop_at_first!r}")
    if options:
        names = ("checkpoint", "max_backtracks", "refresh", "samples", "noise", "stop_at_first")
        first = sorted(options)[0]
        raise InputError("options", f"unknown gnn option(s): {', '.join(sorted(options))}{closest(first, names)}")
    if not isinstance(problem, TemporalProblem):
        raise InputError("kind", "the gnn method schedules temporal problems only")
    return _run(problem, time_limit=settings.time_limit, seed=settings.seed, threads=settings.threads, log=settings.log,
                checkpoint=checkpoint, max_backtracks=max_backtracks, refresh=refresh, samples=samples, noise=noise,
                stop_at_first=stop_at_first, deterministic=True)


def solve_sampled(
    problem: TemporalProblem, *, time_limit: float, seed: int = 0, threads: int | None = None,
    checkpoint: str | os.PathLike[str] | None = None, max_backtracks: int = DEFAULT_BACKTRACKS, samples: int = 64,
    noise: float = 1.0,
) -> Result:
    """Only sampled rollouts (as :func:`solve`'s ``samples``), stopping at the first
    complete schedule: for a caller whose deterministic rollout has just dead-ended
    (``gnn+milp``'s fallback), so that it is not run a second time before sampling."""
    if samples < 1:
        raise ValueError("solve_sampled needs samples >= 1")
    return _run(problem, time_limit=time_limit, seed=seed, threads=threads, log=False, checkpoint=checkpoint,
                max_backtracks=max_backtracks, refresh=1, samples=samples, noise=noise, stop_at_first=True,
                deterministic=False)


def _run(
    problem: TemporalProblem, *, time_limit: float, seed: int, threads: int | None, log: bool,
    checkpoint: str | os.PathLike[str] | None, max_backtracks: int, refresh: int, samples: int, noise: float,
    stop_at_first: bool, deterministic: bool,
) -> Result:
    """The rollouts of :func:`solve` (validated options): the deterministic one unless
    ``deterministic`` is false, then up to ``samples`` sampled ones while time is left."""
    t0 = time.perf_counter()
    proof = failure_infeasibility(problem)  # robot failures leave some task no robot: a proof
    if proof is not None:
        return Result(
            status=Status.INFEASIBLE, solver_status="PRESOLVE_FAILURES", message=proof,
            method=METHOD, kind="temporal", instance=problem.name, runtime_s=time.perf_counter() - t0,
        )
    if checkpoint is None:
        checkpoint = default_checkpoint(problem)
    model, info = load_model(checkpoint)
    workers = 1 if threads is None else max(1, int(threads))

    def left() -> float:
        return max(0.0, float(time_limit) - (time.perf_counter() - t0))

    out = None
    trace: list[TracePoint] = []
    if deterministic:
        out = rollout(problem, model, threads=workers, max_backtracks=max_backtracks, time_limit=left(),
                      refresh=refresh)
        if out.schedule is not None:
            trace.append(TracePoint(time.perf_counter() - t0, float(out.makespan), None, "gnn"))
    rng = np.random.default_rng(seed)
    best_sample = 0
    for k in range(1, samples + 1):  # sampled rollouts (Gumbel noise on Q): keep the best
        if out is not None and (left() <= 0 or out.inconsistent or (stop_at_first and out.schedule is not None)):
            break
        other = rollout(
            problem, model, threads=workers, max_backtracks=max_backtracks, time_limit=left(), refresh=refresh,
            noise=float(noise), rng=rng,
        )
        better = other.schedule is not None and (out is None or out.schedule is None or other.makespan < out.makespan)
        if out is None or better:
            out = other
        if better:
            best_sample = k
            trace.append(TracePoint(time.perf_counter() - t0, float(out.makespan), None, "gnn"))
    assert out is not None  # deterministic, or samples >= 1
    runtime = time.perf_counter() - t0
    if log:
        print(f"gnn: {out.steps} tasks, {out.commits} commits, {out.backtracks} backtracks in {out.seconds:.3f} s"
              + (f": {out.message}" if out.message else ""))
    common = {"method": METHOD, "kind": "temporal", "instance": problem.name, "runtime_s": runtime}
    metrics = {"rollout_s": out.seconds, "checkpoint": str(checkpoint), "checkpoint_version": info.get("version"),
               "backtracks": out.backtracks,
               "max_backtracks": max_backtracks, "refresh": refresh, "samples": samples, "best_sample": best_sample}
    if out.schedule is None:
        status = Status.INFEASIBLE if out.inconsistent else Status.UNKNOWN
        return Result(
            status=status,
            solver_status="STN_INCONSISTENT" if out.inconsistent else "TIME_LIMIT" if out.timed_out else "DEAD_END",
            message=out.message, metrics=metrics, **common,
        )
    return Result(
        status=Status.FEASIBLE,
        objective=float(out.makespan),
        schedule=out.schedule,
        solver_status="COMPLETE",
        trace=tuple(trace),
        metrics=metrics,
        **common,
    )
