"""Coalition failures and adaptation: pricing a kept task and fixed robots, the saved failed
instance, failures at time 0, dead ends and proven infeasibility.

The instance files are copies of ``shared/regressions/coalition/`` (see its README), kept
in ``tests/data/regressions/coalition/`` so the suite does not depend on that folder.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from robosched.adapt import adapt, with_failure
from robosched.io import load_problem, load_schedule, problem_from_dict
from robosched.problems.coalition import CoalitionProblem, CoalitionRobot, CoalitionTask, RobotFailure
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import metrics, objective_value, validate

DATA = Path(__file__).resolve().parent / "data" / "regressions" / "coalition"
HELPER_INSTANCE = DATA / "adapt-helper-instance.json"
HELPER_PLAN = DATA / "adapt-helper-plan.json"
HEURISTICS = ("rand", "grp", "priority")


def robosched(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "robosched.cli", *args], capture_output=True, text=True, check=False)


def _helper_case() -> tuple[CoalitionProblem, object, RobotFailure]:
    plan, _ = load_schedule(HELPER_PLAN)
    return load_problem(HELPER_INSTANCE), plan, RobotFailure("C", 4)


# ------------------------------------------------------------------ adapt prices a kept task
@pytest.mark.parametrize("method", ["cpsat", "milp"])
def test_13_adapt_prices_a_kept_task_with_a_larger_team_than_needed(method: str) -> None:
    """Kept task W runs on [C, B] although C alone can do it: its excess payload is
    B's 6 + C's 4 - 2 = 8, not C's 2. CP-SAT claimed optimal 8.1; the schedule is 8.7."""
    problem, plan, failure = _helper_case()
    result = adapt(problem, plan, failure, method=method, time_limit=10, threads=1)
    failed = with_failure(problem, failure)
    assert result.status is Status.OPTIMAL, result.message
    assert result.schedule is not None and validate(failed, result.schedule) == []
    assert result.schedule.by_task()["W"].robots == ("C", "B")  # the kept row keeps its robots
    assert math.isclose(result.objective, objective_value(failed, result.schedule))
    assert math.isclose(result.objective, 8.7) and math.isclose(result.bound, 8.7)


def test_13_models_price_fixed_robots_from_the_listed_robots() -> None:
    """At the model level too (the central contract compares a model's own objective):
    both builders price a fixed row from its listed robots."""
    import pyomo.environ as pyo

    from robosched.formulations.cpsat import coalition as cpsat
    from robosched.formulations.milp import coalition as milp

    problem, plan, failure = _helper_case()
    failed = with_failure(problem, failure)
    rows = plan.by_task()
    fixed = {"W": rows["W"].robots}
    m = milp.build(failed, fixed_robots=fixed)
    teams = {t.id: rows[t.id].robots for t in problem.tasks}
    teams["Y"], teams["W"] = ("A", "B"), ("C",)  # the model's team literals: minimal teams
    milp.set_start(m, teams, {t: a.start for t, a in rows.items()})
    assert math.isclose(pyo.value(m.resource_cost), metrics(problem, plan)["resource_cost"])
    cm = cpsat.build(failed, fixed_robots=fixed)
    assert cm.fixed_robots == fixed


def test_13_cli_command_of_the_report(tmp_path: Path) -> None:
    out = tmp_path / "adapted.json"
    run = robosched(
        "adapt", str(HELPER_INSTANCE), str(HELPER_PLAN), "--robot", "C", "--at", "4", "--threads", "1", "-o", str(out)
    )
    assert run.returncode == 0, run.stderr
    data = json.loads(out.read_text())
    assert data["status"] == "optimal"
    assert math.isclose(data["objective"], 8.7) and math.isclose(data["objective"], data["metrics"]["weighted"])


# ------------------------------------------------------------------ adapt saves the failed instance
@pytest.mark.parametrize("method", ["cpsat", "milp"])
def test_10_adapt_saves_the_failed_instance_and_its_metrics_agree_with_validate(tmp_path: Path, method: str) -> None:
    out, failed = tmp_path / "adapted.json", tmp_path / "failed.json"
    run = robosched(
        "adapt",
        str(HELPER_INSTANCE),
        str(HELPER_PLAN),
        "--robot",
        "C",
        "--at",
        "4",
        "--threads",
        "1",
        "-m",
        method,
        "-o",
        str(out),
        "--save-instance",
        str(failed),
    )
    assert run.returncode == 0, run.stderr
    saved = load_problem(failed)
    assert saved.failures == (RobotFailure("C", 4),)
    check = robosched("validate", str(failed), str(out))
    assert check.returncode == 0, check.stdout + check.stderr
    written = json.loads(out.read_text())
    shown = dict(item.split("=") for item in check.stdout.strip().removeprefix("feasible: ").split(", "))
    assert set(shown) <= set(written["metrics"])  # (a solver may add its own statistics)
    for key, value in shown.items():
        assert math.isclose(float(value), written["metrics"][key], rel_tol=1e-5), key
    schedule, _ = load_schedule(out)
    assert metrics(saved, schedule) == {k: written["metrics"][k] for k in shown}
    assert math.isclose(written["objective"], objective_value(saved, schedule))


