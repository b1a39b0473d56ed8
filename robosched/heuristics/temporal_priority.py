"""A general priority-rule list scheduler for temporal problems, an honest fast baseline.

Rules (option ``rule``):

* ``"est"``: the pair that can start earliest (then finish earliest);
* ``"spt"``: shortest processing time among the pairs that can start earliest;
* ``"mwkr"``: most work remaining (mean duration plus the longest chain of wait-successors)
  among the pairs that can start earliest;
* ``"edd"`` (default): earliest STN deadline (latest allowed finish) among the pairs that
  can start earliest. The default because, on ScheduleNet-style instances, deadlines are
  what list schedulers get stuck on: it completes far more instances than ``est`` (see
  docs/studies/temporal-baselines.md).

``spt``, ``mwkr`` and ``edd`` follow Giffler-Thompson: the rule picks among the pairs whose
estimated start is the earliest of all, so a high-priority task never leaves robots idle
that another task could use; later-starting pairs are tried only if none of those fits.
"""

from __future__ import annotations

import time

import numpy as np

from robosched.analysis.temporal import failure_infeasibility
from robosched.errors import InputError
from robosched.heuristics.common import deadline_of, heuristic_result, infeasible_result
from robosched.heuristics.temporal_list import (
    Candidates,
    TemporalListScheduler,
    by_columns,
    lower_bound,
    tail_work,
    timed_out,
)
from robosched.problems import Schedule, TemporalProblem
from robosched.result import Result
from robosched.stn import STNTimeoutError

RULES = ("est", "spt", "mwkr", "edd")


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TemporalProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    rule: str = "edd",
) -> Result:
    """List scheduling by ``rule``; deterministic."""
    if rule not in RULES:
        raise InputError("rule", f"unknown priority rule {rule!r} (one of {', '.join(RULES)})")
    t0 = time.perf_counter()
    proof = failure_infeasibility(problem)  # robot failures leave some task no robot: a proof
    if proof is not None:
        return infeasible_result(problem, "priority", t0, proof)
    deadline = deadline_of(t0, time_limit)
    tails = tail_work(problem)
    tail = np.array([tails[t] for t in problem.task_ids])
    by_name = sorted(problem.robots)
    robot_name = np.array([by_name.index(r) for r in problem.robots])

    def rank(c: Candidates) -> list[np.ndarray]:
        late = c.est_start > c.est_start.min()
        name = robot_name[c.robot]
        if rule == "est":
            return [c.est_start, c.est_finish, c.task, name]
        if rule == "spt":
            return [late, c.duration, c.est_start, c.task, name]
        if rule == "edd":
            return [late, c.deadline, c.est_start, c.est_finish, c.task, name]
        return [late, -tail[c.task], c.est_start, c.duration, c.task, name]

    try:
        sched = TemporalListScheduler(problem, deadline=deadline)
    except STNTimeoutError:
        return timed_out(problem, "priority", t0)
    bound = lower_bound(problem, sched.stn)
    out = sched.run(by_columns(rank), deadline)
    return heuristic_result(
        problem, "priority", out.schedule, t0, message=out.message, bound=bound, metrics={"rule": rule}
    )
