"""`robosched adapt`: re-plan a coalition schedule after a failure, validated against it."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from robosched.adapt import with_failure
from robosched.io import load_problem, load_schedule
from robosched.problems import RobotFailure
from robosched.validate import validate

ROOT = Path(__file__).resolve().parents[2]
INSTANCE = ROOT / "instances" / "coalition" / "failure-0000.json"


def robosched(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "robosched.cli", *args], capture_output=True, text=True, check=False)


def test_adapt_replans_around_the_failed_robot(tmp_path: Path) -> None:
    plan, adapted = tmp_path / "plan.json", tmp_path / "adapted.json"
    assert robosched("solve", str(INSTANCE), "-t", "5", "--threads", "1", "-o", str(plan)).returncode == 0
    run = robosched("adapt", str(INSTANCE), str(plan), "--robot", "R5", "--at", "9", "-t", "5", "-o", str(adapted))
    assert run.returncode == 0, run.stderr
    assert "status     optimal" in run.stdout
    schedule, _ = load_schedule(adapted)
    failed = with_failure(load_problem(INSTANCE), RobotFailure("R5", 9))
    assert schedule is not None and validate(failed, schedule) == []
    assert all(a.end <= 9 for a in schedule.assignments if "R5" in a.robots)
    assert json.loads(adapted.read_text())["method"] == "adapt:cpsat"


def test_adapt_names_an_unknown_robot_on_one_line(tmp_path: Path) -> None:
    plan = tmp_path / "plan.json"
    assert robosched("solve", str(INSTANCE), "-m", "grp", "-o", str(plan)).returncode == 0
    run = robosched("adapt", str(INSTANCE), str(plan), "--robot", "R99", "--at", "3")
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and "R99" in run.stderr


def test_adapt_a_robot_that_already_fails_keeps_the_earlier_failure(tmp_path: Path) -> None:
    """R1 fails at 10 in the instance: a failure at 4 replaces it, one at 12 changes nothing,
    and the saved instance lists R1 once (a file listing a robot twice is bad input)."""
    plan = tmp_path / "plan.json"
    assert robosched("solve", str(INSTANCE), "-m", "grp", "-o", str(plan)).returncode == 0
    out = tmp_path / "adapted.json"
    for at, expected in ((4, 4), (12, 10)):
        saved = tmp_path / f"failed-{at}.json"
        run = robosched("adapt", str(INSTANCE), str(plan), "--robot", "R1", "--at", str(at), "-o", str(out),
                        "--save-instance", str(saved))
        assert run.returncode == 0, run.stderr
        failed = load_problem(saved)
        assert failed.failure_time("R1") == expected and len(failed.failures) == 1
        schedule, _ = load_schedule(out)
        if schedule is not None:
            assert validate(failed, schedule) == []


def test_adapt_says_its_optimum_is_given_the_executed_prefix(tmp_path: Path) -> None:
    """tiny-0000, R2 failing at 9: the adapted plan is optimal at 25 with the kept tasks where
    they ran, but the saved instance solved alone reaches 21.1, so a bare "optimal 25" was
    false for it. The claim is now conditional, in message and metrics."""
    from robosched.solve import solve

    instance = ROOT / "instances" / "coalition" / "tiny-0000.json"
    plan, adapted, saved = tmp_path / "plan.json", tmp_path / "adapted.json", tmp_path / "failed.json"
    assert robosched("solve", str(instance), "-t", "10", "--threads", "1", "-o", str(plan)).returncode == 0
    run = robosched("adapt", str(instance), str(plan), "--robot", "R2", "--at", "9", "-t", "10", "--threads", "1",
                    "-o", str(adapted), "--save-instance", str(saved))
    assert run.returncode == 0, run.stderr
    assert "solving it alone may do better" in run.stdout
    data = json.loads(adapted.read_text())
    assert data["status"] == "optimal" and data["metrics"]["conditional_on_prefix"] is True
    assert data["message"].startswith("optimal given the executed prefix (3 tasks started before 9 kept)")
    alone = solve(load_problem(saved), "cpsat", time_limit=10, threads=1)
    assert alone.objective is not None and alone.objective < data["bound"]  # why the claim must be conditional


def test_adapt_regression_objective_is_its_schedules(tmp_path: Path) -> None:
    """The shared regression: `adapt INSTANCE PLAN --robot C --at 4 --threads 1` claimed
    optimal 8.1 while its own schedule's weighted objective is 8.7."""
    data_dir = ROOT / "tests" / "data" / "regressions" / "coalition"
    out, saved = tmp_path / "adapted.json", tmp_path / "failed.json"
    run = robosched("adapt", str(data_dir / "adapt-helper-instance.json"), str(data_dir / "adapt-helper-plan.json"),
                    "--robot", "C", "--at", "4", "--threads", "1", "-o", str(out), "--save-instance", str(saved))
    assert run.returncode == 0, run.stderr
    result = json.loads(out.read_text())
    schedule, _ = load_schedule(out)
    from robosched.validate import objective_value

    assert schedule is not None and validate(load_problem(saved), schedule) == []
    assert result["objective"] == result["bound"] == objective_value(load_problem(saved), schedule) == 8.7
