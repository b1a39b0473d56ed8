"""Earliest Deadline First, as ScheduleNet's benchmark runs it (RoboGNN's EDF baseline).

At each step the *available* robot (the one whose last task finishes first; ties go to
the robot with the lowest mean duration) takes the valid task (its wait-predecessors
scheduled) with the earliest deadline in the STN distance graph, ``D[origin, finish]``,
the latest finish the network still allows, which waits and other tasks' deadlines
tighten (``key="deadline"``, the default, as the RoboGNN paper describes EDF); ties go to
the earliest possible finish, then the instance order. ``key="finish"`` ranks by the
earliest possible finish first (deadline as the tie-break): its makespans are shorter but
it solves far fewer instances, because deadline tasks are left until too late (see
``benchmarks/heuristics_temporal.py``). A choice that makes the STN inconsistent is
skipped for the next-ranked pair; when none is left the run fails with the reason.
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
    robot_mean_durations,
    timed_out,
)
from robosched.problems import Schedule, TemporalProblem
from robosched.result import Result
from robosched.stn import STNTimeoutError


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TemporalProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    key: str = "deadline",
) -> Result:
    """EDF list scheduling; deterministic (``seed`` unused), no warm start."""
    if key not in ("finish", "deadline"):
        raise InputError("key", f"unknown EDF key {key!r} (finish or deadline)")
    t0 = time.perf_counter()
    proof = failure_infeasibility(problem)  # robot failures leave some task no robot: a proof
    if proof is not None:
        return infeasible_result(problem, "edf", t0, proof)
    deadline = deadline_of(t0, time_limit)
    mean = robot_mean_durations(problem)
    robot_mean = np.array([mean[r] for r in problem.robots])
    by_name = sorted(problem.robots)
    robot_name = np.array([by_name.index(r) for r in problem.robots])

    def rank(c: Candidates) -> list[np.ndarray]:
        task_key = [c.est_finish, c.deadline] if key == "finish" else [c.deadline, c.est_finish]
        return [c.robot_free, robot_mean[c.robot], robot_name[c.robot], *task_key, c.task]

    try:
        sched = TemporalListScheduler(problem, deadline=deadline)
    except STNTimeoutError:
        return timed_out(problem, "edf", t0)
    bound = lower_bound(problem, sched.stn)
    out = sched.run(by_columns(rank), deadline)
    return heuristic_result(problem, "edf", out.schedule, t0, message=out.message, bound=bound)
