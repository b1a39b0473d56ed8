"""Transport: the validator lists every violation and follows the problem's makespan
definition; the exact models report what the solver established, for the model that was
solved; the CP-SAT run layer; the split builders give
the same models as before."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace

import numpy as np
import pyomo.environ as pyo
import pytest

from robosched.analysis.transport import serial_schedule
from robosched.contract import CUSTOM
from robosched.formulations.cpsat import transport as cp
from robosched.formulations.milp import transport as milp
from robosched.generators.transport import generate_one
from robosched.problems import Job, Move, Operation, OperationRun, Schedule, Station, TransportProblem, TransportRobot
from robosched.result import Status
from robosched.settings import SolveSettings
from robosched.validate import makespan, validate
from tests.formulations.test_transport_exact import BU, FT06, _swap_cell, tiny
from tests.validate.test_transport import MOVES, OPS, problem

ROUTE = "job_route"


# ---------------------------------------------------------------------- validator
def test_route_errors_of_every_job_are_listed() -> None:
    """Both jobs are picked up where they are not: each gets its violation (the old
    validator stopped at the first job)."""
    moves = list(MOVES)
    moves[0] = Move("U1", "J1", "OUT", "M1", 0, 3)  # J1 waits at IN
    moves[1] = Move("U2", "J2", "OUT", "M2", 3, 6)  # J2 too
    found = validate(problem(), Schedule(operations=tuple(OPS), moves=tuple(moves)))
    route = {v.ids[0] for v in found if v.constraint == ROUTE}
    assert route == {"J1", "J2"}, found


def test_checks_go_on_after_a_route_error() -> None:
    """A route error of the first job must not hide a machine conflict of the others."""
    p = problem(blocking=False, zones=())
    ops = [*OPS, OperationRun("J3", 0, "M2", 7, 9)]  # J3 overlaps J2 on M2
    p = replace(p, jobs=(*p.jobs, Job("J3", (Operation(("M2",), 2),), start="IN", end="OUT")),
                robots=(*p.robots, TransportRobot("U3", "IN")))
    moves = list(MOVES)
    moves[0] = Move("U1", "J1", "OUT", "M1", 0, 3)  # route error of J1, the first job
    moves += [Move("U3", "J3", "IN", "M2", 2, 5), Move("U3", "J3", "M2", "OUT", 9, 12)]
    found = validate(p, Schedule(operations=tuple(ops), moves=tuple(moves)))
    kinds = {v.constraint for v in found}
    assert ROUTE in kinds and "machine_capacity" in kinds, found


def test_wrong_machine_and_early_tray_do_not_stop_the_check() -> None:
    moves = list(MOVES)
    moves[0] = Move("U1", "J1", "IN", "M2", 0, 3)  # J1 brought to M2, needs M1
    moves[1] = Move("U2", "J2", "IN", "OUT", 3, 6)  # J2 taken to a tray before its operation
    found = validate(problem(), Schedule(operations=tuple(OPS), moves=tuple(moves)))
    assert {v.ids[0] for v in found if v.constraint == ROUTE} == {"J1", "J2"}, found


def test_makespan_without_return_ignores_moves_after_the_last_operation() -> None:
    """Without return_to_end the makespan is the end of the last operation (the problem's
    definition), even when a robot then carries finished jobs to a tray."""
    s = Schedule(operations=tuple(OPS), moves=tuple(MOVES))
    p = problem(return_to_end=False)
    assert validate(p, s) == []
    assert makespan(p, s) == 17  # the old validator said 20 (the last move's end)
    assert makespan(problem(), s) == 20  # with the return trip: the last delivery


def test_makespan_with_return_is_the_last_delivery_to_an_end_station() -> None:
    p = problem()
    moves = [*MOVES[:4], Move("U1", "J1", "M2", "OUT", 17, 21)]
    assert validate(p, Schedule(operations=tuple(OPS), moves=tuple(moves))) == []
    assert makespan(p, Schedule(operations=tuple(OPS), moves=tuple(moves))) == 21


def test_makespan_without_robots_is_the_last_operation() -> None:
    p = TransportProblem(
        stations=(Station("M1"), Station("M2")),
        jobs=(Job("a", (Operation(("M1",), 3), Operation(("M2",), 2))),),
        return_to_end=True,
    )
    s = Schedule(operations=(OperationRun("a", 0, "M1", 0, 3), OperationRun("a", 1, "M2", 3, 5)))
    assert validate(p, s) == [] and makespan(p, s) == 5


# ---------------------------------------------------------------------- exact models
TINY13_OPTIMUM = 46  # tiny(13): proven by both models (tests/formulations/test_transport_exact.py)


def _milp(p: TransportProblem) -> pyo.ConcreteModel:
    m = milp.build(p)
    milp.set_start(m, serial_schedule(p))
    return m


def test_milp_replaced_objective_on_a_finer_lattice_is_solved_to_its_optimum() -> None:
    """The old model declared a gap of 0.999 a proof and rounded the objective: with the
    objective replaced by makespan / 10 it said "optimal 5" (bound = objective)."""
    m = _milp(tiny(13))
    m.obj.expr = 0.1 * m.makespan
    res = milp.solve_model(m, time_limit=30, threads=1, warm_start=True)
    assert res.status is Status.OPTIMAL
    assert res.objective == pytest.approx(TINY13_OPTIMUM / 10)
    assert res.bound == pytest.approx(TINY13_OPTIMUM / 10, abs=1e-5) and res.bound <= res.objective + 1e-9
    assert res.metrics["objective_source"] == CUSTOM
    assert res.metrics["custom_objective_on_schedule"] == pytest.approx(res.objective)
    assert makespan(tiny(13), res.schedule) == TINY13_OPTIMUM


def test_milp_new_objective_component_is_detected() -> None:
    m = _milp(tiny(13))
    m.obj.deactivate()
    m.obj2 = pyo.Objective(expr=m.makespan + 0.5)
    res = milp.solve_model(m, time_limit=30, threads=1, warm_start=True)
    assert res.metrics["objective_source"] == CUSTOM
    assert res.status is Status.OPTIMAL and res.objective == pytest.approx(TINY13_OPTIMUM + 0.5)


def test_milp_makespan_objective_reports_the_solvers_numbers() -> None:
    """Build()'s objective: integral makespan, the bound is the solver's (rounded up)."""
    m = _milp(tiny(13))
    m.obj.expr = m.makespan  # the same expression: not a replacement
    assert not milp.objective_replaced(m)
    res = milp.solve_model(m, time_limit=30, threads=1, warm_start=True)
    assert res.status is Status.OPTIMAL and res.objective == res.bound == TINY13_OPTIMUM
    assert "objective_source" not in res.metrics
    # a time limit far too short for a proof: the solver's bound, not the objective
    big = _milp(tiny(22))
    short = milp.solve_model(big, time_limit=0.5, threads=1, warm_start=True, mip_max_nodes=1)
    assert short.status is Status.FEASIBLE
    assert short.bound is not None and short.bound < short.objective


def test_cpsat_replaced_objective_describes_the_model() -> None:
    """A restricted instance (buffers): the old model reported the instance's makespan
    bound (23) for the user's objective 10 * makespan and called it feasible."""
    p = _swap_cell()
    cm = cp.build(p)
    cm.model.minimize(10 * cm.makespan)
    res = cp.solve_model(cm, time_limit=10, threads=1)
    assert res.metrics["objective_source"] == CUSTOM
    assert res.status is Status.OPTIMAL and res.objective == res.bound == 10 * makespan(p, res.schedule)
    assert res.metrics["custom_objective_on_schedule"] == res.objective


