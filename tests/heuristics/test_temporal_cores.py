"""The list core's two STN cores give identical schedules, and the scale path keeps its contract.

Why: the sparse core replaces the dense all-pairs matrix for speed only; EDF, every priority
rule and Tercio must append the same pairs in the same order with either. At scale the
candidate window changes which pairs are ranked, so there the test is the contract: a
validated schedule (or ``unknown``) within the limit.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

import robosched.heuristics.temporal_list as temporal_list
from robosched.generators.temporal import generate_one, sample
from robosched.heuristics.temporal_list import TemporalListScheduler, by_columns, problem_stn
from robosched.heuristics.temporal_window import most_urgent, pick_core, pick_window
from robosched.problems import TemporalProblem
from robosched.result import Status
from robosched.solve import solve
from robosched.stn import TemporalSTN
from robosched.stn_sparse import SparseSTN
from robosched.validate import validate

RUNS = [("edf", {}), ("edf", {"key": "finish"})] + [("priority", {"rule": r}) for r in ("est", "spt", "mwkr", "edd")]


@pytest.fixture(scope="module")
def schedulenet() -> list[TemporalProblem]:
    """Two instances of each ScheduleNet size (small, medium, large)."""
    rng = np.random.default_rng(34)
    return [generate_one(size, rng, f"{size}-{k}") for size in ("small", "medium", "large") for k in range(2)]


def on_core(monkeypatch: pytest.MonkeyPatch, core: str) -> None:
    """Every list core built from here on uses ``core``, whatever the method asks."""
    monkeypatch.setattr(temporal_list, "pick_core", lambda n, asked: core)


@pytest.mark.parametrize(("method", "options"), [*RUNS, ("tercio", {"max_iterations": 2})])
def test_dense_and_sparse_cores_give_identical_schedules(
    method: str, options: dict, schedulenet: list[TemporalProblem], monkeypatch: pytest.MonkeyPatch
) -> None:
    found = 0
    for problem in schedulenet:
        results = {}
        for core in ("dense", "sparse"):
            on_core(monkeypatch, core)
            results[core] = solve(problem, method, time_limit=30, **options)
        dense, sparse = results["dense"], results["sparse"]
        assert dense.status == sparse.status
        assert dense.schedule == sparse.schedule
        if sparse.schedule is not None:
            found += 1
            assert validate(problem, sparse.schedule) == []
    assert found  # the comparison covered at least one complete schedule


def test_the_cores_are_picked_by_name() -> None:
    problem = sample(np.random.default_rng(1), 20, 3, "p")
    assert isinstance(problem_stn(problem, "dense"), TemporalSTN)
    assert isinstance(problem_stn(problem, "sparse"), SparseSTN)
    assert pick_core(20, "auto") in ("dense", "sparse")
    with pytest.raises(ValueError, match="unknown STN core"):
        pick_core(20, "quantum")
    assert pick_window(100, "auto") is None and pick_window(100, 7) == 7
    with pytest.raises(ValueError, match="window"):
        pick_window(100, 0)


def test_a_window_of_every_ready_task_is_the_full_table() -> None:
    problem = sample(np.random.default_rng(5), 90, 5, "p")
    order = by_columns(lambda c: [c.est_start, c.deadline, c.task])
    full = TemporalListScheduler(problem, window=None).run(order)
    wide = TemporalListScheduler(problem, window=len(problem.tasks)).run(order)
    assert full.schedule == wide.schedule


def test_most_urgent_is_the_lexicographic_head() -> None:
    rng = np.random.default_rng(0)
    for _ in range(200):
        n = int(rng.integers(1, 40))
        keys = [rng.integers(0, 4, n).astype(float), rng.choice([1.0, 2.0, np.inf], n)]
        width = int(rng.integers(1, 45))
        want = np.sort(np.lexsort((np.arange(n), keys[1], keys[0]))[:width])
        assert most_urgent(keys, width).tolist() == want.tolist()


def test_when_no_pair_of_the_window_fits_the_full_table_is_tried() -> None:
    """Task a ranks first but no robot can end it (robot 0 fails at 3): with a window of one
    task, the other tasks still get placed before the run reports a."""
    from robosched.problems import RobotFailure, TemporalTask

    problem = TemporalProblem(
        robots=("0", "1"),
        tasks=(TemporalTask("a", {"0": 5}), TemporalTask("b", {"1": 2}), TemporalTask("c", {"0": 1, "1": 1})),
        failures=(RobotFailure("0", 3),),
        proximity=None,
    )
    sched = TemporalListScheduler(problem, window=1, urgency=lambda ready: [ready.task.astype(float)])
    out = sched.run(by_columns(lambda c: [c.est_start, c.task]))
    assert out.schedule is None and "stuck after 2 of 3 tasks" in out.message
    assert set(sched.robot_of) == {"b", "c"}


@pytest.fixture(scope="module")
def warehouse() -> TemporalProblem:
    """A t2k-r100-size instance (2,000 tasks, 100 robots)."""
    from robosched.generators.temporal_scale import generate_one as scale_one

    return scale_one("t2k-r100", np.random.default_rng(7), "t2k")


def allowance(limit: float) -> float:
    """The contract's limit + max(10%, 1 s), times 3 for a loaded machine."""
    return 3 * (limit + max(0.1 * limit, 1.0))


@pytest.mark.slow
@pytest.mark.parametrize(("method", "options"), [("edf", {}), ("priority", {"rule": "edd"}), ("tercio", {})])
def test_at_scale_the_list_methods_return_a_validated_schedule_within_the_limit(
    method: str, options: dict, warehouse: TemporalProblem
) -> None:
    t0 = time.perf_counter()
    r = solve(warehouse, method, time_limit=10, **options)
    assert time.perf_counter() - t0 <= allowance(10)
    assert r.status in (Status.FEASIBLE, Status.UNKNOWN)
    if method != "tercio":  # the list rules finish in seconds at this size
        assert r.status is Status.FEASIBLE
    if r.schedule is not None:
        assert validate(warehouse, r.schedule) == []


@pytest.mark.slow
@pytest.mark.parametrize("method", ["edf", "priority", "tercio"])
def test_at_scale_a_short_limit_still_holds(method: str, warehouse: TemporalProblem) -> None:
    t0 = time.perf_counter()
    r = solve(warehouse, method, time_limit=0.5)
    assert time.perf_counter() - t0 <= allowance(0.5)
    assert r.status in (Status.FEASIBLE, Status.UNKNOWN)


def test_the_cores_ready_mask_follows_the_appends() -> None:
    p = sample(np.random.default_rng(3), 60, 4, "r")
    sched = TemporalListScheduler(p)
    for _ in range(40):
        assert np.array_equal(sched.ready, ~sched.placed & (sched.waiting_on == 0))
        cands = sched.table()
        if not len(cands) or not any(sched.try_append(sched.candidate(cands, k)) for k in range(len(cands))):
            break
    assert sched.placed.sum() >= 20
