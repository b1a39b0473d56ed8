"""The coalition event core with teams offered on demand (``offer_search``), not listed.

Same schedules as the core that listed every minimal team, on the instances of
``tests/data/coalition_core_reference.json`` (written by that core: bundled files, the
DBGM Table I/II presets and small instances with teams of 3-4; see
``tests/helpers/coalition_reference.py``), and a checked schedule at fleet scale, where
listing took minutes.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from robosched.generators.coalition import scaling_instance
from robosched.result import Status
from robosched.solve import solve
from tests.helpers.coalition_reference import RUNS, TABLE, fingerprint, instances, key


def test_same_schedules_as_the_core_that_listed_every_team() -> None:
    table = json.loads(TABLE.read_text())
    got = {
        key(label, method, options, seed): fingerprint(p, method, options, seed)
        for label, p in instances()
        for method, options, seed in RUNS
    }
    assert set(got) == set(table)
    assert {k for k in got if got[k] != table[k]} == set()


@pytest.mark.parametrize(
    "shape", [(100, 1000, 4), pytest.param((200, 2000, 4), marks=pytest.mark.slow)], ids=["100r-1000t", "200r-2000t"]
)
@pytest.mark.parametrize("method", ["grp", "priority"])
def test_fleet_scale_gives_a_checked_schedule(method: str, shape: tuple[int, int, int]) -> None:
    p = scaling_instance(np.random.default_rng(0), *shape, "fleet")
    r = solve(p, method, time_limit=60)  # solve() validates the schedule; about 1.5 s (4 s at 200 robots)
    assert r.status is Status.FEASIBLE and r.schedule is not None
    assert len(r.schedule.assignments) == shape[1]
    assert max(len(a.robots) for a in r.schedule.assignments) >= 3  # subteams were formed


def test_drawn_task_then_team_is_the_same_pass_as_drawing_among_every_option() -> None:
    """RAND's two draws, with ``task_choice``/``team_choice`` (the core searches one witness
    team per ready task and offers the drawn task's teams only) and without (every ready
    task's teams offered): the same schedule wherever the offers hold every team."""
    import random

    from robosched.generators import generate
    from robosched.heuristics.coalition_list import Option, run

    def make(drawn: bool, seed: int):
        rng = random.Random(seed)

        def policy(opts: list[Option]) -> Option:
            task = rng.choice(sorted({o.task for o in opts}))
            return rng.choice([o for o in opts if o.task == task])

        if drawn:
            policy.task_choice = rng.choice  # type: ignore[attr-defined]
            policy.team_choice = rng.choice  # type: ignore[attr-defined]
        return policy

    problems = [*generate("coalition", "6r-18t", 2, seed=4), scaling_instance(np.random.default_rng(2), 10, 40, 4, "d")]
    for p in problems:
        for seed in (0, 3):
            a, b = run(p, make(False, seed)), run(p, make(True, seed))
            assert a.schedule is not None and a.schedule == b.schedule, (p.name, seed)