# ------------------------------------------------------------------ a failure at time 0
@pytest.mark.parametrize("method", HEURISTICS)
def test_14_a_failure_at_time_0_is_a_failure(method: str) -> None:
    problem = load_problem(DATA / "heuristic-fail-at-0.json")
    result = solve(problem, method, threads=1)
    assert result.status is Status.FEASIBLE, result.message
    assert result.schedule is not None and validate(problem, result.schedule) == []
    assert all(a.end == a.start for a in result.schedule.assignments if "R4" in a.robots)
    assert result.objective >= solve(problem, "cpsat", time_limit=10, threads=1).bound - 1e-6


@pytest.mark.parametrize("method", HEURISTICS)
def test_14_never_done_instance_is_scheduled_or_called_a_dead_end(method: str) -> None:
    problem = load_problem(DATA / "heuristic-never-done.json")
    exact = solve(problem, "cpsat", time_limit=10, threads=1)
    assert exact.status is Status.OPTIMAL and math.isclose(exact.objective, 22)
    result = solve(problem, method, threads=1)
    assert "can never be done" not in result.message
    if result.status is Status.FEASIBLE:
        assert validate(problem, result.schedule) == [] and result.objective >= 22 - 1e-6
    else:
        assert result.status is Status.UNKNOWN and f"{method} got stuck" in result.message


def test_14_grp_is_rescued_on_the_never_done_instance() -> None:
    """The second (earliest-deadline) pass avoids grp's dead end there, and says so."""
    problem = load_problem(DATA / "heuristic-never-done.json")
    result = solve(problem, "grp", threads=1)
    assert result.status is Status.FEASIBLE, result.message
    assert "first pass got stuck" in result.message


STUCK = {  # found by the differential test's generator: grp gets stuck, the optimum is 7
    "kind": "coalition",
    "name": "stuck",
    "capabilities": ["a"],
    "robots": [
        {"id": "R0", "capabilities": [], "payload": 6},
        {"id": "R1", "capabilities": [], "payload": 6},
        {"id": "R2", "capabilities": ["a"], "payload": 5},
        {"id": "R3", "capabilities": [], "payload": 1},
    ],
    "tasks": [
        {"id": "T0", "duration": 1, "capabilities": [], "payload": 8},
        {"id": "T1", "duration": 5, "capabilities": [], "payload": 10},
        {"id": "T2", "duration": 2, "capabilities": ["a"], "payload": 3},
        {"id": "T3", "duration": 2, "capabilities": [], "payload": 6},
    ],
    "precedence": [["T0", "T3"], ["T1", "T2"], ["T1", "T3"]],
    "max_team_size": 2,
    "failures": [{"robot": "R2", "time": 7}, {"robot": "R3", "time": 10}],
    "objective": "resource_cost",
}


def test_14_a_dead_end_says_the_heuristic_got_stuck_not_that_the_task_is_impossible() -> None:
    problem = problem_from_dict(STUCK)
    assert solve(problem, "cpsat", time_limit=10, threads=1).objective == 7
    result = solve(problem, "grp", threads=1)
    assert result.status is Status.UNKNOWN
    assert result.message.startswith("grp got stuck: no robot or subteam it can still choose can do task 'T2'")
    assert "may still be feasible (try cpsat)" in result.message and "can never be done" not in result.message


@pytest.mark.parametrize("method", HEURISTICS)
def test_14_a_proven_infeasibility_is_reported_as_infeasible(method: str) -> None:
    """Only robot R0 can do T (duration 5), and it fails at 3: that is a proof."""
    problem = CoalitionProblem(
        capabilities=("a",),
        robots=(CoalitionRobot("R0", {"a"}, 1), CoalitionRobot("R1", set(), 1)),
        tasks=(CoalitionTask("T", 5, {"a"}), CoalitionTask("U", 1, set())),
        failures=(RobotFailure("R0", 3),),
    )
    result = solve(problem, method, threads=1)
    assert result.status is Status.INFEASIBLE and result.schedule is None
    assert "'T'" in result.message and "R0 at 3" in result.message


@pytest.mark.parametrize("limit", [0.05, 0.3, 10.0])
def test_the_dbgm_rollout_keeps_within_the_replans_limit(limit: float) -> None:
    """The learned re-plan's rollout gets what the checks and the greedy hint left of the
    re-plan's own limit, at most REPLAN_S: a 100 ms re-plan budget is not a 1 s rollout."""
    from robosched.learning.coalition.adapt import REPLAN_S

    problem, plan, failure = _helper_case()
    result = adapt(problem, plan, failure, method="dbgm", time_limit=limit, threads=1)
    assert result.schedule is not None and validate(with_failure(problem, failure), result.schedule) == []
    assert result.metrics["rollout_limit_s"] <= min(limit, REPLAN_S)
