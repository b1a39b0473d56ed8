"""RAND (DBGM, section IV-A): random tasks to random available robots/subteams.

At every event the policy picks a uniformly random ready task among those that some
available team can do, then a uniformly random such team (capability and payload
satisfied, minimal). Reproducible through ``seed``.
"""

from __future__ import annotations

import random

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
    rng = random.Random(settings.seed)

    def policy(opts: list[Option]) -> Option:
        task = rng.choice(sorted({o.task for o in opts}))
        return rng.choice([o for o in opts if o.task == task])

    out = run(problem, policy, name="rand", deadline=settings.deadline())
    return outcome_result(problem, "rand", out, t0, metrics={"seed": settings.seed})
