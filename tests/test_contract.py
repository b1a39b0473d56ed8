"""The enforced result contract (robosched.contract) and the shared CP-SAT run layer.

Every test here failed on the code before the contract existed.
"""

from __future__ import annotations

import math
from dataclasses import replace

import pyomo.environ as pyo
import pytest

from robosched import solve as solving
from robosched.contract import enforce
from robosched.errors import InputError
from robosched.formulations.cpsat import coalition as cp_coalition
from robosched.formulations.cpsat import temporal as cp_temporal
from robosched.formulations.milp import coalition as milp_coalition
from robosched.formulations.milp import temporal as milp_temporal
from robosched.generators import generate
from robosched.problems import TemporalProblem, TemporalTask
from robosched.result import Result, Status, relative_gap
from robosched.solve import solve
from robosched.validate import objective_value, validate


@pytest.fixture(scope="module")
def coalition_6r18t():
    return generate("coalition", "6r-18t", 1, 0)[0]


# ------------------------------------------------------------------ coalition cpsat gap limit stop
def test_coalition_cpsat_gap_limit_stop_is_not_optimal(coalition_6r18t) -> None:
    r = solve(coalition_6r18t, "cpsat", time_limit=20, threads=1, relative_gap_limit=0.5)
    assert r.status is Status.FEASIBLE, r.message
    assert r.bound is not None and r.objective is not None and r.bound < r.objective
    assert r.bound <= 26.4 + 1e-9  # the proven optimum bounds every valid bound
    assert "gap limit" in r.message


def test_coalition_cpsat_optimum_is_proved_and_matches_the_validator(coalition_6r18t) -> None:
    r = solve(coalition_6r18t, "cpsat", time_limit=30, threads=1)
    assert r.status is Status.OPTIMAL and r.objective == pytest.approx(26.4) == r.bound
    assert r.objective == pytest.approx(objective_value(coalition_6r18t, r.schedule))


# ------------------------------------------------------------------ short user horizon gives unknown
@pytest.mark.parametrize("method", ["cpsat", "milp"])
def test_short_user_horizon_gives_unknown_not_infeasible(temporal_tiny, method) -> None:
    r = solve(temporal_tiny, method, time_limit=10, threads=1, horizon=20)
    assert r.status is Status.UNKNOWN, r.message
    assert "horizon 20" in r.message
    # "nothing ends by 20" proves the optimum (34) is above 20
    assert r.bound is not None and 21 <= r.bound <= 34


def test_safe_horizon_infeasibility_is_still_a_proof() -> None:
    # two tasks of 5 on one robot, both due by 6: infeasible whatever the horizon
    p = TemporalProblem(
        robots=("r",), tasks=(TemporalTask("a", {"r": 5}, deadline=6), TemporalTask("b", {"r": 5}, deadline=6))
    )
    for method in ("cpsat", "milp"):
        assert solve(p, method, time_limit=10, threads=1).status is Status.INFEASIBLE


# ------------------------------------------------------------------ infeasibility proofs, temporal and coalition
def test_cpsat_custom_objective_is_reported_as_custom(temporal_tiny) -> None:
    m = cp_temporal.build(temporal_tiny)
    m.model.minimize(10 * m.makespan + sum(m.end.values()))
    r = cp_temporal.solve_model(m, time_limit=20, threads=1)
    assert r.metrics["objective_source"] == "custom"
    assert r.status is Status.OPTIMAL, r.message
    assert r.objective == r.metrics["custom_objective_on_schedule"] == r.bound
    ms = max(a.end for a in r.schedule.assignments)
    assert r.objective == 10 * ms + sum(a.end for a in r.schedule.assignments)


def test_milp_custom_objective_is_reported_as_custom(temporal_tiny) -> None:
    m = milp_temporal.build(temporal_tiny)
    m.makespan_obj.deactivate()
    m.custom = pyo.Objective(expr=m.Cmax + 0.5)
    r = milp_temporal.solve_model(m, temporal_tiny, time_limit=30, threads=1)
    assert r.metrics["objective_source"] == "custom"
    assert r.status is Status.OPTIMAL and r.objective == pytest.approx(34.5) == pytest.approx(r.bound)


