"""Method ``gnn``: the shipped RoboGNN checkpoint's greedy schedule for a temporal problem.

The checkpoint (``checkpoints/temporal_gnn.pt``) is read with ``torch.load(...,
weights_only=True)``: a state_dict and plain dicts (format, version, training settings,
history), nothing executable. A failed rollout is ``unknown`` with the reason (the
instance may still be feasible); a problem whose temporal constraints alone have no
solution is ``infeasible`` (that is a proof). torch is imported with this module (as
ortools is with the CP-SAT models), so its import is not on the solve clock.
"""

from __future__ import annotations

import os
import time
from functools import lru_cache
from pathlib import Path
from typing import Any

import torch  # noqa: F401  (imported with the method, like ortools for cpsat: not on the solve clock)

from robosched.errors import InputError
from robosched.learning.rollout import greedy_rollout
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status, TracePoint

METHOD = "gnn"
CHECKPOINT = Path(__file__).with_name("checkpoints") / "temporal_gnn.pt"


@lru_cache(maxsize=4)
def _load(path: str, mtime: float) -> tuple[Any, dict[str, Any]]:
    from robosched.learning.train import load_checkpoint, model_from_checkpoint

    data = load_checkpoint(path)
    info = {k: v for k, v in data.items() if k not in ("state_dict", "history")}
    return model_from_checkpoint(data), info


def load_model(path: str | os.PathLike[str] | None = None) -> tuple[Any, dict[str, Any]]:
    """The policy network of ``path`` (default: the shipped checkpoint) and its settings."""
    p = Path(path) if path is not None else CHECKPOINT
    if not p.exists():
        raise InputError("checkpoint", f"no checkpoint at {p} (train one with `robosched train temporal`)")
    return _load(str(p.resolve()), p.stat().st_mtime)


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
    """Greedy RoboGNN rollout (``time_limit``, ``warm_start`` and ``seed`` are not needed:
    the rollout is deterministic and takes milliseconds)."""
    if options:
        raise InputError("options", f"unknown gnn option(s): {', '.join(sorted(options))}")
    if not isinstance(problem, TemporalProblem):
        raise InputError("kind", "the gnn method schedules temporal problems only")
    t0 = time.perf_counter()
    model, info = load_model(checkpoint)
    out = greedy_rollout(problem, model, threads=1 if threads is None else max(1, int(threads)))
    runtime = time.perf_counter() - t0
    if log:
        print(f"gnn: {out.steps} steps in {out.seconds:.3f} s" + (f": {out.message}" if out.message else ""))
    common = {"method": METHOD, "kind": "temporal", "instance": problem.name, "runtime_s": runtime}
    metrics = {"rollout_s": out.seconds, "checkpoint_version": info.get("version")}
    if out.schedule is None:
        status = Status.INFEASIBLE if out.inconsistent else Status.UNKNOWN
        return Result(
            status=status, solver_status="STN_INCONSISTENT" if out.inconsistent else "DEAD_END",
            message=out.message, metrics=metrics, **common,
        )
    return Result(
        status=Status.FEASIBLE,
        objective=float(out.makespan),
        schedule=out.schedule,
        solver_status="COMPLETE",
        trace=(TracePoint(runtime, float(out.makespan), None, "gnn"),),
        metrics=metrics,
        **common,
    )
