"""The custom-formulation path (``build`` + your rows + ``solve_model``) claims nothing it
has not proved, and reports in your units.

Why: ``build()``'s internal horizon is provably safe for the instance alone; a row the
user adds can need later times, and a proof of infeasibility within that horizon is then
no proof for the instance plus the row.
"""

from __future__ import annotations

from pathlib import Path

import pyomo.environ as pyo
import pytest

from robosched.formulations.cpsat import coalition as cp_coalition
from robosched.formulations.cpsat import temporal as cp_temporal
from robosched.formulations.cpsat import transport as cp_transport
from robosched.formulations.milp import coalition as milp_coalition
from robosched.formulations.milp import temporal as milp_temporal
from robosched.io import load_problem
from robosched.problems import TemporalProblem, TemporalTask
from robosched.result import Status
from robosched.validate import validate

ROOT = Path(__file__).resolve().parents[2]


# ------------------------------------------------------------------ the internal horizon
def test_cpsat_row_past_the_internal_horizon_grows_it(temporal_tiny) -> None:
    m = cp_temporal.build(temporal_tiny)
    assert m.horizon < 200
    m.model.add(m.start["3"] >= 200)
    r = cp_temporal.solve_model(m, time_limit=20, threads=1)
    assert r.status is not Status.INFEASIBLE, r.message
    assert r.status is Status.OPTIMAL and r.objective == 208, r.message
    assert validate(temporal_tiny, r.schedule) == []
    assert "horizon grew" in r.message and r.metrics["horizon"] > 200


def test_cpsat_row_with_a_given_horizon_is_unknown_not_infeasible(temporal_tiny) -> None:
    m = cp_temporal.build(temporal_tiny, horizon=150)
    m.model.add(m.start["3"] >= 200)
    r = cp_temporal.solve_model(m, time_limit=10, threads=1)
    assert r.status is Status.UNKNOWN, r.message
    assert "horizon 150" in r.message and "horizon=" in r.message
    assert r.bound == 151  # what the proof within the horizon does show


def test_cpsat_unchanged_model_still_proves_infeasibility() -> None:
    p = TemporalProblem(
        robots=("r",), tasks=(TemporalTask("a", {"r": 5}, deadline=6), TemporalTask("b", {"r": 5}, deadline=6))
    )
    m = cp_temporal.build(p)
    m.model.minimize(sum(m.end.values()))  # an objective changes no schedule's feasibility
    assert cp_temporal.solve_model(m, time_limit=10, threads=1).status is Status.INFEASIBLE


def test_milp_row_past_the_internal_horizon_is_unknown_not_infeasible(temporal_tiny) -> None:
    mm = milp_temporal.build(temporal_tiny)
    mm.c = pyo.Constraint(expr=mm.s["3"] >= 200)
    r = milp_temporal.solve_model(mm, temporal_tiny, time_limit=10, threads=1)
    assert r.status is Status.UNKNOWN, r.message
    assert f"internal horizon {mm.horizon}" in r.message and "horizon=" in r.message
    # with the horizon passed, the same row is solved
    mm = milp_temporal.build(temporal_tiny, horizon=400)
    mm.c = pyo.Constraint(expr=mm.s["3"] >= 200)
    r = milp_temporal.solve_model(mm, temporal_tiny, time_limit=20, threads=1)
    assert r.status is Status.OPTIMAL and r.objective == 208, r.message


def test_milp_unchanged_model_still_proves_infeasibility() -> None:
    p = TemporalProblem(
        robots=("r",), tasks=(TemporalTask("a", {"r": 5}, deadline=6), TemporalTask("b", {"r": 5}, deadline=6))
    )
    mm = milp_temporal.build(p)
    assert milp_temporal.solve_model(mm, p, time_limit=10, threads=1).status is Status.INFEASIBLE


def test_coalition_rows_past_the_internal_horizon_are_unknown(coalition_tiny) -> None:
    cm = cp_coalition.build(coalition_tiny)
    task = coalition_tiny.tasks[0].id
    cm.model.add(cm.start[task] >= cm.horizon + 5)
    r = cp_coalition.solve_model(cm, time_limit=10, threads=1)
    assert r.status is Status.UNKNOWN and "internal horizon" in r.message, r.message
    m = milp_coalition.build(coalition_tiny)
    m.late = pyo.Constraint(expr=m.s[task] >= m.horizon + 5)
    r = milp_coalition.solve_model(m, time_limit=10, threads=1)
    assert r.status is Status.UNKNOWN and "internal horizon" in r.message, r.message


def test_transport_row_past_the_internal_horizon_is_unknown(ft06) -> None:
    cm = cp_transport.build(ft06)
    cm.model.add(cm.start[(0, 0)] >= cm.horizon + 5)
    r = cp_transport.solve_model(cm, time_limit=10, threads=1)
    assert r.status is Status.UNKNOWN and "internal horizon" in r.message, r.message


# ------------------------------------------------------------------ units and sense
def test_coalition_cpsat_custom_objective_is_in_the_users_units(coalition_tiny) -> None:
    assert cp_coalition.build(coalition_tiny).scale.divisor == 10  # the weighted objective's scale
    cm = cp_coalition.build(coalition_tiny)
    cm.model.minimize(sum(cm.end.values()))
    r = cp_coalition.solve_model(cm, time_limit=10, threads=1)
    assert r.status is Status.OPTIMAL, r.message
    ends = sum(a.end for a in r.schedule.assignments)
    assert r.objective == r.metrics["custom_objective_on_schedule"] == ends == r.bound


