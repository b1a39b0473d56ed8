"""makespan_lower_bound: every part is a valid bound (never above a proven optimum) and
the parts find what they claim on instances where the answer is known by hand."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosched.analysis.temporal_bounds import (
    duration_matrix,
    greedy_max_load,
    lagrangian_bound,
    makespan_lower_bound,
    workload_lp_bound,
)
from robosched.generators import rng_for
from robosched.generators.temporal_scale import draw_with_witness
from robosched.heuristics.temporal_list import lower_bound
from robosched.problems.temporal import Proximity, TemporalProblem, TemporalTask, Wait
from robosched.result import Status
from robosched.solve import solve
from tests.helpers.bruteforce_temporal import solve_bruteforce
from tests.helpers.temporal import task, temporal

METRICS = ("manhattan", "euclidean", "chebyshev")


def random_instance(seed: int, n_tasks: int, n_robots: int) -> TemporalProblem:
    """A small instance with what the parts reason about: robots able to do only some tasks,
    releases, waits, and proximity in any metric over coarse (often shared) locations."""
    rng = np.random.default_rng(seed)
    robots = tuple(str(r) for r in range(n_robots))
    tasks = []
    for i in range(n_tasks):
        able = [r for r in robots if rng.random() < 0.7] or [robots[int(rng.integers(n_robots))]]
        tasks.append(TemporalTask(
            str(i),
            {r: int(rng.integers(1, 8)) for r in able},
            release=int(rng.integers(0, 6)) if rng.random() < 0.3 else None,
            location=(float(rng.integers(0, 3)) * 0.5, float(rng.integers(0, 3)) * 0.5),
        ))
    waits = [Wait(str(a), str(b), int(rng.integers(0, 4)))
             for a in range(n_tasks) for b in range(a + 1, n_tasks) if rng.random() < 0.15]
    prox = Proximity(threshold=float(rng.choice([0.0, 0.5, 0.75, 1.0])), metric=str(rng.choice(METRICS)))  # type: ignore[arg-type]
    return TemporalProblem(robots, tuple(tasks), tuple(waits), proximity=prox, name=f"r{seed}")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n_tasks=st.integers(2, 5), n_robots=st.integers(1, 3))
def test_no_part_exceeds_the_enumerated_optimum(seed: int, n_tasks: int, n_robots: int) -> None:
    problem = random_instance(seed, n_tasks, n_robots)
    optimum = solve_bruteforce(problem).makespan
    assert optimum is not None  # no deadlines: always feasible
    bound = makespan_lower_bound(problem, time_limit=5.0)
    assert bound.value == max(bound.parts.values())
    assert all(v <= optimum for v in bound.parts.values()), (bound, optimum)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n_tasks=st.integers(8, 14), n_robots=st.integers(2, 4))
def test_never_above_cpsat_optimum_and_at_least_the_list_bound(seed: int, n_tasks: int, n_robots: int) -> None:
    problem = random_instance(seed, n_tasks, n_robots)
    bound = makespan_lower_bound(problem, time_limit=5.0)
    existing = lower_bound(problem)
    assert existing is not None and bound.value >= existing
    result = solve(problem, "cpsat", time_limit=20.0)
    if result.status is Status.OPTIMAL:
        assert bound.value <= result.objective


@pytest.mark.parametrize(("n_tasks", "n_robots", "seed"), [(12, 2, 0), (16, 3, 1), (20, 4, 2)])
def test_generated_draws_bounded_by_witness_and_optimum(n_tasks: int, n_robots: int, seed: int) -> None:
    problem, witness = draw_with_witness(rng_for(seed, 0), n_tasks, n_robots, "x")
    bound = makespan_lower_bound(problem)
    assert bound.value <= witness.finish.max()
    assert bound.value >= lower_bound(problem)  # type: ignore[operator]
    result = solve(problem, "cpsat", time_limit=20.0)
    if result.status is Status.OPTIMAL:
        assert bound.value <= result.objective


def test_parts_on_hand_made_instances() -> None:
    # a row of three cells, manhattan 1: the middle conflicts with both ends, the ends not
    # with each other, so the heaviest true clique is two tasks (10), not three (15)
    row = temporal([task(str(i), 5, location=(float(i), 0.0)) for i in range(3)], robots=("0", "1", "2"),
                   proximity=Proximity(1.0, "manhattan"))
    assert makespan_lower_bound(row).parts["proximity_cliques"] == 10 == solve_bruteforce(row).makespan
    # chebyshev 1: the four corners of a unit square are pairwise within 1, one at a time
    square = temporal([task(str(i), 3, location=xy) for i, xy in enumerate([(0, 0), (0, 1), (1, 0), (1, 1)])],
                      robots=("0", "1", "2", "3"), proximity=Proximity(1.0, "chebyshev"))
    assert makespan_lower_bound(square).parts["proximity_cliques"] == 12
    # a chain of waits with a release: 2 + 3, wait 4, then 1
    chain = temporal([task("a", 3, release=2), task("b", 1)], waits=[("a", "b", 4)])
    assert makespan_lower_bound(chain).parts["wait_chains"] == 10 == solve_bruteforce(chain).makespan


def test_workload_lp_beats_the_mean_work_on_unrelated_robots() -> None:
    """Robot 0 takes 1 per task, robot 1 takes 4: the mean shortest work is 2, the LP 3.2
    (so 4 rounded up), and 4 is the optimum."""
    problem = temporal([task(str(i), {"0": 1, "1": 4}) for i in range(4)])
    bound = makespan_lower_bound(problem)
    assert bound.parts["workload_lp"] == 4 == bound.value == solve_bruteforce(problem).makespan
    d = duration_matrix(problem)
    assert lagrangian_bound(d, np.ones(2)) == pytest.approx(2.0)
    assert lagrangian_bound(d, np.array([0.8, 0.2])) == pytest.approx(3.2)  # the LP's prices


def test_lp_column_generation_matches_the_full_lp() -> None:
    """Unrelated robots with eligibility gaps: the column generation's bound equals the full
    LP's value rounded up (solved here at once, all columns)."""
    from scipy.optimize import linprog

    rng = np.random.default_rng(3)
    d = rng.integers(1, 20, size=(60, 6)).astype(float)
    d[rng.random(d.shape) < 0.3] = np.inf
    d[np.arange(60), rng.integers(0, 6, 60)] = rng.integers(1, 20, 60)
    n, m = d.shape
    ok = np.isfinite(d)
    cols = np.argwhere(ok)
    a_eq = np.zeros((n, len(cols) + 1))
    a_ub = np.zeros((m, len(cols) + 1))
    for j, (t, r) in enumerate(cols):
        a_eq[t, j] = 1
        a_ub[r, j] = d[t, r]
    a_ub[:, -1] = -1
    cost = np.zeros(len(cols) + 1)
    cost[-1] = 1
    full = linprog(cost, A_ub=a_ub, b_ub=np.zeros(m), A_eq=a_eq, b_eq=np.ones(n),
                   bounds=[(0, None)] * len(cols) + [(None, None)], method="highs")
    import time

    got = workload_lp_bound(d, deadline=time.perf_counter() + 10)
    assert got == max(int(np.ceil(full.fun - 1e-6)), int(d.min(axis=1).max()))
    assert greedy_max_load(d) >= full.fun - 1e-6  # an assignment is never below the LP


@pytest.mark.slow
def test_largest_preset_within_seconds_of_its_limit() -> None:
    import time

    problem, witness = draw_with_witness(rng_for(0, 0), 10000, 200, "t10k")
    t0 = time.perf_counter()
    bound = makespan_lower_bound(problem, time_limit=10.0)
    assert time.perf_counter() - t0 < 60  # generous: the limit covers the LP, the rest is linear
    assert lower_bound_is_mean_work(problem, bound.value) and bound.value <= witness.finish.max()


def lower_bound_is_mean_work(problem: TemporalProblem, value: float) -> bool:
    return value >= np.ceil(sum(t.min_duration for t in problem.tasks) / len(problem.robots))
