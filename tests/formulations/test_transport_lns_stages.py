"""The transport cpsat's LNS stages on one worker (large robot-free shops): when they run,
that the schedule validates, is never worse than the warm start, agrees with the tree
search on a proven optimum, and that the caller's own search parameters switch them off.

The thresholds are lowered on small shops here (monkeypatch), so the stages run in a
few seconds; the sizes they are used at by default are measured in benchmarks/."""

from __future__ import annotations

import numpy as np
import pytest

from robosched.formulations.cpsat.transport import lns_stages
from robosched.learning.transport.hop_train import random_jobshop
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import objective_value, validate


@pytest.fixture
def small_thresholds(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(lns_stages, "LNS_FROM_OPERATIONS", 20)
    monkeypatch.setattr(lns_stages, "LNS_MIN_LIMIT_S", 1.0)


def _shop(seed: int, jobs: int = 8, machines: int = 5):
    return random_jobshop(jobs, machines, np.random.default_rng(seed), f"shop-{seed}")


def test_the_stages_run_only_on_large_shops_one_worker_and_the_callers_own_search() -> None:
    big = random_jobshop(30, 20, np.random.default_rng(0), "ta-like")
    small = _shop(0)
    assert lns_stages.lns_pays(big, 1, {}, 60.0)
    assert not lns_stages.lns_pays(small, 1, {}, 60.0)
    assert lns_stages.lns_pays(random_jobshop(20, 20, np.random.default_rng(0), "20x20"), 1, {}, 60.0)
    assert not lns_stages.lns_pays(random_jobshop(15, 15, np.random.default_rng(0), "15x15"), 1, {}, 60.0)
    assert not lns_stages.lns_pays(big, 2, {}, 60.0)  # more workers: CP-SAT's own portfolio, LNS in it
    assert not lns_stages.lns_pays(big, 1, {}, 5.0)  # a short limit is spent on one search
    assert not lns_stages.lns_pays(big, 1, {"interleave_search": False}, 60.0)


@pytest.mark.parametrize("seed", [1, 2])
def test_a_cold_staged_solve_gives_a_valid_schedule_and_names_its_stages(small_thresholds: None, seed: int) -> None:
    p = _shop(seed)
    res = solve(p, "cpsat", time_limit=3.0, threads=1, seed=0)
    assert res.schedule is not None and not validate(p, res.schedule)
    assert res.objective == objective_value(p, res.schedule)
    assert res.bound is not None and res.bound <= res.objective
    assert res.metrics["cpsat_search"].startswith("first solution")
    times = [t.time for t in res.trace]
    assert times == sorted(times)  # one clock across the stages


def test_a_warm_staged_solve_starts_from_the_hint_and_is_never_worse(small_thresholds: None) -> None:
    p = _shop(3, 10, 6)
    warm = solve(p, "fifo")
    assert warm.schedule is not None
    res = solve(p, "cpsat", time_limit=3.0, threads=1, seed=0, warm_start=warm.schedule)
    assert res.schedule is not None and not validate(p, res.schedule)
    assert res.objective <= warm.objective
    assert res.metrics["cpsat_search"].startswith("LNS alone")


def test_staged_and_tree_search_agree_on_a_proven_optimum(small_thresholds: None) -> None:
    p = _shop(4, 6, 4)
    tree = solve(p, "cpsat", time_limit=10.0, threads=1, seed=0, interleave_search=False)
    staged = solve(p, "cpsat", time_limit=10.0, threads=1, seed=0)
    assert tree.status is Status.OPTIMAL
    assert "cpsat_search" in staged.metrics and "cpsat_search" not in tree.metrics
    assert staged.objective == tree.objective
    if staged.status is Status.OPTIMAL:
        assert staged.bound == staged.objective


def test_a_stop_request_ends_the_stages_with_the_schedule_so_far(small_thresholds: None) -> None:
    import time

    from robosched import progress

    p = _shop(5, 10, 6)

    def stop_at_first(event: progress.Progress) -> None:
        if event.objective is not None:
            progress.request_stop()

    t0 = time.perf_counter()
    try:
        with progress.listening(stop_at_first):
            res = solve(p, "cpsat", time_limit=30.0, threads=1, seed=0)
    finally:
        progress.reset_stop()
    assert time.perf_counter() - t0 < 10  # no further stage after the stop
    assert res.schedule is not None and not validate(p, res.schedule)
    assert "interleaved" not in res.metrics["cpsat_search"]
