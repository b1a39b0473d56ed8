"""The robots' workload constraint of the CP-SAT transport model (Bilge-Ulusoy;
opt-in ``robot_workload=True``): valid, i.e. it never cuts off a feasible schedule, so
optima are unchanged; the default model is unchanged."""

from __future__ import annotations

import dataclasses

import pytest
from ortools.sat.python import cp_model

from robosched.analysis.transport import serial_schedule
from robosched.formulations.cpsat import transport as cp
from robosched.generators import generate
from robosched.problems.transport import TransportProblem
from robosched.settings import SolveSettings
from robosched.validate import makespan


def _variants() -> list[TransportProblem]:
    base = generate("transport", "tiny", 5, seed=0)
    out = list(base)
    out += [dataclasses.replace(p, return_to_end=True) for p in base[:3] if p.has_transport]
    out += [dataclasses.replace(p, blocking=True) for p in base[:2] if p.has_transport]
    return out


PROBLEMS = _variants()


def _optimum(cm: cp.TransportCpModel) -> tuple[str, float]:
    s = cp_model.CpSolver()
    s.parameters.max_time_in_seconds = 30
    s.parameters.num_workers = 1
    st = s.solve(cm.model)
    return s.status_name(st), s.objective_value


def test_workload_constraint_is_opt_in() -> None:
    assert "robot_workload" not in dict(cp.FAMILIES)
    p = next(q for q in PROBLEMS if q.has_transport)
    n_default = len(cp.build(p).model.proto.constraints)
    n_with = len(cp.build(p, robot_workload=True).model.proto.constraints)
    assert n_with == n_default + len(p.robots)  # one row per robot


def test_workload_skips_robot_free_instances() -> None:
    p = next((q for q in PROBLEMS if not q.has_transport), None)
    if p is None:
        p = dataclasses.replace(PROBLEMS[0], robots=())
    assert len(cp.build(p, robot_workload=True).model.proto.constraints) == len(cp.build(p).model.proto.constraints)


@pytest.mark.parametrize("i", range(len(PROBLEMS)))
def test_workload_keeps_the_optimum(i: int) -> None:
    p = PROBLEMS[i]
    st0, v0 = _optimum(cp.build(p))
    st1, v1 = _optimum(cp.build(p, robot_workload=True))
    if st0 != "OPTIMAL":  # e.g. a blocking deadlock: both agree
        assert st1 == st0
        return
    assert st1 == "OPTIMAL"
    assert v1 == v0  # the constraint never cuts off the optimum: a valid bound


@pytest.mark.parametrize("i", range(len(PROBLEMS)))
def test_workload_keeps_the_serial_plan(i: int) -> None:
    """A feasible (far from optimal) schedule still satisfies the constraint."""
    p = PROBLEMS[i]
    cm = cp.build(p, robot_workload=True)
    plan = serial_schedule(p)
    assert cp.add_hint(cm, plan) == ""
    s = cp_model.CpSolver()
    s.parameters.fix_variables_to_their_hinted_value = True
    s.parameters.num_workers = 1
    s.parameters.max_time_in_seconds = 10
    st = s.solve(cm.model)
    assert st in (cp_model.OPTIMAL, cp_model.FEASIBLE)
    assert s.objective_value == makespan(p, plan)


def test_solve_option_keeps_the_optimum() -> None:
    p = next(q for q in PROBLEMS if q.has_transport)
    a = cp.solve(p, SolveSettings(time_limit=20, threads=1))
    b = cp.solve(p, SolveSettings(time_limit=20, threads=1), robot_workload=True)
    assert a.status == b.status  # "optimal", or "feasible" where the model is a restriction
    assert a.objective == b.objective
    assert b.bound is not None and b.objective is not None and b.bound <= b.objective