def test_cpsat_objective_detection() -> None:
    cm = cp.build(tiny(13))
    cm.model.minimize(cm.makespan)  # the same objective again: not custom
    assert not cm.objective_replaced()
    res = cp.solve_model(cm, time_limit=10, threads=1)
    assert res.status is Status.OPTIMAL and res.objective == res.bound == TINY13_OPTIMUM
    assert "objective_source" not in res.metrics
    cm.model.minimize(sum(cm.start.values()) + 0.5 * cm.makespan)  # floating-point objective
    assert cm.objective_replaced()
    res = cp.solve_model(cm, time_limit=10, threads=1)
    assert res.metrics["objective_source"] == CUSTOM
    assert res.metrics["custom_objective_on_schedule"] == pytest.approx(res.objective)


# ---------------------------------------------------------------------- CP-SAT run layer: fallbacks
def test_cpsat_fallback_says_where_the_schedule_came_from() -> None:
    """No CP-SAT solution (no search time at all): the hinted schedule is returned and the
    result says so; it is not optimal since the bound does not prove it."""
    p = tiny(13)
    serial = serial_schedule(p)
    res = cp.solve(p, SolveSettings(time_limit=5, threads=1), relaxation=False, max_time_in_seconds=0.0)
    assert res.source == "fallback" and res.schedule == serial
    assert res.status is Status.FEASIBLE and res.objective == makespan(p, serial)
    assert "serial plan" in res.message
    res = cp.solve(p, SolveSettings(time_limit=5, threads=1, warm_start=serial), relaxation=False, max_time_in_seconds=0.0)
    assert res.source == "warm_start" and res.status is Status.FEASIBLE
    found = cp.solve(p, SolveSettings(time_limit=10, threads=1))
    assert found.source == "solver"


