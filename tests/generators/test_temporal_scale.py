"""Warehouse-scale temporal presets: sizes as named, and every draw feasible by its witness."""

from __future__ import annotations

import numpy as np
import pytest

from robosched.generators import PRESETS, generate, rng_for
from robosched.generators.temporal_scale import SCALE_PRESETS, draw_with_witness
from robosched.problems.schedule import Assignment, Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.validate import validate


def witness_schedule(problem: TemporalProblem, robot: np.ndarray, start: np.ndarray, finish: np.ndarray) -> Schedule:
    return Schedule(
        tuple(
            Assignment(t.id, (problem.robots[int(robot[i])],), int(start[i]), int(finish[i]))
            for i, t in enumerate(problem.tasks)
        )
    )


def test_presets_listed_with_their_sizes() -> None:
    assert set(SCALE_PRESETS) == {"t1k-r50", "t2k-r100", "t5k-r100", "t10k-r200"}
    assert set(SCALE_PRESETS) <= set(PRESETS["temporal"])
    assert SCALE_PRESETS["t10k-r200"] == (10000, 200) and SCALE_PRESETS["t5k-r100"] == (5000, 100)


def test_generated_counts_and_recipe() -> None:
    a, b = generate("temporal", "t1k-r50", 2, seed=5)
    for p in (a, b):
        assert len(p.tasks) == 1000 and len(p.robots) == 50
        assert p.proximity is not None and (p.proximity.metric, p.proximity.threshold) == ("manhattan", 1.0)
        assert all(t.location is not None and min(t.location) >= 1 and max(t.location) <= 22 for t in p.tasks)
        assert all(1 <= d <= 10 for t in p.tasks for d in t.durations.values())
        assert all(1 <= w.wait <= 10 for w in p.waits)
        assert 150 < len(p.waits) < 350  # about N/4
        assert 150 < sum(t.deadline is not None for t in p.tasks) < 350  # about a quarter
    assert a.name == "t1k-r50-0000" and a != b


@pytest.mark.parametrize(("n_tasks", "n_robots"), [(6, 2), (20, 3), (60, 5), (300, 10), (1000, 50)])
@pytest.mark.parametrize("seed", range(3))
def test_witness_is_a_feasible_schedule(n_tasks: int, n_robots: int, seed: int) -> None:
    problem, w = draw_with_witness(rng_for(seed, 0), n_tasks, n_robots, "x")
    assert validate(problem, witness_schedule(problem, w.robot, w.start, w.finish)) == []
    with_deadline = [(i, t.deadline) for i, t in enumerate(problem.tasks) if t.deadline is not None]
    assert all(d >= w.finish[i] for i, d in with_deadline)  # deadlines at or after the witness
    assert any(d - w.finish[i] <= 5 * n_tasks / n_robots for i, d in with_deadline) or not with_deadline


def test_deadlines_bind_sometimes() -> None:
    """The slack is drawn from U{0..5N/R}: some deadlines sit near the witness's finish."""
    problem, w = draw_with_witness(rng_for(1, 0), 1000, 50, "x")
    slack = np.array([t.deadline - w.finish[i] for i, t in enumerate(problem.tasks) if t.deadline is not None])
    assert slack.min() >= 0 and slack.max() <= 100
    assert (slack <= 10).sum() > 5 and (slack >= 90).sum() > 5


def test_same_seed_same_instance() -> None:
    assert draw_with_witness(rng_for(4, 2), 200, 10, "x")[0] == draw_with_witness(rng_for(4, 2), 200, 10, "x")[0]


@pytest.mark.slow
def test_largest_preset_is_feasible() -> None:
    problem, w = draw_with_witness(rng_for(0, 0), *SCALE_PRESETS["t10k-r200"], "t10k-r200-0000")
    assert len(problem.tasks) == 10000 and len(problem.robots) == 200
    assert validate(problem, witness_schedule(problem, w.robot, w.start, w.finish)) == []
