"""The large transport presets: sizes as named, deterministic per seed, and every draw
schedulable by the rule dispatcher (feasible by construction)."""

from __future__ import annotations

import itertools

import pytest

from robosched.generators import PRESETS, generate
from robosched.generators.transport import CELL_BASE, cell_line
from robosched.io import problem_from_dict, problem_to_dict
from robosched.problems import TransportProblem
from robosched.solve import solve
from robosched.validate import validate

CELLS = {"cell-20j": (20, 8, 4, 3), "cell-50j": (50, 12, 6, 6)}  # jobs, machines, buffers, robots
LARGE = ("cell-20j", "cell-50j", "agv-30j")


def draw(preset: str, count: int = 1, seed: int = 0) -> list[TransportProblem]:
    return generate("transport", preset, count, seed=seed)  # type: ignore[return-value]


def test_listed() -> None:
    assert set(LARGE) <= set(PRESETS["transport"])


def test_line_layout() -> None:
    assert cell_line(8) == ["M1", "B1", "M2", "M3", "B2", "M4", "IN", "OUT", "M5", "B3", "M6", "M7", "B4", "M8"]
    line = cell_line(12)
    assert len(line) == 20 and line.index("IN") == 9 and line[8] == "M6" and line[11] == "M7"


@pytest.mark.parametrize("preset", sorted(CELLS))
def test_cell_shape(preset: str) -> None:
    n_jobs, n_machines, n_buffers, n_robots = CELLS[preset]
    for p in draw(preset, 2, seed=3):
        assert [s.id for s in p.machines] == [f"M{i}" for i in range(1, n_machines + 1)]
        assert all(s.setup == 20 for s in p.machines)
        assert len(p.buffers) == n_buffers and all(b.capacity in (1, 2) for b in p.buffers)
        assert len(p.jobs) == n_jobs and len(p.robots) == n_robots and p.blocking and p.return_to_end
        assert [r.start for r in p.robots][:2] == ["IN", "OUT"]
        for job in p.jobs:
            assert 4 <= len(job.operations) <= 6 and job.start == "IN" and job.end == "OUT"
            machines = [o.machines[0] for o in job.operations]
            assert len(set(machines)) == len(machines)
            assert all(20 <= o.processing <= 50 for o in job.operations)
        assert p.zones[0].stations == frozenset({"IN", "OUT"})
        half = n_machines // 2
        (conflict,) = p.move_conflicts
        assert conflict.first == (f"M{half}", f"M{half + 1}") and conflict.second == (f"M{half + 1}", f"M{half}")
        line = cell_line(n_machines)
        for a, b in itertools.combinations(line, 2):  # 8 + distance on the line, both ways
            d = CELL_BASE + abs(line.index(a) - line.index(b))
            assert p.loaded_time(a, b) == p.empty_time(b, a) == d
        assert p.loaded == p.empty


def test_agv_shape() -> None:
    for p in draw("agv-30j", 4, seed=2):
        assert [s.id for s in p.stations] == ["L/U", *(f"M{i}" for i in range(1, 7))]
        assert all(s.setup == 0 for s in p.machines) and not p.buffers
        assert not p.blocking and not p.return_to_end
        assert [r.id for r in p.robots] == ["V1", "V2", "V3", "V4"] and {r.start for r in p.robots} == {"L/U"}
        assert len(p.jobs) == 30 and p.loaded == p.empty
        for job in p.jobs:
            machines = [o.machines[0] for o in job.operations]
            assert 2 <= len(machines) <= 5 and all(a != b for a, b in itertools.pairwise(machines))
            assert all(3 <= o.processing <= 22 for o in job.operations)


@pytest.mark.parametrize("preset", LARGE)
def test_deterministic_and_round_trips(preset: str) -> None:
    a, b = draw(preset, 1, seed=11)[0], draw(preset, 1, seed=11)[0]
    assert a == b and problem_from_dict(problem_to_dict(a)) == a  # re-validates
    assert a != draw(preset, 1, seed=12)[0]


@pytest.mark.parametrize("preset", LARGE)
def test_priority_rule_schedules_a_draw(preset: str) -> None:
    p = draw(preset, 1, seed=5)[0]
    res = solve(p, "priority", time_limit=60, threads=1)
    assert res.schedule is not None and res.status.value == "feasible"
    assert validate(p, res.schedule) == []


@pytest.mark.slow
@pytest.mark.parametrize("preset", LARGE)
def test_every_seed_is_schedulable(preset: str) -> None:
    """Feasible by construction, checked on 30 seeds: the dispatcher's deadlock avoidance
    never gets stuck on these cells (about a minute for cell-50j)."""
    for seed in range(30):
        p = draw(preset, 1, seed=seed)[0]
        res = solve(p, "priority", time_limit=60, threads=1)
        assert res.schedule is not None and validate(p, res.schedule) == [], (preset, seed, res.message)
