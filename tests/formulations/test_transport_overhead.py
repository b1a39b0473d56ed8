"""Overhead of the transport CP-SAT method on instances without robots.

The robot-free relaxation must not run where it is the model itself, and the robot bound
must not import scipy.optimize for an instance without robots. Checked through the
result's metrics and by making the skipped work fail, never by wall-clock time."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

from robosched.analysis.transport import restriction
from robosched.formulations.cpsat import transport as cp
from robosched.formulations.cpsat.transport import method as cp_method
from robosched.formulations.cpsat.transport.bounds import relaxation_helps
from robosched.formulations.milp import transport as milp
from robosched.problems.transport import Job, Operation, Station, TransportProblem, TransportRobot
from robosched.result import Status
from robosched.settings import SolveSettings
from robosched.solve import solve
from robosched.validate import validate


def job_shop() -> TransportProblem:
    """A 3x3 classic job shop (no robots, no flexible choice): the model is exact."""
    st = tuple(Station(f"M{i}") for i in range(3))
    routes = [((0, 3), (1, 2), (2, 2)), ((1, 2), (0, 4), (2, 1)), ((2, 3), (1, 3), (0, 1))]
    jobs = tuple(Job(f"J{j}", tuple(Operation((f"M{m}",), p) for m, p in r)) for j, r in enumerate(routes))
    return TransportProblem(stations=st, jobs=jobs, name="js3")


def with_robot() -> TransportProblem:
    st = (Station("IN", "tray"), Station("M1"), Station("M2"))
    one = tuple(tuple(0 if a == b else 1 for b in range(3)) for a in range(3))
    return TransportProblem(
        stations=st,
        jobs=(Job("a", (Operation(("M1",), 2), Operation(("M2",), 3)), "IN"),),
        robots=(TransportRobot("r", "IN"),),
        loaded=one,
        empty=one,
    )


def flexible_without_robots() -> TransportProblem:
    """Consecutive operations *may* share a machine: without robots the model handles that
    exactly (no carry, no set-up question), so it is no restriction and its own bound is
    valid: the relaxation has nothing to add here either."""
    st = (Station("M1", setup=1), Station("M2"))
    jobs = (
        Job("a", (Operation(("M1", "M2"), 2), Operation(("M1", "M2"), 3))),
        Job("b", (Operation(("M1",), 2), Operation(("M2",), 2))),
    )
    return TransportProblem(stations=st, jobs=jobs)


def test_relaxation_skipped_without_robots(monkeypatch: pytest.MonkeyPatch) -> None:
    def boom(*args: object, **kwargs: object) -> int:
        raise AssertionError("the relaxation ran on a robot-free exact instance")

    monkeypatch.setattr(cp_method, "instance_lower_bound", boom)
    p = job_shop()
    assert not relaxation_helps(p)
    res = solve(p, "cpsat", time_limit=5, threads=1)
    assert res.status is Status.OPTIMAL and validate(p, res.schedule) == []
    assert res.metrics["relaxation"].startswith("skipped")
    assert "relaxation_bound" not in res.metrics


def test_relaxation_runs_with_robots() -> None:
    p = with_robot()
    assert relaxation_helps(p)
    res = solve(p, "cpsat", time_limit=5, threads=1)
    assert res.metrics["relaxation"] == "ran"
    assert res.metrics["relaxation_bound"] <= res.objective
    assert res.status is Status.OPTIMAL


def test_flexible_robot_free_instance_is_exact_and_skips_relaxation() -> None:
    p = flexible_without_robots()
    assert restriction(p) == "" and not relaxation_helps(p)
    res = solve(p, "cpsat", time_limit=5, threads=1)
    assert res.metrics["relaxation"].startswith("skipped")
    assert res.status is Status.OPTIMAL and res.bound == res.objective
    assert validate(p, res.schedule) == []
    assert res.objective == milp.solve(p, SolveSettings(time_limit=10, threads=1)).objective  # an independent model agrees


def test_relaxation_off_is_reported() -> None:
    res = solve(with_robot(), "cpsat", time_limit=5, threads=1, relaxation=False)
    assert res.metrics["relaxation"] == "off"
    assert "relaxation_bound" not in res.metrics


def test_robot_free_solve_never_imports_scipy_optimize() -> None:
    """In a fresh interpreter: a cpsat solve of a robot-free instance leaves
    scipy.optimize unimported (it is the robot bound's, ~0.5 s on a first call)."""
    code = (
        "import sys\n"
        "from tests.formulations.test_transport_overhead import job_shop\n"
        "from robosched.formulations.cpsat.transport.bounds import robot_bound\n"
        "from robosched.solve import solve\n"
        "assert robot_bound(job_shop()) == 0\n"
        "assert solve(job_shop(), 'cpsat', time_limit=5, threads=1).objective is not None\n"
        "print('scipy.optimize' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=_root())
    assert out.stdout.strip() == "False", out.stderr


def _root() -> str:
    from pathlib import Path

    return str(Path(__file__).resolve().parents[2])


def _log(cm: cp.TransportCpModel, **options: object) -> list[str]:
    lines: list[str] = []
    cp.solve_model(cm, time_limit=5, threads=1, log_callback=lines.append, **options)
    return lines


def test_robot_free_makespan_is_rewritten_as_precedences() -> None:
    """No bound on the makespan without robots, so CP-SAT's presolve turns
    ``makespan == max(ends)`` into precedences (its bound is far stronger so: abz5)."""
    lines = _log(cp.build(job_shop()))
    assert any("lin_max: rewrite with precedences" in ln for ln in lines)


def test_default_parameters_apply_and_yield_to_options() -> None:
    dyn = {"use_dynamic_precedence_in_disjunctive": True}
    big = job_shop_10x10()
    assert cp.default_parameters(big) == dyn
    assert cp.default_parameters(job_shop()) == {}  # small: proven in milliseconds either way
    no_lp = {"linearization_level": 0}  # with robots: the circuits' LP costs more than it bounds
    assert cp.default_parameters(with_robot()) == {**no_lp, **dyn}
    assert cp.default_parameters(dataclasses.replace(with_robot(), blocking=True)) == no_lp
    assert cp.default_parameters(dataclasses.replace(big, blocking=True)) == {}
    params = [ln for ln in _log(cp.build(big)) if ln.startswith("Parameters:")]
    assert params and "use_dynamic_precedence_in_disjunctive: true" in params[0]
    params = [ln for ln in _log(cp.build(big), use_dynamic_precedence_in_disjunctive=False) if ln.startswith("Parameters:")]
    assert params and "use_dynamic_precedence_in_disjunctive: true" not in params[0]
    params = [ln for ln in _log(cp.build(with_robot())) if ln.startswith("Parameters:")]
    assert params and "linearization_level: 0" in params[0]
    params = [ln for ln in _log(cp.build(with_robot()), linearization_level=1) if ln.startswith("Parameters:")]
    assert params and "linearization_level: 0" not in params[0]


def test_two_workers_with_robots_both_run_the_full_search() -> None:
    """With robots and 2 workers, both search the whole problem (no LNS thread): measured
    in default_parameters' docstring; other counts keep CP-SAT's portfolio."""
    two = cp.default_parameters(with_robot(), 2)
    assert two["num_full_subsolvers"] == 2 and two["ignore_subsolvers"] == ["fixed"]
    assert "num_full_subsolvers" not in cp.default_parameters(with_robot(), 4)
    assert "num_full_subsolvers" not in cp.default_parameters(job_shop_10x10(), 2)
    lines: list[str] = []
    cp.solve_model(cp.build(with_robot()), time_limit=5, threads=2, log_callback=lines.append)
    assert any("2 full problem subsolvers" in ln for ln in lines)


def job_shop_10x10() -> TransportProblem:
    import random

    rng = random.Random(3)
    st = tuple(Station(f"M{i}") for i in range(10))
    jobs = tuple(
        Job(f"J{j}", tuple(Operation((f"M{m}",), rng.randint(1, 20)) for m in rng.sample(range(10), 10)))
        for j in range(10)
    )
    return TransportProblem(stations=st, jobs=jobs, name="js10")


def test_serial_plan_hinted_only_where_cpsat_needs_it(monkeypatch: pytest.MonkeyPatch) -> None:
    """A classic job shop gets no default hint (the serial plan misleads CP-SAT there);
    with robots, or blocking, the serial plan is hinted."""
    hinted: list[str] = []
    real = cp.add_hint

    def spy(cm: cp.TransportCpModel, schedule: object) -> str:
        hinted.append(cm.problem.name)
        return real(cm, schedule)

    monkeypatch.setattr(cp_method, "add_hint", spy)
    p = job_shop()
    assert not cp.needs_serial_hint(p)
    assert solve(p, "cpsat", time_limit=5, threads=1).status is Status.OPTIMAL
    assert hinted == []
    blocking = dataclasses.replace(p, blocking=True, name="js3-blocking")
    assert solve(blocking, "cpsat", time_limit=5, threads=1).status is Status.OPTIMAL
    assert solve(with_robot(), "cpsat", time_limit=5, threads=1).status is Status.OPTIMAL
    assert hinted == ["js3-blocking", "transport"]


def test_robot_free_without_solution_falls_back_to_the_serial_plan() -> None:
    """Unhinted, the serial plan is still the fallback when CP-SAT finds nothing (here:
    10 ms for a 30 x 15 job shop, less than CP-SAT's presolve takes)."""
    import random

    from robosched.analysis.transport import serial_schedule

    rng = random.Random(5)
    st = tuple(Station(f"M{i}") for i in range(15))
    jobs = tuple(
        Job(f"J{j}", tuple(Operation((f"M{m}",), rng.randint(1, 99)) for m in rng.sample(range(15), 15)))
        for j in range(30)
    )
    p = TransportProblem(stations=st, jobs=jobs, name="big")
    res = cp.solve(p, SolveSettings(time_limit=0.01, threads=1))
    assert res.source == "fallback" and "serial plan" in res.message
    assert res.schedule == serial_schedule(p) and validate(p, res.schedule) == []
