"""The fleet-scale coalition bound: never above a proven optimum, for every objective, and exact where it should be."""

from __future__ import annotations

import math
import tracemalloc
from itertools import combinations

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from robosched.analysis.coalition_bounds import objective_lower_bound, team_table
from robosched.errors import InputError
from robosched.generators import rng_for
from robosched.generators.coalition_scale import FLEET_PRESETS, draw_with_witness
from robosched.problems.coalition import CoalitionProblem, CoalitionRobot, CoalitionTask, RobotFailure
from robosched.result import Status
from robosched.solve import solve
from tests.helpers import coalition as hand

CAPS = ("a", "b")
SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def small_problems(draw: st.DrawFn, failures: bool = True) -> CoalitionProblem:
    """3-4 robots, 2-5 tasks, any objective, releases, precedence and (optionally) a failure."""
    n_r = draw(st.integers(2, 4))
    caps = st.sampled_from([frozenset({"a"}), frozenset({"b"}), frozenset(CAPS)])
    robots = [CoalitionRobot(f"R{i}", draw(caps), draw(st.integers(1, 10))) for i in range(n_r)]
    n_t = draw(st.integers(2, 5))
    tasks = [
        CoalitionTask(f"T{i}", draw(st.integers(1, 4)), draw(caps), draw(st.integers(1, 16)), draw(st.integers(0, 3)))
        for i in range(n_t)
    ]
    pairs = [(f"T{i}", f"T{j}") for i, j in combinations(range(n_t), 2)]
    precedence = draw(st.lists(st.sampled_from(pairs), max_size=3, unique=True))
    fails = ()
    if failures and draw(st.booleans()):
        fails = (RobotFailure(f"R{draw(st.integers(0, n_r - 1))}", draw(st.integers(1, 12))),)
    objective = draw(st.sampled_from(["makespan", "resource_cost", "weighted"]))
    try:
        return CoalitionProblem(
            capabilities=CAPS, robots=tuple(robots), tasks=tuple(tasks), precedence=tuple(precedence),
            max_team_size=draw(st.integers(1, 3)), failures=fails, objective=objective,
            resource_weight=draw(st.sampled_from([0.1, 0.5, 1.0, 3.0])),
        )
    except InputError:  # some task has no team
        assume(False)
        raise


def proven_optimum(problem: CoalitionProblem) -> float | None:
    result = solve(problem, "cpsat", time_limit=20, threads=1)
    assume(result.status != Status.UNKNOWN and result.status != Status.FEASIBLE)  # a proof, or nothing to compare
    return result.objective if result.status == Status.OPTIMAL else None


@SETTINGS
@given(small_problems())
def test_never_above_the_proven_optimum(problem: CoalitionProblem) -> None:
    optimum = proven_optimum(problem)
    assume(optimum is not None)
    bound = objective_lower_bound(problem)
    assert bound.value <= optimum + 1e-9, (problem.objective, bound.parts)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(small_problems(failures=False))
def test_resource_cost_bound_is_the_optimum_without_failures(problem: CoalitionProblem) -> None:
    """The cheapest team per task, one task after another, is a schedule: the bound is tight."""
    from dataclasses import replace

    problem = replace(problem, objective="resource_cost")
    optimum = proven_optimum(problem)
    assert objective_lower_bound(problem).value == pytest.approx(optimum)


@settings(max_examples=40, deadline=None)
@given(small_problems())
def test_team_table_is_the_least_excess_per_team_size(problem: CoalitionProblem) -> None:
    """Against every team by brute force, on instances where no failure cuts a team off."""
    assume(not problem.failures)
    table = team_table(problem)
    m = min(problem.max_team_size, len(problem.robots))
    for t in problem.tasks:
        for s in range(1, m + 1):
            excess = [
                problem.team_excess(tuple(r.id for r in team), t.id)
                for team in combinations(problem.robots, s)
                if problem.team_covers(tuple(r.id for r in team), t.id)
            ]
            assert table[t.id][s - 1] == (min(excess) if excess else math.inf)


def test_parts_on_the_hand_made_instance() -> None:
    """t1 (4) then t3 (2) is a chain of 6; big carries t1 and t3 needs a pair of big and another robot."""
    bound = objective_lower_bound(hand.problem())
    assert bound.parts["critical_path"] == 6
    assert bound.parts["resource_cost"] == 2 + 1 + 1  # t1: big 14 - 12; t2: small 5 - 4; t3: big + small 19 - 18
    assert bound.value >= 6 + 0.5 * 4  # weighted, resource_weight 0.5
    assert bound.value <= 6 + 0.5 * 4 + 1e-9  # and the hand schedule (makespan 6, excess 4) reaches it


@pytest.mark.parametrize(("fails", "expected"), [((), 3), ((RobotFailure("B", 1),), 5), ((RobotFailure("B", 0),), 6)])
def test_failures_shrink_the_capacity(fails: tuple[RobotFailure, ...], expected: int) -> None:
    """Six unit tasks on robots A and B: 3 with both, 5 when B stops at 1 (it does one task), 6 without B."""
    problem = CoalitionProblem(
        capabilities=CAPS,
        robots=(CoalitionRobot("A", frozenset(CAPS), 5), CoalitionRobot("B", frozenset(CAPS), 5)),
        tasks=tuple(CoalitionTask(f"T{i}", 1, frozenset({"a"}), 1) for i in range(6)),
        max_team_size=1, failures=fails, objective="makespan",
    )
    bound = objective_lower_bound(problem)
    assert bound.value == bound.parts["workload"] == expected
    assert solve(problem, "cpsat", time_limit=20, threads=1).objective == expected


def test_payload_capacity_binds_where_robot_count_does_not() -> None:
    """Four tasks needing 10 on robots carrying 10 and 1: only the strong robot can take any, so 4."""
    problem = CoalitionProblem(
        capabilities=CAPS,
        robots=(CoalitionRobot("A", frozenset(CAPS), 10), CoalitionRobot("B", frozenset(CAPS), 1)),
        tasks=tuple(CoalitionTask(f"T{i}", 1, frozenset({"a"}), 10) for i in range(4)),
        max_team_size=1, objective="makespan",
    )
    bound = objective_lower_bound(problem)
    assert (bound.parts["workload"], bound.parts["payload_workload"], bound.value) == (2, 4, 4)


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["makespan", "resource_cost", "weighted"])
def test_largest_preset_small_and_below_the_witness(objective: str) -> None:
    from dataclasses import replace

    from robosched.analysis.coalition import objective_value

    problem, witness = draw_with_witness(rng_for(0, 0), *FLEET_PRESETS["200r-2000t"], "200r-2000t")
    problem = replace(problem, objective=objective, resource_weight=0.25)
    tracemalloc.start()
    bound = objective_lower_bound(problem, time_limit=10)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 256 * 2**20
    assert 0 <= bound.value <= objective_value(problem, witness)
    assert bound.parts["makespan"] >= bound.parts["critical_path"] > 0
