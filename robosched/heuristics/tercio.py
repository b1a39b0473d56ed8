"""Tercio (Gombolay, Wilcox & Shah, RSS 2013): allocate by MILP, sequence analytically, retry.

1. **Allocation MILP** (HiGHS through ``highspy``): binary ``x[t, r]`` for
   each robot able to do task ``t``; each task goes to one robot; minimise the largest
   robot workload ``W >= sum_t d[t, r] x[t, r]``. Its optimum ``W*`` is a valid makespan
   lower bound (any schedule's allocation has a workload <= its makespan).
2. **Sequencer**: list scheduling of the allocated tasks in STN order (earliest start
   first) with the shared temporal core; appending a task is the schedulability test — the
   STN with the robot orderings and proximity orderings so far must stay consistent.
3. **Retry**: when sequencing fails or the makespan misses the bound
   ``(1 + tolerance) * lower_bound``, a no-good cut excludes the allocation just tried and
   the MILP yields the next-best one; until ``max_iterations``, the time limit, or no
   allocation is left. The best schedule found is returned.

Simplified from the paper: the allocation objective has no wait/proximity terms (the
paper's optional spatial-awareness weights), and the sequencer is our STN list scheduler
rather than Tercio's multi-agent task sequencer with its own schedulability test; the
retry excludes whole allocations (no-good cuts) instead of tightening a workload bound.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Iterator
from typing import Any

import highspy
import numpy as np

from robosched.errors import require
from robosched.heuristics.common import heuristic_result
from robosched.heuristics.temporal_list import Candidate, TemporalListScheduler, by_key, lower_bound
from robosched.problems import Schedule, TemporalProblem
from robosched.result import Result


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout for a moment (keeps ``robosched solve``'s output clean)."""
    try:
        sys.stdout.flush()
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # no real file descriptor: nothing to silence
        yield
        return
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
            yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


class AllocationMILP:
    """The min-max-workload allocation model, with no-good cuts added between solves."""

    def __init__(self, problem: TemporalProblem, threads: int | None = None, seed: int = 0) -> None:
        self.pairs = [(t.id, r) for t in problem.tasks for r in t.durations]
        n = self.n = len(self.pairs)
        with _quiet_stdout():  # highspy prints its banner on construction
            h = self.highs = highspy.Highs()
        h.setOptionValue("output_flag", False)
        h.setOptionValue("threads", int(threads or 1))
        h.setOptionValue("random_seed", int(seed))
        inf = highspy.kHighsInf
        h.addVars(n + 1, np.zeros(n + 1), np.array([1.0] * n + [inf]))
        h.changeColsIntegrality(n, np.arange(n, dtype=np.int32), np.array([highspy.HighsVarType.kInteger] * n))
        h.changeColCost(n, 1.0)
        for t in problem.task_ids:  # each task to exactly one robot
            cols = [k for k, (task, _) in enumerate(self.pairs) if task == t]
            h.addRow(1.0, 1.0, len(cols), np.array(cols, dtype=np.int32), np.ones(len(cols)))
        for r in problem.robots:  # sum of durations on r <= W
            cols = [k for k, (_, robot) in enumerate(self.pairs) if robot == r]
            vals = [float(problem.task(self.pairs[k][0]).durations[r]) for k in cols] + [-1.0]
            h.addRow(-inf, 0.0, len(cols) + 1, np.array([*cols, n], dtype=np.int32), np.array(vals))

    def solve(self, time_limit: float) -> tuple[dict[str, str] | None, float | None, bool]:
        """(allocation, proven lower bound on the max workload, solved to optimality);
        ``None`` when no allocation is left."""
        h = self.highs
        h.setOptionValue("time_limit", max(float(time_limit), 0.01))
        h.run()
        status = h.getModelStatus()
        if status == highspy.HighsModelStatus.kInfeasible or h.getInfo().primal_solution_status != 2:
            return None, None, False  # 2 = a feasible solution is available
        x = h.getSolution().col_value
        alloc = {t: r for (t, r), v in zip(self.pairs, x[: self.n]) if v > 0.5}
        # the dual bound, not the incumbent: HiGHS stops within a small relative gap
        return alloc, float(h.getInfo().mip_dual_bound), status == highspy.HighsModelStatus.kOptimal

    def exclude(self, alloc: dict[str, str]) -> None:
        """No-good cut: the next solve may not return ``alloc`` again."""
        cols = [k for k, (t, r) in enumerate(self.pairs) if alloc.get(t) == r]
        self.highs.addRow(
            -highspy.kHighsInf, len(alloc) - 1.0, len(cols), np.array(cols, dtype=np.int32), np.ones(len(cols))
        )


def sequence(problem: TemporalProblem, alloc: dict[str, str]) -> tuple[Schedule | None, str]:
    """Sequence an allocation in STN order; (schedule, "") or (None, why it failed)."""
    order = {t: i for i, t in enumerate(problem.task_ids)}

    def key(c: Candidate) -> tuple:
        return (c.est_start, c.deadline, c.est_finish, order[c.task])

    out = TemporalListScheduler(problem, allocation=alloc).run(by_key(key))
    return out.schedule, out.message


def solve(
    problem: TemporalProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    max_iterations: int = 20,
    tolerance: float = 0.0,
    **options: Any,
) -> Result:
    """Tercio's allocate-sequence-retry loop; returns the best schedule found."""
    from robosched.validate import makespan

    require(isinstance(max_iterations, int) and max_iterations >= 1, "max_iterations", "must be an integer >= 1")
    require(tolerance >= 0, "tolerance", "must be >= 0")
    t0 = time.perf_counter()
    deadline = t0 + time_limit
    bound = lower_bound(problem)
    if bound is None:
        return heuristic_result(
            problem, "tercio", None, t0, message=sequence(problem, {})[1] or "temporal constraints inconsistent"
        )
    model = AllocationMILP(problem, threads=threads, seed=seed)
    best: Schedule | None = None
    best_ms = math.inf
    last_reason = "the time limit ran out"
    iterations = 0  # allocations tried
    while iterations < max_iterations:
        left = deadline - time.perf_counter()
        if left <= 0:
            break
        alloc, workload, proven = model.solve(left)
        if alloc is None:
            last_reason = last_reason if iterations else "no allocation found"
            break
        iterations += 1
        if iterations == 1 and proven and workload is not None:
            bound = max(bound, float(math.ceil(workload - 1e-6)))
        sched, why = sequence(problem, alloc)
        if sched is not None:
            ms = makespan(problem, sched)
            if ms < best_ms:
                best, best_ms = sched, ms
            if best_ms <= (1 + tolerance) * bound:
                break
        else:
            last_reason = why
        model.exclude(alloc)
    message = "" if best is not None else f"no allocation could be sequenced in {iterations} tries: {last_reason}"
    return heuristic_result(
        problem, "tercio", best, t0, message=message, bound=bound, metrics={"iterations": iterations}
    )
