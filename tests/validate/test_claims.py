"""``robosched validate`` checks a result file's claims: objective,
bound, status and metrics are recomputed or checked against the schedule, and each false
claim is one line, exit 1. A plain schedule file validates as before."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest

from robosched.io import load_problem
from robosched.result import Result, Status
from robosched.solve import solve
from robosched.validate.claims import false_claims, unverifiable
from tests.helpers.cli import run_cli

REPO = Path(__file__).resolve().parents[2]
S374 = REPO / "instances" / "temporal" / "schedulenet-00374.json"
COALITION = REPO / "instances" / "coalition" / "6r-18t-0000.json"


@pytest.fixture(scope="module")
def edf() -> dict[str, Any]:
    """A fresh, true edf result for schedulenet-00374 as a file holds it."""
    return solve(load_problem(S374), "edf", time_limit=5).to_dict()


def edited(tmp_path: Path, data: dict[str, Any], **changes: Any) -> Path:
    path = tmp_path / "r.json"
    path.write_text(json.dumps({**data, **changes}))
    return path


def test_a_true_result_and_a_plain_schedule_validate(
    edf: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run_cli(["validate", str(S374), str(edited(tmp_path, edf))], capsys)
    assert code == 0 and out.startswith("feasible: makespan=")
    plain = tmp_path / "s.json"
    plain.write_text(json.dumps(edf["schedule"]))
    code, out, _ = run_cli(["validate", str(S374), str(plain)], capsys)
    assert code == 0 and out.startswith("feasible: makespan=")


def test_an_edited_objective_bound_and_status_are_each_a_false_claim(
    edf: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    true = edf["objective"]
    lie = edited(tmp_path, edf, objective=1, bound=999, status="optimal")
    code, out, err = run_cli(["validate", str(S374), str(lie)], capsys)
    assert code == 1
    lines = out.strip().splitlines()
    assert len(lines) == 3 and all(line.startswith("false claim: ") for line in lines)
    assert f"objective: the file says 1, but the validator's objective of the schedule is {true:g}" in lines[0]
    assert "bound: 999 is past the schedule's objective" in lines[1]
    assert "status: optimal" in lines[2]
    assert "3 false claim(s)" in err


def test_optimal_needs_objective_equal_to_bound(edf: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    low = edited(tmp_path, edf, status="optimal", bound=edf["objective"] - 5)
    code, out, _ = run_cli(["validate", str(S374), str(low)], capsys)
    assert code == 1 and out.count("\n") == 1 and "status: optimal, but the schedule's objective" in out
    proved = edited(tmp_path, edf, status="optimal", bound=edf["objective"])
    assert run_cli(["validate", str(S374), str(proved)], capsys)[0] == 0


def test_infeasible_holds_no_schedule_and_metrics_are_recomputed(
    edf: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run_cli(["validate", str(S374), str(edited(tmp_path, edf, status="infeasible"))], capsys)
    assert code == 1 and "status: infeasible, but the file holds a schedule" in out
    metrics = {**edf["metrics"], "makespan": 3}
    code, out, _ = run_cli(["validate", str(S374), str(edited(tmp_path, edf, metrics=metrics))], capsys)
    assert code == 1 and "metrics.makespan: the file says 3" in out


def test_feasible_without_a_schedule_and_a_non_number_objective(
    edf: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, _ = run_cli(["validate", str(S374), str(edited(tmp_path, edf, schedule=None))], capsys)
    assert code == 1 and "no schedule in" in out and "status: feasible, but the file holds no schedule" in out
    code, out, err = run_cli(["validate", str(S374), str(edited(tmp_path, edf, objective="47"))], capsys)
    assert code == 2 and out == "" and err.count("\n") == 1 and "objective: must be a number or null" in err


def test_coalition_claims_use_the_kinds_objective() -> None:
    p = load_problem(COALITION)
    r = solve(p, "grp", time_limit=5)
    assert false_claims(p, r) == []
    wrong = replace(r, objective=float(r.metrics["makespan"]))  # the weighted objective is not the makespan
    assert [c.split(":")[0] for c in false_claims(p, wrong)] == ["objective"]


def test_a_custom_objective_is_checked_against_its_own_evaluation(edf: dict[str, Any]) -> None:
    p = load_problem(S374)
    r = Result.from_dict(edf)
    custom = replace(r, objective=7.0, bound=7.0, status=Status.OPTIMAL,
                     metrics={**r.metrics, "objective_source": "custom", "custom_objective_on_schedule": 7.0})
    assert false_claims(p, custom) == [] and unverifiable(custom)
    assert false_claims(p, replace(custom, objective=6.0))[0].startswith("objective: the file says 6")