def test_coalition_milp_reports_the_objective_of_the_model_solved(coalition_6r18t) -> None:
    # build()'s own horizon bounds an optimum of problem.objective only: for a proof of the
    # user's objective the structural horizon is passed
    m = milp_coalition.build(coalition_6r18t, horizon_=coalition_6r18t.horizon())
    m.obj.expr = m.cmax + 100  # the user's objective, not problem.objective
    r = milp_coalition.solve_model(m, time_limit=30, threads=1)
    assert r.metrics["objective_source"] == "custom"
    assert r.objective == pytest.approx(r.metrics["custom_objective_on_schedule"])
    assert r.objective >= 100 and r.bound is not None and r.bound <= r.objective + 1e-6
    standard = milp_coalition.solve_model(milp_coalition.build(coalition_6r18t), time_limit=30, threads=1)
    assert "objective_source" not in standard.metrics


def test_coalition_cpsat_custom_objective(coalition_6r18t) -> None:
    cm = cp_coalition.build(coalition_6r18t)
    cm.model.minimize(cm.makespan)
    r = cp_coalition.solve_model(cm, time_limit=30, threads=1)
    assert r.metrics["objective_source"] == "custom" and r.status is Status.OPTIMAL
    # the scale divides the custom objective too; the value is re-evaluated on the solution
    assert r.objective == pytest.approx(r.metrics["custom_objective_on_schedule"])


# ------------------------------------------------------------------ heuristic bound above its schedule
def test_heuristic_bound_above_its_schedule_is_reported(temporal_tiny, monkeypatch) -> None:
    import robosched.heuristics.temporal_list as temporal_list  # edf's run, bound included

    monkeypatch.setattr(temporal_list, "lower_bound", lambda problem, stn=None: 1000.0)
    r = solve(temporal_tiny, "edf", time_limit=5)
    assert r.status is Status.UNKNOWN
    assert "bound 1000" in r.message and "above the objective" in r.message


# ------------------------------------------------------------------ the run layer
@pytest.mark.parametrize("kind", ["temporal", "coalition"])
def test_repeated_cpsat_parameter_is_set_not_a_traceback(kind, temporal_tiny, coalition_6r18t) -> None:
    p = temporal_tiny if kind == "temporal" else coalition_6r18t
    r = solve(p, "cpsat", time_limit=20, threads=2, subsolvers=["default_lp", "core"])
    assert r.status is Status.OPTIMAL
    with pytest.raises(InputError, match="subsolvers"):
        solve(p, "cpsat", time_limit=5, threads=2, subsolvers=[1, 2])


def test_cpsat_text_format_parameters(temporal_tiny) -> None:
    r = solve(temporal_tiny, "cpsat", time_limit=20, threads=1, parameters="linearization_level: 2 cp_model_probing_level: 1")
    assert r.status is Status.OPTIMAL and r.objective == 34
    with pytest.raises(InputError, match="text format"):
        solve(temporal_tiny, "cpsat", time_limit=5, threads=1, parameters="no_such_field: 3")


def test_cpsat_trace_is_anytime_and_monotone(temporal_tiny) -> None:
    r = solve(temporal_tiny, "cpsat", time_limit=20, threads=1)
    times = [p.time for p in r.trace]
    assert times == sorted(times)
    bounds = [p.bound for p in r.trace if p.bound is not None]
    assert bounds == sorted(bounds) and bounds[-1] == 34
    incumbents = [p.objective for p in r.trace if p.objective is not None]
    assert incumbents == sorted(incumbents, reverse=True) and incumbents[-1] == 34


def test_cpsat_reports_whether_the_warm_start_was_accepted(temporal_tiny) -> None:
    opt = solve(temporal_tiny, "cpsat", time_limit=20, threads=1)
    r = solve(temporal_tiny, "cpsat", time_limit=20, threads=1, warm_start=opt.schedule)
    assert r.metrics["warm_start"] == "accepted"


def test_cpsat_warm_start_fallback_says_where_the_schedule_came_from(temporal_tiny) -> None:
    start = solve(temporal_tiny, "edf", time_limit=5).schedule
    r = solve(temporal_tiny, "cpsat", time_limit=5, threads=1, warm_start=start, stop_after_presolve=True)
    assert r.status is Status.FEASIBLE and r.source == "warm_start"
    assert Result.from_dict(r.to_dict()).source == "warm_start"


