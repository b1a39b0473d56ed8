"""The transport neighbourhood search (method ``cpsat-lns``): a valid schedule, never worse
than its start, a valid bound, the same schedule for the same seed."""

from __future__ import annotations

import pytest

from robosched.formulations.cpsat import transport_lns
from robosched.generators import generate
from robosched.solve import solve
from robosched.validate import objective_value, validate


@pytest.fixture(scope="module")
def cell():
    return generate("transport", "ifac-random", 1, seed=3)[0]


def test_valid_never_worse_than_its_start_and_bound_below(cell) -> None:
    res = solve(cell, "cpsat-lns", time_limit=2, seed=1)
    assert res.schedule is not None and not validate(cell, res.schedule)
    assert res.objective == objective_value(cell, res.schedule)
    assert res.bound is not None and res.bound <= res.objective
    assert res.objective <= res.metrics["start_makespan"]
    assert res.trace[0].stage.startswith("start:")
    assert all(a.objective > b.objective for a, b in zip(res.trace, res.trace[1:], strict=False))
    assert res.runtime_s < 2 + 0.5


def test_improve_keeps_a_valid_start_and_is_deterministic(cell) -> None:
    starts = transport_lns.rule_schedules(cell, float("inf"))
    _, start = max(starts, key=lambda ns: transport_lns.schedule_key(cell, ns[1]))  # the worst rule
    run = {"time_limit": 60, "seed": 5, "size": 3, "sub_time_limit": 0.3, "rounds": 5, "deterministic": True}
    a = transport_lns.improve(cell, start, **run)
    assert not validate(cell, a.schedule)
    assert a.key <= transport_lns.schedule_key(cell, start)
    assert a.rounds >= 5  # and the compact round after an accepted fifth
    # deterministic per seed: a round budget and deterministic time, not the clock
    b = transport_lns.improve(cell, start, **run)
    assert a.schedule == b.schedule
