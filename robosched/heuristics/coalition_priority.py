"""A priority-rule list scheduler for coalition problems, an honest fast baseline.

Task rule (option ``rule``): ``"cp"`` (default) longest path first — the task with the
longest chain of successor work; ``"spt"`` shortest duration first; ``"lpt"`` longest
first. Team: the one with the least excess payload, then the fewest robots (every
available team starts now, so they all finish at the same time).
"""

from __future__ import annotations

from robosched.errors import InputError
from robosched.heuristics.coalition_list import Option, critical_tail, outcome_result, run
from robosched.problems import CoalitionProblem
from robosched.result import Result
from robosched.settings import SolveSettings

RULES = ("cp", "spt", "lpt")


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: CoalitionProblem,
    settings: SolveSettings,
    *,
    rule: str = "cp",
) -> Result:
    if rule not in RULES:
        raise InputError("rule", f"unknown priority rule {rule!r} (one of {', '.join(RULES)})")
    t0 = settings.started
    order = {t.id: i for i, t in enumerate(problem.tasks)}
    robot_pos = {r.id: i for i, r in enumerate(problem.robots)}
    tail = critical_tail(problem)

    duration = {t.id: t.duration for t in problem.tasks}

    def task_key(task: str) -> tuple:
        if rule == "cp":
            return (-tail[task], order[task])
        if rule == "spt":
            return (duration[task], order[task])
        return (-duration[task], order[task])

    def policy(opts: list[Option]) -> Option:
        return min(opts, key=lambda o: (*task_key(o.task), o.excess, len(o.team), [robot_pos[r] for r in o.team]))

    policy.offer_k = 1  # type: ignore[attr-defined]  # it starts a task's cheapest team: offer that one
    policy.task_rank = task_key  # type: ignore[attr-defined]  # the best-ranked task that has a team
    out = run(problem, policy, name="priority", deadline=settings.deadline())
    return outcome_result(problem, "priority", out, t0, metrics={"rule": rule})
