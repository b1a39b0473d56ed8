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
that another task could use; later-starting pairs are tried only if none of those fits. At scale the candidate window
keeps the ready tasks that can start first, ranked next by the rule's own key (see
:mod:`robosched.heuristics.temporal_window`).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from robosched.errors import InputError
from robosched.heuristics.temporal_list import (
    Candidates,
    robot_name_ranks,
    run_ranked,
    tail_work,
)
from robosched.heuristics.temporal_window import Ready
from robosched.problems import TemporalProblem
from robosched.result import Result
from robosched.settings import SolveSettings

RULES = ("est", "spt", "mwkr", "edd")


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TemporalProblem,
    settings: SolveSettings,
    *,
    rule: str = "edd",
) -> Result:
    """List scheduling by ``rule``; deterministic."""
    if rule not in RULES:
        raise InputError("rule", f"unknown priority rule {rule!r} (one of {', '.join(RULES)})")

    tail = np.zeros(0)  # most work remaining per task, set by ranking() (the window's mwkr key reads it too)

    def ranking() -> Callable[[Candidates], list[np.ndarray]]:
        nonlocal tail
        tails = tail_work(problem)
        tail = np.array([tails[t] for t in problem.task_ids])
        robot_name = robot_name_ranks(problem)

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

        return rank

    def urgency(ready: Ready) -> list[np.ndarray]:
        start = np.maximum(ready.start, ready.robot_free)
        if rule == "est":
            return [start, np.maximum(ready.finish, start + ready.min_duration)]
        if rule == "spt":
            return [start, ready.min_duration]
        if rule == "edd":
            return [start, ready.deadline]
        return [start, -tail[ready.task]]

    return run_ranked(problem, settings, "priority", ranking, metrics={"rule": rule}, urgency=urgency)

