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
skipped for the next-ranked pair; when none is left the run fails with the reason. At
scale the candidate window keeps the ready tasks with the earliest deadlines (or earliest
finishes, by ``key``; see :mod:`robosched.heuristics.temporal_window`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from robosched.errors import InputError
from robosched.heuristics.temporal_list import (
    Candidates,
    robot_mean_durations,
    robot_name_ranks,
    run_ranked,
)
from robosched.heuristics.temporal_window import Ready
from robosched.problems import TemporalProblem
from robosched.result import Result
from robosched.settings import SolveSettings


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TemporalProblem,
    settings: SolveSettings,
    *,
    key: str = "deadline",
) -> Result:
    """EDF list scheduling; deterministic (``seed`` unused), no warm start."""
    if key not in ("finish", "deadline"):
        raise InputError("key", f"unknown EDF key {key!r} (finish or deadline)")

    def ranking() -> Callable[[Candidates], list[np.ndarray]]:
        mean = robot_mean_durations(problem)
        robot_mean = np.array([mean[r] for r in problem.robots])
        robot_name = robot_name_ranks(problem)

        def rank(c: Candidates) -> list[np.ndarray]:
            task_key = [c.est_finish, c.deadline] if key == "finish" else [c.deadline, c.est_finish]
            return [c.robot_free, robot_mean[c.robot], robot_name[c.robot], *task_key, c.task]

        return rank

    def urgency(ready: Ready) -> list[np.ndarray]:
        finish = np.maximum(ready.finish, np.maximum(ready.start, ready.robot_free) + ready.min_duration)
        return [finish, ready.deadline] if key == "finish" else [ready.deadline, finish]

    return run_ranked(problem, settings, "edf", ranking, urgency=urgency)
