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
