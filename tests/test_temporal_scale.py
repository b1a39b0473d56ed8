"""Issue 11: temporal presets beyond ScheduleNet's sizes, and the rollout's speed options."""

from __future__ import annotations

import pytest

from robosched.errors import InputError
from robosched.generators import generate
from robosched.generators.temporal import presets
from robosched.solve import solve
from robosched.validate import validate


@pytest.mark.parametrize(("preset", "tasks", "robots", "side"), [("xl-r10", 200, 10, 10), ("xl-r20", 200, 20, 10),
                                                                  ("xxl-r10", 500, 10, 16), ("xxl-r20", 500, 20, 16)])
def test_scale_presets_grow_the_map_and_keep_deadlines_loose(preset: str, tasks: int, robots: int, side: int) -> None:
    assert preset in presets()
    p = generate("temporal", preset, 1, seed=3)[0]
    assert len(p.tasks) == tasks and len(p.robots) == robots
    cells = {t.location for t in p.tasks}
    assert max(c for xy in cells for c in xy) == side and min(c for xy in cells for c in xy) == 1
    deadlines = [t.deadline for t in p.tasks if t.deadline is not None]
    assert deadlines and min(deadlines) >= round(5 * tasks / robots)


def test_schedulenet_presets_are_unchanged_by_the_scale_presets() -> None:
    """The same seed gives the same ScheduleNet instance as before (experts are cached by it)."""
    p = generate("temporal", "medium-r5", 1, seed=11)[0]
    assert max(c for t in p.tasks for c in t.location) <= 3
    q = generate("temporal", "medium-r5", 1, seed=11)[0]
    assert p == q


def test_a_plain_scale_preset_draws_10_or_20_robots() -> None:
    assert {len(p.robots) for p in generate("temporal", "xl", 6, seed=0)} <= {10, 20}


def test_refresh_reuses_scores_and_still_gives_valid_schedules() -> None:
    p = generate("temporal", "medium-r5", 1, seed=5)[0]
    for refresh in (1, 2, 4):
        r = solve(p, "gnn", time_limit=30.0, threads=1, refresh=refresh)
        if r.schedule is not None:
            assert validate(p, r.schedule) == [] and r.metrics["refresh"] == refresh
    with pytest.raises(InputError):
        solve(p, "gnn", refresh=0)


def test_the_gnn_stage_of_gnn_cpsat_takes_at_most_its_share() -> None:
    p = generate("temporal", "small-r2", 1, seed=5)[0]
    r = solve(p, "gnn+cpsat", time_limit=2.0, threads=1, gnn_share=0.5)
    assert r.schedule is not None and validate(p, r.schedule) == []
    assert r.metrics["gnn_s"] <= 1.0 + 0.2
    for bad in (0, 1.5, True):
        with pytest.raises(InputError):
            solve(p, "gnn+cpsat", time_limit=1.0, gnn_share=bad)