def test_coalition_custom_maximisation_is_no_contract_violation(coalition_tiny) -> None:
    cm = cp_coalition.build(coalition_tiny)
    cm.model.maximize(cm.resource_cost)
    r = cp_coalition.solve_model(cm, time_limit=10, threads=1)
    assert r.status is Status.OPTIMAL and "contract violation" not in r.message, r.message
    assert r.metrics["objective_sense"] == "maximize" and r.gap == 0
    assert r.objective == r.metrics["resource_cost"] == r.bound  # the validator's value, unscaled
    # the MILP agrees once its horizon is the structural one (its own bounds an optimum of
    # problem.objective only, so it claims no bound for another objective)
    m = milp_coalition.build(coalition_tiny, horizon_=coalition_tiny.horizon())
    m.obj.deactivate()
    m.mine = pyo.Objective(expr=m.resource_cost, sense=pyo.maximize)
    r2 = milp_coalition.solve_model(m, time_limit=10, threads=1)
    assert r2.status is Status.OPTIMAL and r2.objective == pytest.approx(r.objective), r2.message


def test_coalition_milp_claims_no_bound_for_another_objective_within_its_greedy_horizon() -> None:
    q = load_problem(ROOT / "instances/coalition/6r-18t-0000.json")
    m = milp_coalition.build(q)
    assert m.horizon < q.horizon()
    m.obj.deactivate()
    m.mine = pyo.Objective(expr=m.resource_cost, sense=pyo.maximize)
    r = milp_coalition.solve_model(m, time_limit=10, threads=1)
    # 244 is the optimum (CP-SAT, and the MILP with horizon_=q.horizon()); within the greedy
    # horizon the MILP finds less and must not call it optimal
    assert r.status is not Status.OPTIMAL and r.bound is None, (r.status, r.objective, r.message)
    assert f"horizon_={q.horizon()}" in r.message


def test_temporal_custom_maximisation_keeps_its_bound_above(temporal_tiny) -> None:
    m = cp_temporal.build(temporal_tiny)
    m.model.maximize(sum(m.start.values()))
    r = cp_temporal.solve_model(m, time_limit=0.3, threads=1)
    assert r.status in (Status.FEASIBLE, Status.OPTIMAL), r.message
    assert "contract violation" not in r.message and r.metrics["objective_sense"] == "maximize"
    assert r.bound >= r.objective and r.gap >= 0
    assert r.objective == sum(a.start for a in r.schedule.assignments)
    mm = milp_temporal.build(temporal_tiny)
    mm.makespan_obj.deactivate()
    mm.mine = pyo.Objective(expr=sum(mm.s[t] for t in mm.TASKS), sense=pyo.maximize)
    r = milp_temporal.solve_model(mm, temporal_tiny, time_limit=1, threads=1)
    assert r.status in (Status.FEASIBLE, Status.OPTIMAL), r.message
    assert "contract violation" not in r.message and r.bound >= r.objective - 1e-6 and r.gap >= -1e-9


# ------------------------------------------------------------------ the API as strict as the CLI
@pytest.mark.parametrize("bad", [0, -1, float("nan")])
def test_solve_model_refuses_a_bad_time_limit(temporal_tiny, coalition_tiny, ft06, bad) -> None:
    from robosched.errors import InputError

    calls = [
        lambda: cp_temporal.solve_model(cp_temporal.build(temporal_tiny), time_limit=bad),
        lambda: cp_coalition.solve_model(cp_coalition.build(coalition_tiny), time_limit=bad),
        lambda: cp_transport.solve_model(cp_transport.build(ft06), time_limit=bad),
        lambda: milp_temporal.solve_model(milp_temporal.build(temporal_tiny), temporal_tiny, time_limit=bad),
        lambda: milp_coalition.solve_model(milp_coalition.build(coalition_tiny), time_limit=bad),
    ]
    for call in calls:
        with pytest.raises(InputError, match="time_limit"):
            call()


def test_a_warm_start_of_the_wrong_type_is_an_input_error(temporal_tiny) -> None:
    from robosched.errors import InputError
    from robosched.solve import solve

    with pytest.raises(InputError, match="warm_start"):
        solve(temporal_tiny, "cpsat", time_limit=2, warm_start=temporal_tiny)
    with pytest.raises(InputError, match="warm_start"):
        cp_temporal.solve_model(cp_temporal.build(temporal_tiny), time_limit=2, warm_start=temporal_tiny)


def test_milp_model_of_another_instance_is_an_input_error(temporal_tiny) -> None:
    from robosched.errors import InputError

    other = load_problem(ROOT / "instances/temporal/small-r2-0000.json")
    with pytest.raises(InputError, match="another instance"):
        milp_temporal.solve_model(milp_temporal.build(temporal_tiny), other, time_limit=2)


def test_solve_model_reports_what_became_of_the_warm_start(temporal_tiny, ft06) -> None:
    from robosched.solve import solve

    start = solve(temporal_tiny, "edf", time_limit=2).schedule
    r = cp_temporal.solve_model(cp_temporal.build(temporal_tiny), time_limit=5, threads=1, warm_start=start)
    assert r.metrics["warm_start"] in ("accepted", "guided", "not used")
    plan = solve(ft06, "fifo", time_limit=2).schedule
    r = solve(ft06, "cpsat", time_limit=5, threads=1, warm_start=plan)
    assert r.metrics["warm_start"] in ("accepted", "guided", "not used")
    assert "warm_start" not in solve(ft06, "cpsat", time_limit=5, threads=1).metrics
