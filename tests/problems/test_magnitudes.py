"""Supported magnitudes (README "Supported magnitudes"): times up to MAX_TIME, horizons up
to MAX_HORIZON, counts up to MAX_COUNT; anything larger is refused at load with one line
naming the field, and the MILP does not claim a proof its integrality tolerance cannot give."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pyomo.environ as pyo
import pytest

from robosched.errors import InputError
from robosched.formulations.milp.common import solve_pyomo
from robosched.io import load_problem
from robosched.problems import CoalitionProblem, TemporalProblem
from robosched.problems.coalition import CoalitionRobot, CoalitionTask
from robosched.problems.common import MAX_COUNT, MAX_HORIZON, MAX_TIME
from robosched.problems.temporal import TemporalTask
from robosched.result import Status
from robosched.solve import solve
from tests.cli.test_bad_input import COALITION, TEMPORAL, TRANSPORT, assert_one_line_error, call, edit, write

HUGE = 10**19
# (instance, field path to edit, the field the message names)
TIME_FIELDS = [
    (TEMPORAL, "tasks.1.durations.a", "tasks[1].durations.a"),
    (TEMPORAL, "waits.0.wait", "waits[0].wait"),
    (COALITION, "tasks.0.duration", "tasks[0].duration"),
    (COALITION, "tasks.0.release", "tasks[0].release"),
    (TRANSPORT, "jobs.0.operations.0.processing", "jobs[0].operations[0].processing"),
]


@pytest.mark.parametrize(("base", "path", "field"), TIME_FIELDS, ids=[f[1] for f in TIME_FIELDS])
def test_huge_time_is_refused_at_load(base: dict[str, Any], path: str, field: str, tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    inst = write(tmp_path / "big.json", edit(base, path, HUGE))
    out = tmp_path / "r.json"
    line = assert_one_line_error(call(capsys, "solve", str(inst), "-m", "cpsat", "--out", str(out)),
                                 str(inst), field, f"at most {MAX_TIME}", "Supported magnitudes", str(HUGE))
    assert line.startswith(f"robosched: error: {inst}: {field}: ")
    assert not out.exists()


@pytest.mark.parametrize(("base", "path", "field"), TIME_FIELDS, ids=[f[1] for f in TIME_FIELDS])
def test_largest_supported_time_is_accepted(base: dict[str, Any], path: str, field: str, tmp_path: Path) -> None:
    data = edit(base, path, MAX_TIME)
    load_problem(write(tmp_path / "ok.json", data))
    with pytest.raises(InputError, match="at most"):
        load_problem(write(tmp_path / "over.json", edit(data, path, MAX_TIME + 1)))


def test_other_magnitudes_are_refused(tmp_path: Path) -> None:
    cases = [
        ({**TEMPORAL, "stn_edges": [{"source": "1:finish", "target": "2:start", "bound": -HUGE}]},
         "stn_edges[0].bound", f"at least {-MAX_TIME}"),
        ({**COALITION, "failures": [{"robot": "R1", "time": HUGE}]}, "failures[0].time", "at most"),
        (edit(COALITION, "robots.0.payload", MAX_COUNT + 1), "robots[0].payload", f"at most {MAX_COUNT}"),
        (edit(COALITION, "max_team_size", HUGE), "max_team_size", "count"),
        (edit(TRANSPORT, "stations.0", {"id": "B", "kind": "buffer", "capacity": 10**9}), "stations[0].capacity", "count"),
        ({**TRANSPORT, "breakdowns": [{"machine": "M1", "start": 1, "end": HUGE}]}, "breakdowns[0].end", "at most"),
    ]
    for data, field, words in cases:
        with pytest.raises(InputError) as info:
            load_problem(write(tmp_path / "x.json", data))
        assert info.value.field == field and words in str(info.value), str(info.value)


def test_horizon_above_the_limit_is_refused() -> None:
    """Every time in range, their sum not: the models' domains span the horizon."""
    n = MAX_HORIZON // MAX_TIME + 1
    tasks = [CoalitionTask(f"T{i}", MAX_TIME, frozenset()) for i in range(n)]
    with pytest.raises(InputError, match="horizon") as info:
        CoalitionProblem((), (CoalitionRobot("R1", frozenset(), 1),), tuple(tasks), objective="makespan")
    assert info.value.field == "horizon" and str(MAX_HORIZON) in str(info.value)
    CoalitionProblem((), (CoalitionRobot("R1", frozenset(), 1),), tuple(tasks[:-1]), objective="makespan")


def test_fine_resource_weight_names_the_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    inst = write(tmp_path / "w.json", {**COALITION, "resource_weight": 1e-07})
    assert_one_line_error(call(capsys, "solve", str(inst), "-m", "cpsat"), str(inst), "resource_weight", "6 decimal")
    inst = write(tmp_path / "w.json", {**COALITION, "resource_weight": 1e-06})
    load_problem(inst)


