"""The one Pyomo -> solver helper every MILP uses: honest status, bound, trace, errors."""

from __future__ import annotations

import pyomo.environ as pyo
import pytest

from robosched.errors import InputError
from robosched.formulations.milp.common import _classify, solve_pyomo
from robosched.result import Status


def _tiny(rhs: int = 7) -> pyo.ConcreteModel:
    """min 1.25x + y  s.t. 2x + 4y >= rhs over small integers (rhs 7: optimum 2 at y = 2, LP bound 1.75)."""
    m = pyo.ConcreteModel()
    m.x = pyo.Var(within=pyo.NonNegativeIntegers, bounds=(0, 10))
    m.y = pyo.Var(within=pyo.NonNegativeIntegers, bounds=(0, 10))
    m.c = pyo.Constraint(expr=2 * m.x + 4 * m.y >= rhs)
    m.obj = pyo.Objective(expr=m.x + m.y + 0.25 * m.x, sense=pyo.minimize)
    return m


def test_optimal_is_a_proof_and_values_are_loaded() -> None:
    m = _tiny()
    out = solve_pyomo(m, time_limit=5, threads=1, abs_gap=1e-6, trace_bounds=True)
    assert out.status is Status.OPTIMAL and out.has_solution
    assert out.objective == pytest.approx(2.0) and out.bound == pytest.approx(2.0)
    assert pyo.value(m.obj) == pytest.approx(2.0) and out.solver_status.startswith("highs:")
    assert {p.stage for p in out.points} <= {"solution", "bound"}
    # ``trace`` keeps its old meaning: the improving solutions only, as (time, objective, bound)
    assert out.trace == tuple((p.time, p.objective, p.bound) for p in out.points if p.stage == "solution")


def test_infeasible_drops_the_bound() -> None:
    m = _tiny()
    m.cap = pyo.Constraint(expr=m.x + m.y <= 0)
    out = solve_pyomo(m, time_limit=5, threads=1)
    assert out.status is Status.INFEASIBLE and out.bound is None and not out.has_solution


def test_mip_start_is_used_and_kept_when_optimal() -> None:
    m = _tiny()
    m.x.set_value(0)
    m.y.set_value(2)
    out = solve_pyomo(m, time_limit=5, threads=1, warm_start=True, abs_gap=1e-6)
    assert out.status is Status.OPTIMAL and pyo.value(m.x) == pytest.approx(0) and out.objective == pytest.approx(2)


def test_solver_optimal_outside_the_declared_gap_is_only_feasible() -> None:
    """A loosened gap option lets a solver say "optimal" with a gap: not a proof."""
    status, bound, message = _classify(
        optimal=True, infeasible=False, has=True, incumbent=12.0, bound=10.5, abs_gap=0.999
    )
    assert status is Status.FEASIBLE and bound == 10.5 and "gap" in message
    status, bound, _ = _classify(optimal=True, infeasible=False, has=True, incumbent=12.0, bound=11.2, abs_gap=0.999)
    assert status is Status.OPTIMAL and bound == 11.2  # integral objective: 11.2 proves 12
    status, _, message = _classify(optimal=True, infeasible=False, has=True, incumbent=12.0, bound=None, abs_gap=None)
    assert status is Status.FEASIBLE and "gap" in message  # no bound reported: nothing proved
    status, bound, _ = _classify(optimal=False, infeasible=False, has=False, incumbent=None, bound=3.0, abs_gap=None)
    assert status is Status.UNKNOWN and bound == 3.0  # the bound survives without an incumbent


def test_divisor_snaps_trace_noise_onto_the_lattice() -> None:
    from robosched.formulations.milp.common import _snap

    assert _snap(12.350000001, 20) == 12.35 and _snap(12.36, 20) == 12.36 and _snap(float("inf"), 1) is None


def test_unavailable_solver_is_an_input_error_naming_solver() -> None:
    with pytest.raises(InputError) as info:
        solve_pyomo(_tiny(), solver="no-such-solver", time_limit=1)
    assert info.value.field == "solver"


def test_highspy_unavailable_after_a_stop_request_is_the_stop_not_a_missing_solver(monkeypatch) -> None:
    """A Ctrl-C inside highspy's import comes out of it as an ImportError, and Pyomo then
    reports HiGHS as not installed: with a stop requested that is the stop (exit 130 at the
    command line), without one the one-line input error."""
    from pyomo.contrib.appsi.solvers import Highs

    from robosched import progress

    monkeypatch.setattr(Highs, "available", lambda self: Highs.Availability.NotFound)
    with pytest.raises(InputError) as info:
        solve_pyomo(_tiny(), time_limit=1)
    assert info.value.field == "solver"
    progress.request_stop()
    try:
        with pytest.raises(KeyboardInterrupt):
            solve_pyomo(_tiny(), time_limit=1)
    finally:
        progress.reset_stop()