def test_default_threads_are_explicit(temporal_tiny, monkeypatch) -> None:
    from robosched.threads import default_threads

    seen = {}
    real = cp_temporal.solve_model

    def spy(built, settings=None, **kwargs):
        seen["threads"] = kwargs.get("threads") if settings is None else settings.threads
        return real(built, settings, **kwargs)

    monkeypatch.setattr(cp_temporal, "solve_model", spy)
    solve(temporal_tiny, "cpsat", time_limit=10)
    assert seen["threads"] == default_threads() >= 1
    with pytest.raises(InputError, match="threads"):
        solve(temporal_tiny, "cpsat", time_limit=10, threads=0)


@pytest.mark.parametrize("bad", [0, -5, math.nan, math.inf])
def test_solve_refuses_a_bad_time_limit(temporal_tiny, bad) -> None:
    with pytest.raises(InputError, match="time_limit"):
        solve(temporal_tiny, "edf", time_limit=bad)


# ------------------------------------------------------------------ the central contract
def _register(monkeypatch, name: str, fn) -> None:
    import sys
    import types

    module = types.ModuleType(f"fake_{name}")
    module.solve = fn  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, module.__name__, module)
    monkeypatch.setitem(solving.METHODS, ("temporal", name), f"{module.__name__}:solve")


def _honest(problem, *_, **__):
    return solve(problem, "edf", time_limit=5)


def test_contract_covers_a_newly_registered_method(temporal_tiny, monkeypatch) -> None:
    def claims_optimal(problem, settings, **kw):
        r = _honest(problem)
        return replace(r, status=Status.OPTIMAL, bound=r.objective - 3)

    def wrong_objective(problem, settings, **kw):
        r = _honest(problem)
        return replace(r, objective=r.objective - 1)

    def bound_too_high(problem, settings, **kw):
        r = _honest(problem)
        return replace(r, bound=r.objective + 2)

    def overwrites_metrics(problem, settings, **kw):
        r = _honest(problem)
        return replace(r, metrics={**r.metrics, "makespan": -1})

    for fn in (claims_optimal, wrong_objective, bound_too_high, overwrites_metrics):
        _register(monkeypatch, fn.__name__, fn)
    truth = _honest(temporal_tiny)

    r = solve(temporal_tiny, "claims_optimal", time_limit=5)
    assert r.status is Status.FEASIBLE and "not proved optimal" in r.message

    r = solve(temporal_tiny, "wrong_objective", time_limit=5)
    assert r.status is Status.UNKNOWN
    assert f"objective {truth.objective - 1:g}" in r.message and f"is {truth.objective:g}" in r.message

    r = solve(temporal_tiny, "bound_too_high", time_limit=5)
    assert r.status is Status.UNKNOWN and "above the objective" in r.message
    assert r.gap is not None and r.gap < 0  # shown, never hidden as a zero gap

    r = solve(temporal_tiny, "overwrites_metrics", time_limit=5)
    assert r.metrics["makespan"] == truth.objective


def test_contract_passes_an_honest_result_unchanged(temporal_tiny) -> None:
    r = solve(temporal_tiny, "cpsat", time_limit=20, threads=1)
    assert enforce(temporal_tiny, r) == r


def test_relative_gap_is_not_clipped() -> None:
    assert relative_gap(10.0, 12.0) == pytest.approx(-0.2)
    assert relative_gap(10.0, 8.0) == pytest.approx(0.2)


def test_report_does_not_count_a_returned_warm_start_as_solved() -> None:
    from robosched.report.table import frame

    rows = [
        {"instance": "a", "kind": "temporal", "group": "g", "method": "cpsat", "status": "feasible",
         "objective": 5, "source": "warm_start"},
        {"instance": "a", "kind": "temporal", "group": "g", "method": "edf", "status": "feasible",
         "objective": 6, "source": "solver"},
    ]
    df = frame(rows)
    solved = dict(zip(df["method"], df["solved"]))
    assert solved == {"cpsat": False, "edf": True}


def test_every_registered_method_goes_through_the_contract(monkeypatch, temporal_tiny) -> None:
    calls = []
    import robosched.contract as contract

    real = contract.enforce

    def spy(problem, result):
        calls.append(result.method)
        return real(problem, result)

    monkeypatch.setattr(contract, "enforce", spy)
    for method in ("edf", "priority", "tercio"):
        r = solve(temporal_tiny, method, time_limit=60)
        assert r.schedule is not None and validate(temporal_tiny, r.schedule) == []
    assert calls[-3:] == ["edf", "priority", "tercio"]