ROOT = Path(__file__).resolve().parents[2]
FAILURE = ROOT / "instances" / "coalition" / "failure-0000.json"
BIG = "99999999999999999999"


@pytest.fixture(scope="module")
def plan(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from robosched.io import save_result

    path = tmp_path_factory.mktemp("plan") / "plan.json"
    save_result(solve(load_problem(FAILURE), "grp", time_limit=1), path)
    return path


def test_adapt_at_is_checked_like_the_instance(plan: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "a.json"
    assert_one_line_error(call(capsys, "adapt", str(FAILURE), str(plan), "--robot", "R1", "--at", BIG, "--out", str(out)),
                          "--at", f"at most {MAX_TIME}")
    assert not out.exists()


def test_simulate_failures_are_checked_like_the_instance(plan: Path, tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]) -> None:
    sim = tmp_path / "sim"
    for spec, words in ((f"R1@{BIG}", f"at most {MAX_TIME}"), ("R1@" + "9" * 5000, "5000-digit")):
        args = ("simulate", str(FAILURE), str(plan), "--failures", spec, "--runs", "2", "--out", str(sim))
        assert_one_line_error(call(capsys, *args), "--failures", words)
    assert not sim.exists()


def test_horizon_option_is_checked_like_the_instance(capsys: pytest.CaptureFixture[str]) -> None:
    temporal = ROOT / "instances" / "temporal" / "schedulenet-00374.json"
    assert_one_line_error(call(capsys, "solve", str(temporal), "-m", "milp", "-O", f"horizon={BIG}"), "horizon",
                          f"at most {MAX_HORIZON}")


# ---------------------------------------------------------------------------- the MILP's claims
def _wide(bound: float, infeasible: bool) -> pyo.ConcreteModel:
    """min x over x in [1, bound] (optimal 1), or with x <= 0 added (infeasible)."""
    m = pyo.ConcreteModel()
    m.x = pyo.Var(bounds=(0, bound))
    m.b = pyo.Var(within=pyo.Binary)
    m.c = pyo.Constraint(expr=m.x >= 1)
    if infeasible:
        m.d = pyo.Constraint(expr=m.x <= 0)
    m.obj = pyo.Objective(expr=m.x + m.b)
    return m


def test_milp_proofs_need_a_tolerance_below_half_a_time_unit() -> None:
    """Up to 2.5e9 the integrality tolerance is tightened to a quarter time unit over the
    model's big-Ms, so proofs hold; beyond, HiGHS's finest tolerance (1e-10) can hide half
    a time unit and neither infeasible nor optimal is claimed."""
    small = solve_pyomo(_wide(10, True), time_limit=5, threads=1)
    assert small.status is Status.INFEASIBLE
    assert solve_pyomo(_wide(10**6, True), time_limit=5, threads=1).status is Status.INFEASIBLE
    opt = solve_pyomo(_wide(10**6, False), time_limit=5, threads=1, abs_gap=0.5)
    assert opt.status is Status.OPTIMAL and opt.objective == pytest.approx(1)
    wide = solve_pyomo(_wide(10**10, True), time_limit=5, threads=1)
    assert wide.status is Status.UNKNOWN and wide.bound is None and "not a proof" in wide.message
    opt = solve_pyomo(_wide(10**10, False), time_limit=5, threads=1, abs_gap=0.5)
    assert opt.status is Status.FEASIBLE and opt.bound is None and opt.objective == pytest.approx(1)
    assert "integrality tolerance" in opt.message
    loose = solve_pyomo(_wide(10**6, True), time_limit=5, threads=1, options={"mip_feasibility_tolerance": 1e-6})
    assert loose.status is Status.UNKNOWN  # the user's own tolerance is kept, and judged


def test_milp_at_a_million_horizon_proves_its_optimum() -> None:
    """A 10**7-duration task made HiGHS (integrality tolerance 1e-6) return overlapping
    tasks; with the tolerance scaled to the horizon the optimum is proved and validated."""
    tasks = tuple(TemporalTask(str(i), {"0": 400_000 + i, "1": 400_000}) for i in range(3))
    problem = TemporalProblem(robots=("0", "1"), tasks=tasks, proximity=None)
    result = solve(problem, "milp", time_limit=10, threads=1)
    assert result.status is Status.OPTIMAL and result.objective == 800_000 == result.bound


def test_milp_past_its_tolerances_claims_no_optimum() -> None:
    tasks = tuple(TemporalTask(str(i), {"0": 10**9 - i, "1": 10**9 - 5}) for i in range(6))
    problem = TemporalProblem(robots=("0", "1"), tasks=tasks, proximity=None)
    result = solve(problem, "milp", time_limit=10, threads=1)
    assert result.status in (Status.FEASIBLE, Status.UNKNOWN) and result.bound is None
    assert "not a proof" in result.message or result.status is Status.UNKNOWN
    json.dumps(result.to_dict())  # still a writable result
