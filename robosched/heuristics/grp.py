"""GRP, the greedy resource policy (DBGM, section IV-A).

Schedules a task to the available robot/subteam that satisfies its requirement with the
minimum resource (team payload). Like the paper's GRP it ignores task dependencies beyond
readiness and robot heterogeneity when choosing: ready tasks are taken in instance order;
ties in payload go to the smaller team, then the robots' order.
"""

from __future__ import annotations

from robosched.heuristics.coalition_list import Option, outcome_result, run
from robosched.problems import CoalitionProblem
from robosched.result import Result
from robosched.settings import SolveSettings


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: CoalitionProblem,
    settings: SolveSettings,
) -> Result:
    t0 = settings.started
    order = {t.id: i for i, t in enumerate(problem.tasks)}
    robot_pos = {r.id: i for i, r in enumerate(problem.robots)}

    def policy(opts: list[Option]) -> Option:
        first = min(order[o.task] for o in opts)
        return min(
            (o for o in opts if order[o.task] == first),
            key=lambda o: (o.payload, len(o.team), [robot_pos[r] for r in o.team]),
        )

    policy.offer_k = 1  # type: ignore[attr-defined]  # it starts a task's cheapest team: offer that one
    policy.task_rank = order.__getitem__  # type: ignore[attr-defined]  # the first task that has a team
    out = run(problem, policy, name="grp", deadline=settings.deadline())
    return outcome_result(problem, "grp", out, t0)
