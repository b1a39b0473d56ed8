"""Fleet-scale coalition presets: sizes as named, the recipe's mix, and every draw feasible by a witness."""

from __future__ import annotations

from collections import Counter

import pytest

from robosched.generators import PRESETS, generate, rng_for
from robosched.generators.coalition_scale import FLEET_PRESETS, LIGHT_MAX, best_payloads, draw_with_witness
from robosched.problems.coalition import CoalitionRobot
from robosched.validate import validate


def test_presets_listed_with_their_sizes() -> None:
    assert FLEET_PRESETS == {"50r-500t": (50, 500, 3), "100r-1000t": (100, 1000, 4), "200r-2000t": (200, 2000, 4)}
    assert set(FLEET_PRESETS) <= set(PRESETS["coalition"])


def test_generated_sizes_and_recipe() -> None:
    problems = generate("coalition", "50r-500t", 6, seed=3)
    objectives = Counter(p.objective for p in problems)
    for p in problems:
        assert (len(p.robots), len(p.tasks), p.max_team_size) == (50, 500, 3)
        assert not p.failures
        assert len(p.precedence) == 100  # 20%
        assert 50 < sum(t.release > 0 for t in p.tasks) < 150  # about a fifth
        assert all(1 <= t.duration <= 10 and len(t.capabilities) == 1 for t in p.tasks)
        heavy = [t for t in p.tasks if t.payload > LIGHT_MAX]
        assert 100 < len(heavy) < 200  # about 30%
        assert any(t.payload > 2 * LIGHT_MAX for t in heavy)  # some need three robots
    assert len(objectives) >= 2 and problems[0].name == "50r-500t-0000"


@pytest.mark.parametrize(("n_robots", "n_tasks", "m"), [(3, 6, 2), (6, 20, 3), (12, 60, 4), (50, 500, 3)])
@pytest.mark.parametrize("seed", range(3))
def test_witness_is_a_feasible_schedule(n_robots: int, n_tasks: int, m: int, seed: int) -> None:
    problem, witness = draw_with_witness(rng_for(seed, 0), n_robots, n_tasks, m, "x")
    assert validate(problem, witness) == []
    assert all(len(a.robots) <= m for a in witness.assignments)


def test_best_payloads_needs_the_capability() -> None:
    robots = [
        CoalitionRobot("a", frozenset({"mobility"}), 20),
        CoalitionRobot("b", frozenset({"mobility"}), 18),
        CoalitionRobot("c", frozenset({"manipulation"}), 3),
    ]
    assert best_payloads(robots, "mobility", 3) == [20, 38, 41]
    assert best_payloads(robots, "manipulation", 3) == [3, 23, 41]


def test_same_seed_same_instance() -> None:
    assert draw_with_witness(rng_for(4, 2), 20, 80, 3, "x")[0] == draw_with_witness(rng_for(4, 2), 20, 80, 3, "x")[0]


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["100r-1000t", "200r-2000t"])
def test_large_presets_are_feasible(preset: str) -> None:
    problem, witness = draw_with_witness(rng_for(0, 0), *FLEET_PRESETS[preset], preset)
    assert max(len(a.robots) for a in witness.assignments) == 4
    assert validate(problem, witness) == []
