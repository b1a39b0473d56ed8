"""RAND (DBGM, section IV-A): random tasks to random available robots/subteams.

At every event the policy picks a uniformly random ready task among those that some
available team can do, then a uniformly random such team (capability and payload
satisfied, minimal). Reproducible through ``seed``.
"""

from __future__ import annotations

import random
import time

from robosched.heuristics.coalition_list import Option, outcome_result, run
from robosched.heuristics.common import deadline_of
from robosched.problems import CoalitionProblem, Schedule
from robosched.result import Result


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: CoalitionProblem,
    *,
    time_limit: float = 10.0,
    warm_start: Schedule | None = None,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
) -> Result:
    t0 = time.perf_counter()
    rng = random.Random(seed)

    def policy(opts: list[Option]) -> Option:
        task = rng.choice(sorted({o.task for o in opts}))
        return rng.choice([o for o in opts if o.task == task])

    out = run(problem, policy, name="rand", deadline=deadline_of(t0, time_limit))
    return outcome_result(problem, "rand", out, t0, metrics={"seed": seed})
