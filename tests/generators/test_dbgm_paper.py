"""The DBGM paper's metric definitions (``paper_*`` keys), the ``dbgm-table1`` presets and
the Table II instance builder."""

from __future__ import annotations

from pathlib import Path

import pytest

from robosched.generators import PRESETS, generate
from robosched.generators.coalition import (
    FAILURE_PAYLOADS,
    TABLE_I_SIZES,
    TABLE_II_PAPER_SUBTEAMS,
    TABLE_II_REQUIRED,
    table2_instance,
)
from robosched.problems import Assignment, CoalitionProblem, CoalitionRobot, CoalitionTask, RobotFailure, Schedule
from robosched.solve import solve
from robosched.validate import metrics, validate
from tests.helpers.coalition import good, problem

ROOT = Path(__file__).resolve().parents[2]


def test_paper_metrics_hand_checked() -> None:
    m = metrics(problem(), good())
    assert m["paper_ms"] == 6
    # idle steps: big none, small [3, 4), arm [0, 6) -> 1 + 6
    assert m["paper_ir"] == 7
    # excess: t1 14-12, t2 5-4, t3 19-18
    assert m["paper_rc"] == 4
    ratio = 4 / ((14 + 12) + (5 + 4) + (19 + 18))
    assert m["paper_payload_ratio"] == pytest.approx(ratio)
    assert m["paper_objective"] == pytest.approx(6 + ratio)  # Eq. (7), weight 1
    # robosched's own keys keep their values beside them
    assert m["makespan"] == 6 and m["resource_cost"] == 4 and m["idle_time"] == 7
    assert m["idle_rate"] == pytest.approx(7 / 18)
    assert m["weighted"] == pytest.approx(6 + 0.5 * 4)  # resource_weight, not Eq. (7)


def test_paper_ir_does_not_count_a_failed_robot() -> None:
    p = problem((RobotFailure("arm", 2),))
    assert validate(p, good()) == []
    m = metrics(p, good())
    assert m["paper_ir"] == 1 + 2  # small idle in [3, 4); arm idle in [0, 2), failed after
    assert m["paper_ir"] == m["idle_time"]


def test_metrics_cost_does_not_grow_with_durations() -> None:
    """IR is computed from merged intervals, not one set entry per busy time step: a
    duration of 10^9 took over 5 GB and never finished before."""
    import time

    big = 10**9
    p = CoalitionProblem(
        capabilities=("move", "grasp"),
        robots=(CoalitionRobot("big", {"move", "grasp"}, 14), CoalitionRobot("small", {"move"}, 5)),
        tasks=(CoalitionTask("t1", big, {"move", "grasp"}, 12), CoalitionTask("t2", 3, {"move"}, 4)),
        max_team_size=2,
        failures=(RobotFailure("small", big // 2),),
    )
    s = Schedule((Assignment("t1", ("big",), 0, big), Assignment("t2", ("small",), 1, 4)))
    t0 = time.perf_counter()
    assert validate(p, s) == []
    m = metrics(p, s)
    assert time.perf_counter() - t0 < 1.0  # generous: it takes microseconds
    assert m["paper_ms"] == big
    assert m["paper_ir"] == (big // 2 - 3) == m["idle_time"]  # small: idle until it fails, but [1, 4)


def test_table_one_ir_is_robots_times_ms_minus_tasks() -> None:
    """The identity that says Table I has unit tasks on single robots, on the paper's numbers."""
    table = {  # (robots, tasks): [(MS, IR)] for RAND, GRP, DBGM
        (6, 18): [(6.06, 18.36), (5.83, 16.98), (5.73, 16.38)],
        (6, 100): [(24.95, 49.72), (22.10, 32.60), (21.05, 26.30)],
        (10, 100): [(14.95, 49.49), (14.00, 40.00), (13.25, 32.50)],
    }
    for (robots, tasks), cells in table.items():
        for ms, ir in cells:
            assert robots * ms - tasks == pytest.approx(ir, abs=0.03)


@pytest.mark.parametrize("preset", list(TABLE_I_SIZES))
def test_table_one_presets(preset: str) -> None:
    n_robots, n_tasks = TABLE_I_SIZES[preset]
    assert preset in PRESETS["coalition"]
    problems = generate("coalition", preset, 3, seed=5)
    for p in problems:
        assert isinstance(p, CoalitionProblem)
        assert len(p.robots) == n_robots and len(p.tasks) == n_tasks
        assert p.max_team_size == 1
        assert all(t.duration == 1 for t in p.tasks)
        assert all(2 <= t.payload <= 20 and len(t.capabilities) == 1 for t in p.tasks)
        assert all(2 <= r.payload <= 20 and r.capabilities for r in p.robots)
        assert all(p.feasible_teams(t.id) for t in p.tasks)  # every task doable by one robot
        assert len(p.precedence) == min(round(0.2 * n_tasks), n_tasks - 1)
        assert len({b for _, b in p.precedence}) == len(p.precedence)
    # unit tasks on single robots: IR = robots x MS - tasks
    res = solve(problems[0], "grp")
    m = res.metrics
    assert m["paper_ir"] == n_robots * m["paper_ms"] - n_tasks


def test_table_two_minimum_payload_teams() -> None:
    p = table2_instance()
    assert [r.payload for r in p.robots] == list(FAILURE_PAYLOADS)
    assert [t.payload for t in p.tasks] == list(TABLE_II_REQUIRED)
    best = []
    for t in p.tasks:
        assert all(len(team) == 2 for team in p.feasible_teams(t.id))  # individually uncompletable
        team = min(p.feasible_teams(t.id), key=lambda tm: p.team_excess(tm, t.id))
        best.append(tuple(int(r[1:]) for r in team))
    assert tuple(best) == TABLE_II_PAPER_SUBTEAMS


def test_table_two_failed_needs_a_triple_for_28() -> None:
    p = table2_instance(failed=True)
    assert p.failure_time("R1") == 0 and p.max_team_size == 3
    best = []
    for t in p.tasks:
        teams = [tm for tm in p.feasible_teams(t.id) if "R1" not in tm]
        best.append(min(teams, key=lambda tm: p.team_excess(tm, t.id)))
    # 20 = 5 + 5 + 10 exactly: a triple beats the pair R3+R6 (22) once R1 is gone
    assert best == [
        ("R3", "R4"),
        ("R2", "R4"),
        ("R4", "R5", "R6"),
        ("R3", "R6"),
        ("R2", "R6"),
        ("R2", "R3"),
        ("R2", "R4", "R6"),
    ]


@pytest.mark.parametrize("method", ["cpsat", "grp"])
def test_table_two_rows_solved_alone_pick_the_papers_team(method: str) -> None:
    for required, expected in zip(TABLE_II_REQUIRED, TABLE_II_PAPER_SUBTEAMS, strict=True):
        p = table2_instance(required=(required,))
        res = solve(p, method, time_limit=10, threads=1)
        (row,) = res.schedule.assignments
        assert tuple(int(r[1:]) for r in sorted(row.robots, key=lambda r: int(r[1:]))) == expected


def test_docs_do_not_call_resource_weight_the_papers_lambda() -> None:
    texts = [
        (ROOT / "README.md").read_text(),
        (ROOT / "robosched/problems/coalition.py").read_text(),
        (ROOT / "robosched/generators/coalition.py").read_text(),
        (ROOT / "robosched/validate/coalition.py").read_text(),
    ]
    for text in texts:
        assert "paper's lambda = 0.1 as" not in text
        for line in text.splitlines():
            if "lambda" in line.lower() and "resource_weight" in line:
                assert "not" in line.lower(), line