def test_cpsat_fallback_optimal_only_when_the_bound_proves_it() -> None:
    """Without robots one job's serial plan meets the trivial bound: that is a proof."""
    p = TransportProblem(stations=(Station("M1"), Station("M2")),
                         jobs=(Job("a", (Operation(("M1",), 3), Operation(("M2",), 2))),))
    res = cp.solve(p, SolveSettings(time_limit=5, threads=1), relaxation=False, max_time_in_seconds=0.0)
    assert res.source == "fallback" and res.status is Status.OPTIMAL and res.objective == res.bound == 5


def test_cpsat_default_threads_come_from_the_shared_default() -> None:
    from robosched.threads import default_threads

    lines: list[str] = []
    cp.solve_model(cp.build(tiny(13)), time_limit=5, log_callback=lines.append)
    text = "\n".join(lines)
    assert f"num_workers: {default_threads()}" in text or default_threads() == 1


# ---------------------------------------------------------------------- split builders
# (variables, constraints) of each model, and the proven optimum, recorded on the builders
# before they were split into constraint families (commit a04d461). ft06: 181 constraints
# since the robot-free makespan changed (was 182): without robots the makespan no longer carries the trivial bound,
# which kept CP-SAT's presolve from rewriting it as precedences.
SIZES = {
    "tiny0": ((89, 109), (69, 147), 47),
    "tiny6": ((229, 302), (130, 349), 29),
    "tiny18": ((300, 415), (166, 473), 46),
    "tiny22": ((305, 456), (159, 475), 32),
    "swap": ((89, 108), (65, 139), None),
    "swap-buf": ((171, 193), None, None),
    "ft06": ((73, 181), (163, 289), None),
    "EX52": ((596, 893), (291, 932), None),
    "ifac": ((2082, 3183), None, None),
    "ifac-buf": ((15942, 16997), None, None),
}
CP_TYPES = {  # constraint kinds in the CP-SAT model of tiny(22) and of ifac-fixed with buffers
    "tiny22": {"interval": 42, "exactly_one": 16, "linear": 318, "no_overlap": 4, "cumulative": 1, "bool_and": 18,
               "circuit": 2, "bool_or": 54, "lin_max": 1},
    "ifac-buf": {"interval": 362, "exactly_one": 47, "linear": 15852, "cumulative": 3, "no_overlap": 8,
                 "bool_and": 180, "circuit": 2, "bool_or": 540, "lin_max": 3},
}


def _instance(name: str) -> tuple[TransportProblem, bool]:
    if name.startswith("tiny"):
        return tiny(int(name[4:])), False
    if name.startswith("swap"):
        return _swap_cell(), name.endswith("buf")
    if name == "ft06":
        from robosched.importers.jssp import read_jssp

        return read_jssp(FT06), False
    if name == "EX52":
        from robosched.importers.bilge_ulusoy import read_bilge_ulusoy

        return read_bilge_ulusoy(BU, "EX52"), False
    return generate_one("ifac-fixed", np.random.default_rng(2021), "ifac"), name.endswith("buf")


def test_builders_are_lists_of_constraint_families() -> None:
    assert [name for name, _ in cp.FAMILIES] == [
        "operations", "job_flow", "moves", "buffers", "machine_no_overlap", "robot_assignment",
        "robot_travel", "robot_pairs", "zones", "move_conflicts", "disruptions", "makespan",
    ]
    assert [name for name, _ in milp.FAMILIES] == [
        "variables", "operations", "moves", "machine_no_overlap", "robot_routes", "zones_and_conflicts", "disruptions",
        "makespan",
    ]
    assert all(fn.__doc__ for _, fn in (*cp.FAMILIES, *milp.FAMILIES))


@pytest.mark.parametrize("name", list(SIZES))
def test_split_builders_build_the_same_models(name: str) -> None:
    if (name == "ft06" and not FT06.exists()) or (name == "EX52" and not BU.exists()):
        pytest.skip("benchmark file absent")
    p, buffers = _instance(name)
    cp_size, milp_size, optimum = SIZES[name]
    cm = cp.build(p, buffers=buffers)
    assert (len(cm.model.proto.variables), len(cm.model.proto.constraints)) == cp_size
    if name in CP_TYPES:
        kinds = Counter(next(k for k in CP_TYPES[name] if getattr(c, f"has_{k}")()) for c in cm.model.proto.constraints)
        assert dict(kinds) == CP_TYPES[name]
    if milp_size is not None:
        m = milp.build(p)
        n_vars = sum(1 for _ in m.component_data_objects(pyo.Var))
        n_cons = sum(1 for _ in m.component_data_objects(pyo.Constraint))
        assert (n_vars, n_cons) == milp_size
    if optimum is not None:
        a = cp.solve_model(cm, time_limit=20, threads=1)
        b = milp.solve_model(_milp(p), time_limit=20, threads=1, warm_start=True)
        assert (a.status, a.objective, a.bound) == (Status.OPTIMAL, optimum, optimum)
        assert (b.status, b.objective, b.bound) == (Status.OPTIMAL, optimum, optimum)
