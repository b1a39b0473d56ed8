"""Tercio (Gombolay, Wilcox & Shah, RSS 2013): allocate by MILP, sequence analytically, retry.

1. **Allocation MILP** (stated in cvxpy, solved by HiGHS): binary ``x[t, r]`` for
   each robot able to do task ``t``; each task goes to one robot; minimise the largest
   robot workload ``W >= sum_t d[t, r] x[t, r]``. Its optimum ``W*`` is a valid makespan
   lower bound (any schedule's allocation has a workload <= its makespan). A robot failing
   at ``T`` gets only the tasks it could end by ``T`` from their release, and a workload
   of at most ``T`` (all its tasks end by then, one at a time).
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
import warnings
from collections.abc import Iterator
from typing import Any

import cvxpy as cp
import numpy as np
from scipy import sparse

from robosched.errors import require
from robosched.heuristics.common import TIME_LIMIT_MESSAGE, heuristic_result, past
from robosched.heuristics.temporal_list import (
    STN,
    Candidates,
    TemporalListScheduler,
    by_columns,
    failure_refusal,
    lower_bound,
    problem_stn,
    timed_out,
)
from robosched.heuristics.temporal_window import Ready
from robosched.problems import Schedule, TemporalProblem
from robosched.result import Result
from robosched.settings import SolveSettings
from robosched.stn import STNTimeoutError
from robosched.threads import reset_highs_scheduler

#: the share of the time left that one allocation MILP may use (the rest sequences it)
ALLOCATION_SHARE = 0.5
#: cvxpy's work around a HiGHS solve (canonicalising, unpacking the solution), outside
#: HiGHS's time limit, in multiples of the model's build time (measured: 3 s to build and
#: 9 s around a 5 s solve at 10,000 tasks x 200 robots)
SOLVE_OVERHEAD = 3.0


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
    """The min-max-workload allocation model, with no-good cuts added between solves.

    A small assignment MILP is exactly what cvxpy states most plainly (one matrix row per
    task, one per robot); it is solved by HiGHS (``mip_rel_gap=0``, so the reported bound
    is the proven one) and rebuilt with the cuts at each retry, which costs milliseconds.
    """

    def __init__(self, problem: TemporalProblem, threads: int | None = None, seed: int = 0) -> None:
        self.pairs = [(t.id, r) for t in problem.tasks for r in t.durations if problem.can_finish_by_failure(t.id, r)]
        n = self.n = len(self.pairs)
        self.threads, self.seed = int(threads or 1), int(seed)
        self.stopped = False  # the last solve ended without an allocation for another reason than infeasibility
        tasks = {t: i for i, t in enumerate(problem.task_ids)}
        robots = {r: i for i, r in enumerate(problem.robots)}
        # sparse: one nonzero per pair in each matrix (dense ones were 400 MB at 1000 x 50)
        cols = np.arange(n)
        one_robot = sparse.csr_matrix(
            (np.ones(n), ([tasks[t] for t, _ in self.pairs], cols)), shape=(len(tasks), n)
        )
        workload = sparse.csr_matrix(
            ([float(problem.task(t).durations[r]) for t, r in self.pairs], ([robots[r] for _, r in self.pairs], cols)),
            shape=(len(robots), n),
        )
        self.x = cp.Variable(max(n, 1), boolean=True)  # cvxpy refuses an empty variable
        self.w = cp.Variable()
        if n == 0:  # no task has a robot that can end it before failing: no allocation
            self.constraints: list[Any] = [self.x == 0, self.x == 1]
            return
        self.constraints = [one_robot @ self.x == 1, workload @ self.x <= self.w]
        caps = [(robots[r], problem.failure_time(r)) for r in problem.robots if problem.failure_time(r) is not None]
        if caps:
            rows = [i for i, _ in caps]
            self.constraints.append(workload[rows] @ self.x <= np.array([float(T) for _, T in caps]))

    def solve(self, time_limit: float) -> tuple[dict[str, str] | None, float | None, bool]:
        """(allocation, proven lower bound on the max workload, solved to optimality);
        ``None`` when no allocation is left."""
        model = cp.Problem(cp.Minimize(self.w), self.constraints)
        # HiGHS prints its banner on construction; cvxpy warns when a time limit stops it,
        # which the status below already says.
        reset_highs_scheduler()  # another thread count than the last HiGHS solve's must not fail
        with _quiet_stdout(), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            try:
                model.solve(
                    solver=cp.HIGHS,
                    time_limit=max(float(time_limit), 0.01),
                    mip_rel_gap=0.0,
                    threads=self.threads,
                    random_seed=self.seed,
                )
            except cp.SolverError:
                self.stopped = True
                return None, None, False
        infeasible = model.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE)
        if self.x.value is None or infeasible:
            self.stopped = not infeasible  # no allocation in time, not no allocation at all
            return None, None, False
        alloc = {t: r for (t, r), v in zip(self.pairs, self.x.value) if v > 0.5}
        info = model.solver_stats.extra_stats
        bound = float(info.mip_dual_bound) if info is not None else None
        return alloc, bound, model.status == cp.OPTIMAL

    def exclude(self, alloc: dict[str, str]) -> None:
        """No-good cut: the next solve may not return ``alloc`` again."""
        chosen = [k for k, (t, r) in enumerate(self.pairs) if alloc.get(t) == r]
        self.constraints.append(cp.sum(self.x[chosen]) <= len(alloc) - 1)


def sequence(
    problem: TemporalProblem, alloc: dict[str, str], deadline: float | None = None, base: STN | None = None
) -> tuple[Schedule | None, str]:
    """Sequence an allocation in STN order; (schedule, "") or (None, why it failed,
    :data:`TIME_LIMIT_MESSAGE` when ``deadline`` came first). ``base``: the problem's STN,
    copied instead of computed again (its class picks the core). At scale the window keeps
    the tasks whose own robot lets them start first."""

    def key(c: Candidates) -> list[np.ndarray]:
        return [c.est_start, c.deadline, c.est_finish, c.task]

    sched = TemporalListScheduler(problem, allocation=alloc, base=base)
    own = np.array([sched.robot_pos[alloc[t]] if t in alloc else -1 for t in sched.task_ids], dtype=np.int64)

    def urgency(ready: Ready) -> list[np.ndarray]:
        robot = own[ready.task]
        free = np.where(robot >= 0, sched.robot_free()[np.maximum(robot, 0)], ready.robot_free)
        return [np.maximum(ready.start, free), ready.deadline, ready.finish]

    sched.urgency = urgency
    out = sched.run(by_columns(key), deadline)
    return out.schedule, out.message


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TemporalProblem,
    settings: SolveSettings,
    *,
    max_iterations: int = 20,
    tolerance: float = 0.0,
) -> Result:
    """Tercio's allocate-sequence-retry loop; returns the best schedule found."""
    from robosched.validate import makespan

    require(isinstance(max_iterations, int) and max_iterations >= 1, "max_iterations", "must be an integer >= 1")
    require(tolerance >= 0, "tolerance", "must be >= 0")
    t0 = settings.started
    refused = failure_refusal(problem, "tercio", t0)
    if refused is not None:
        return refused
    deadline = settings.deadline()
    try:
        base = problem_stn(problem, deadline=deadline)
    except STNTimeoutError:
        return timed_out(problem, "tercio", t0)
    bound = lower_bound(problem, base)
    if bound is None:
        return heuristic_result(
            problem, "tercio", None, t0, message=sequence(problem, {})[1] or "temporal constraints inconsistent"
        )
    built = time.perf_counter()
    model = AllocationMILP(problem, threads=settings.threads, seed=settings.seed)
    overhead = SOLVE_OVERHEAD * (time.perf_counter() - built)
    best: Schedule | None = None
    best_ms = math.inf
    last_reason = TIME_LIMIT_MESSAGE
    iterations = 0  # allocations tried
    last_round = 0.0  # seconds the last allocate-and-sequence round took
    while iterations < max_iterations:
        round_start = time.perf_counter()
        left = deadline - round_start
        # a round that cannot end in time only delays the answer (cvxpy's model building is
        # outside HiGHS's limit: ~1 s at 1000 tasks x 50 robots)
        if left <= 0 or (best is not None and left < last_round):
            break
        # the allocation gets a share of what is left, so its sequencing has time too
        # (HiGHS may take all of it to prove a large allocation's optimum)
        # HiGHS's limit leaves room for cvxpy's own work around it (seconds at scale)
        alloc, workload, proven = model.solve(max(left * ALLOCATION_SHARE - overhead, 0.0))
        if alloc is None:
            if not (model.stopped or past(deadline)):
                last_reason = last_reason if iterations else "no allocation found"
            break
        iterations += 1
        if iterations == 1 and proven and workload is not None:
            bound = max(bound, float(math.ceil(workload - 1e-6)))
        sched, why = sequence(problem, alloc, deadline, base)
        if sched is not None:
            ms = makespan(problem, sched)
            if ms < best_ms:
                best, best_ms = sched, ms
            if best_ms <= (1 + tolerance) * bound:
                break
        else:
            last_reason = why
        model.exclude(alloc)
        last_round = time.perf_counter() - round_start
    if best is not None:
        message = ""
    elif last_reason.startswith(TIME_LIMIT_MESSAGE):
        message = f"{last_reason} (after {iterations} allocations)"
    else:
        message = f"no allocation could be sequenced in {iterations} tries: {last_reason}"
    return heuristic_result(
        problem, "tercio", best, t0, message=message, bound=bound, metrics={"iterations": iterations}
    )
