"""What a result's message says is true: a stop is named by its real
cause, and a rejection gives CP-SAT's reason."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

from robosched.formulations.cpsat.run import stop_reason
from robosched.formulations.milp import common as milp_common
from robosched.generators import generate
from robosched.io import load_problem
from robosched.result import Status
from robosched.solve import solve

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def medium():
    return generate("temporal", "medium", 1, 0)[0]


def test_cpsat_first_solution_stop_is_not_called_a_time_limit(medium) -> None:
    r = solve(medium, "cpsat", time_limit=20, threads=1, stop_after_first_solution=True, cp_model_probing_level=0)
    assert r.status is Status.FEASIBLE
    assert "first solution" in r.message and "time limit" not in r.message, r.message


def _solver(wall: float, det: float, **params: object) -> SimpleNamespace:
    defaults = {"stop_after_first_solution": False, "max_deterministic_time": float("inf")}
    return SimpleNamespace(wall_time=wall, deterministic_time=det, parameters=SimpleNamespace(**{**defaults, **params}))


def test_cpsat_stop_reasons() -> None:
    assert stop_reason(_solver(0.3, 0.2, max_deterministic_time=0.2), 5.0, False, True).startswith(
        "deterministic time limit (0.2)"
    )
    assert stop_reason(_solver(5.0, 3.0), 5.0, False, True) == "time limit (5 s) reached"
    assert "first solution" in stop_reason(_solver(0.3, 0.1, stop_after_first_solution=True), 5.0, False, True)
    assert stop_reason(_solver(0.3, 0.1), 5.0, True, True) == "interrupted"


def test_cpsat_rejection_gives_the_reason(medium) -> None:
    r = solve(medium, "cpsat", time_limit=5, threads=1, num_workers=-5)
    assert r.status is Status.UNKNOWN and r.solver_status == "MODEL_INVALID"
    assert "num_workers" in r.message and not r.message.rstrip().endswith(":"), r.message


def test_transport_rejection_is_not_called_a_time_limit() -> None:
    p = load_problem(ROOT / "instances/transport/ft06.json")
    r = solve(p, "cpsat", time_limit=5, threads=1, num_workers=-5)
    assert r.solver_status == "MODEL_INVALID" and r.source == "fallback"
    assert "rejected the model" in r.message and "time limit" not in r.message, r.message


def test_gnn_out_of_time_is_not_a_dead_end() -> None:
    p = generate("temporal", "large", 1, 0)[0]
    r = solve(p, "gnn", time_limit=0.001, threads=1)
    assert r.status is Status.UNKNOWN and r.solver_status == "TIME_LIMIT"
    assert "time limit" in r.message and "keeps the STN consistent" not in r.message, r.message


def test_milp_optimal_short_of_the_proof_is_not_called_a_gap_limit() -> None:
    status, _, message = milp_common._classify(
        optimal=True, infeasible=False, has=True, incumbent=10.0, bound=8.0, abs_gap=0.999
    )
    assert status is Status.FEASIBLE and "gap limit" not in message and "tolerances" in message
    status, _, message = milp_common._classify(
        optimal=True, infeasible=False, has=True, incumbent=10.0, bound=8.0, abs_gap=0.999, loosened=True
    )
    assert status is Status.FEASIBLE and "gap limit" in message
