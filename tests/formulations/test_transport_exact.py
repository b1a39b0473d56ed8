"""Exact transport models: CP-SAT and MILP agree on proven optima, schedules validate,
warm starts are complete, classic job shops are solved to their known optima."""

from __future__ import annotations

import dataclasses
import functools
import random
from pathlib import Path

import pyomo.environ as pyo
import pytest
from hypothesis import HealthCheck, assume, given, settings

from robosched.analysis.transport import failure_infeasibility, reach_time, restriction, trivial_lower_bound
from robosched.errors import InputError
from robosched.formulations.cpsat import transport as cp
from robosched.formulations.cpsat.transport.bounds import relaxation_bound, robot_bound
from robosched.formulations.cpsat.transport.robots import pair_gap
from robosched.formulations.milp import transport as milp
from robosched.problems.schedule import Schedule
from robosched.problems.transport import Job, MoveConflict, Operation, Station, TransportProblem, TransportRobot, Zone
from robosched.result import Status
from robosched.settings import SolveSettings
from robosched.solve import solve
from robosched.validate import makespan, validate
from tests.helpers.transport_routes import (
    detour,
    loaded_shortcut,
    reach_through_a_move,
    zero_instant_one_robot,
    zero_instant_two_robots,
)
from tests.helpers.transport_zero import inside, inside_schedule, revisit
from tests.heuristics.test_baselines import transport_problems

BENCH = Path(__file__).resolve().parents[2] / ".." / "shared" / "benchmarks"
FT06 = BENCH / "jssp" / "ft06.txt"
BU = BENCH / "bilge-ulusoy" / "jobsets_and_layouts.txt"
N_TINY = 24


def tiny(i: int) -> TransportProblem:
    """A tiny instance (2-3 jobs, at most 7 operations) whose features cycle with ``i``: blocking or not, 1-2 robots, a tray
    zone, a move conflict, with or without the return trip, a flexible operation, two
    consecutive operations on one machine, set-up times. No buffers, and flexible choices
    never let consecutive operations share a machine, so both exact models are exact."""
    rng = random.Random(1000 + i)
    flexible = i % 5 == 2
    machines = ["M1", "M2", "M3"] if flexible else ["M1", "M2"]
    stations = [Station("IN", "tray"), Station("OUT", "tray")]
    stations += [Station(m, "machine", setup=rng.randint(0, 2)) for m in machines]
    jobs = []
    two_robots = (i // 2) % 2 == 1
    n_jobs = rng.choice([2, 3]) if two_robots else 2  # one robot and 3 jobs is slow for the MILP
    for j in range(n_jobs):
        n_ops = 2 if n_jobs == 3 else rng.choice([2, 3])  # at most 7 operations
        seq = [rng.choice(machines[:2])]
        for _ in range(n_ops - 1):
            seq.append(rng.choice([m for m in machines[:2] if m != seq[-1]]))
        ops = [Operation((m,), rng.randint(1, 6)) for m in seq]
        if flexible and j == 0:  # op 1 may also run on M3 (its neighbours never do)
            ops[1] = Operation((seq[1], "M3"), ops[1].processing)
        if i % 6 == 4 and j == 0:  # the job stays on its first machine for a second operation
            ops.insert(1, Operation((seq[0],), rng.randint(1, 4)))
        jobs.append(Job(f"J{j}", tuple(ops), "IN", "OUT"))
    pts = [(0, 0), (4, 0)] + [(rng.randint(0, 4), rng.randint(1, 3)) for _ in machines]
    n = len(stations)

    def dist(a: int, b: int) -> int:
        return abs(pts[a][0] - pts[b][0]) + abs(pts[a][1] - pts[b][1])

    loaded = [[dist(a, b) + (a != b) for b in range(n)] for a in range(n)]
    empty = [[dist(a, b) for b in range(n)] for a in range(n)]
    robots = [TransportRobot("R0", "IN")] + ([TransportRobot("R1", "OUT")] if two_robots else [])
    return TransportProblem(
        stations=tuple(stations),
        jobs=tuple(jobs),
        robots=tuple(robots),
        loaded=loaded,
        empty=empty,
        blocking=i % 2 == 0,
        return_to_end=i % 4 != 3,
        zones=(Zone("tray", frozenset({"IN", "OUT"})),) if i % 3 == 0 else (),
        move_conflicts=(MoveConflict(("M1", "M2"), ("M2", "M1")),) if i % 4 == 1 else (),
        name=f"tiny{i}",
    )


def hint_log(cm: cp.TransportCpModel, schedule: Schedule) -> list[str]:
    assert cp.add_hint(cm, schedule) == ""
    lines: list[str] = []
    cp.solve_model(cm, time_limit=5, threads=1, log_callback=lines.append)
    return lines


def complete_hint(lines: list[str]) -> bool:
    return any("The solution hint is complete and is feasible" in line for line in lines)


# ---------------------------------------------------------------------- classic job shop
@pytest.mark.skipif(not FT06.exists(), reason=f"benchmark file {FT06} is absent")
def test_ft06_proven_55() -> None:
    from robosched.importers.jssp import read_jssp

    p = read_jssp(FT06)
    res = solve(p, "cpsat", time_limit=30, threads=1)
    assert res.status is Status.OPTIMAL
    assert res.objective == 55 and res.bound == 55
    assert validate(p, res.schedule) == []
    assert makespan(p, res.schedule) == 55
    assert res.trace and res.trace[-1].objective == 55


@pytest.mark.parametrize(("name", "optimum"), [("la01", 666), ("la02", 655), ("la03", 597), ("la04", 590), ("la05", 593)])
def test_lawrence_proven_optimal(name: str, optimum: int) -> None:
    from robosched.importers.jssp import read_jssp

    path = BENCH / "jssp" / f"{name}.txt"
    if not path.exists():
        pytest.skip(f"benchmark file {path} is absent")
    p = read_jssp(path)
    res = solve(p, "cpsat", time_limit=30, threads=1)
    assert (res.status, res.objective, res.bound) == (Status.OPTIMAL, optimum, optimum)
    assert validate(p, res.schedule) == []


# ---------------------------------------------------------------------- CP-SAT vs MILP
@pytest.mark.parametrize("i", range(N_TINY))
def test_cpsat_and_milp_agree_on_proven_optimum(i: int) -> None:
    p = tiny(i)
    assert restriction(p) == ""
    a = solve(p, "cpsat", time_limit=20, threads=1)
    b = solve(p, "milp", time_limit=40, threads=1)
    assert a.status is Status.OPTIMAL, a.message
    assert b.status is Status.OPTIMAL, b.message
    assert a.objective == b.objective == a.bound == b.bound
    # the instance bounds CP-SAT adds as constraints never cut the MILP's (independent) optimum
    assert robot_bound(p) <= b.objective and relaxation_bound(p, time_limit=2) <= b.objective
    for res in (a, b):  # solve() already demotes rejected schedules; check directly too
        assert validate(p, res.schedule) == []
        assert makespan(p, res.schedule) == res.objective


def test_tiny_family_covers_every_feature() -> None:
    ps = [tiny(i) for i in range(N_TINY)]
    assert any(p.blocking for p in ps) and any(not p.blocking for p in ps)
    assert {len(p.robots) for p in ps} == {1, 2}
    assert any(p.zones for p in ps) and any(p.move_conflicts for p in ps)
    assert any(p.return_to_end for p in ps) and any(not p.return_to_end for p in ps)
    assert any(len(op.machines) > 1 for p in ps for j in p.jobs for op in j.operations)
    assert any(
        a.machines == b.machines for p in ps for j in p.jobs for a, b in zip(j.operations, j.operations[1:])
    )


def test_zone_and_conflict_constraints_bite() -> None:
    """Dropping the zone / conflict lets the optimum improve on some instance: the
    constraints are really in the models (and the validator agrees they matter)."""
    improved = False
    for i in (0, 3, 6, 9, 12, 1, 5):
        p = tiny(i)
        if len(p.robots) < 2:
            continue
        free = dataclasses.replace(p, zones=(), move_conflicts=())
        a = cp.solve(p, SolveSettings(time_limit=10, threads=1))
        b = cp.solve(free, SolveSettings(time_limit=10, threads=1))
        assert b.objective <= a.objective
        if b.objective < a.objective:
            improved = True
            assert validate(p, b.schedule) != []
    assert improved


# ---------------------------------------------------------------------- warm starts
@pytest.mark.skipif(not FT06.exists(), reason=f"benchmark file {FT06} is absent")
def test_cpsat_hint_complete_and_feasible_ft06() -> None:
    from robosched.importers.jssp import read_jssp

    p = read_jssp(FT06)
    best = cp.solve(p, SolveSettings(time_limit=30, threads=1))
    assert complete_hint(hint_log(cp.build(p), best.schedule))
    again = solve(p, "cpsat", time_limit=5, threads=1, warm_start=best.schedule)
    assert next(t.objective for t in again.trace if t.objective is not None) <= best.objective


@pytest.mark.parametrize("i", [0, 1, 2, 4, 5, 9])
def test_cpsat_hint_complete_and_feasible_with_robots(i: int) -> None:
    """Robots, zones, conflicts, flexible choices, merged operations: every variable hinted."""
    p = tiny(i)
    best = cp.solve(p, SolveSettings(time_limit=10, threads=1))
    lines = hint_log(cp.build(p), best.schedule)
    assert complete_hint(lines), [ln for ln in lines if "hint" in ln.lower()]
    again = cp.solve(p, SolveSettings(time_limit=5, threads=1, warm_start=best.schedule))
    assert next(t.objective for t in again.trace if t.objective is not None) <= best.objective
    assert again.objective == best.objective


def test_cpsat_hint_blocking_without_robots() -> None:
    p = TransportProblem(
        stations=(Station("A", setup=1), Station("B", setup=2)),
        jobs=(
            Job("x", (Operation(("A",), 3), Operation(("B",), 2))),
            Job("y", (Operation(("B",), 2), Operation(("A",), 4))),
        ),
        blocking=True,
    )
    best = cp.solve(p, SolveSettings(time_limit=5, threads=1))
    assert best.status is Status.OPTIMAL and validate(p, best.schedule) == []
    assert complete_hint(hint_log(cp.build(p), best.schedule))
    m = milp.solve(p, SolveSettings(time_limit=10, threads=1))
    assert m.objective == best.objective and validate(p, m.schedule) == []


def test_unusable_warm_start_is_reported_not_fatal() -> None:
    p = tiny(1)
    good = cp.solve(p, SolveSettings(time_limit=10, threads=1)).schedule
    broken = dataclasses.replace(good, moves=good.moves[1:])
    res = cp.solve(p, SolveSettings(time_limit=5, threads=1, warm_start=broken))
    assert res.status is Status.OPTIMAL and "warm start not usable" in res.message
    res = milp.solve(p, SolveSettings(time_limit=20, threads=1, warm_start=broken))
    assert res.status is Status.OPTIMAL and "warm start not usable" in res.message


def _start_violations(m: pyo.ConcreteModel, tol: float = 1e-6) -> list[str]:
    bad = [v.name for v in m.component_data_objects(pyo.Var) if v.value is None]
    for c in m.component_data_objects(pyo.Constraint, active=True):
        body = pyo.value(c.body)
        if (c.lower is not None and body < pyo.value(c.lower) - tol) or (
            c.upper is not None and body > pyo.value(c.upper) + tol
        ):
            bad.append(c.name)
    return bad


@pytest.mark.parametrize("i", [0, 1, 2, 4])
def test_milp_start_complete_and_feasible(i: int) -> None:
    p = tiny(i)
    best = cp.solve(p, SolveSettings(time_limit=10, threads=1))
    m = milp.build(p)
    assert milp.set_start(m, best.schedule) == ""
    assert _start_violations(m) == []
    res = milp.solve_model(m, time_limit=20, threads=1, warm_start=True)
    assert res.status is Status.OPTIMAL and res.objective == best.objective


# ---------------------------------------------------------------------- API and honesty
@pytest.mark.skipif(not FT06.exists(), reason=f"benchmark file {FT06} is absent")
def test_builder_accepts_user_constraints() -> None:
    from robosched.importers.jssp import read_jssp

    p = read_jssp(FT06)
    cm = cp.build(p)
    cm.model.add(cm.start[(0, 0)] >= 20)  # job J1 may not start before 20
    res = cp.solve_model(cm, time_limit=30, threads=1)
    assert res.status is Status.OPTIMAL and res.objective >= 55
    assert next(o for o in res.schedule.operations if o.job == "J1" and o.operation == 0).start >= 20


def test_buffers_with_blocking_are_reported_as_restriction() -> None:
    p = tiny(0)  # blocking
    buffered = dataclasses.replace(
        p,
        stations=(*p.stations, Station("B1", "buffer", capacity=1)),
        loaded=(*((*r, 1) for r in p.loaded), (1,) * (len(p.stations) + 1)),
        empty=(*((*r, 1) for r in p.empty), (1,) * (len(p.stations) + 1)),
    )
    assert "buffers" in restriction(buffered)
    for res in (cp.solve(buffered, SolveSettings(time_limit=10, threads=1)), milp.solve(buffered, SolveSettings(time_limit=20, threads=1))):
        # "optimal" only when the schedule meets a bound valid for the instance itself
        assert res.bound is not None and res.bound <= res.objective
        assert res.status is Status.FEASIBLE or res.bound == res.objective
        if res.status is Status.FEASIBLE:
            assert "buffer" in res.message
        assert validate(buffered, res.schedule) == []


def test_flexible_shared_choice_is_reported_as_restriction() -> None:
    p = TransportProblem(
        stations=(Station("IN", "tray"), Station("M1"), Station("M2")),
        jobs=(Job("a", (Operation(("M1", "M2"), 2), Operation(("M1", "M2"), 3)), "IN"),),
        robots=(TransportRobot("r", "IN"),),
        loaded=((0, 1, 1), (1, 0, 1), (1, 1, 0)),
        empty=((0, 1, 1), (1, 0, 1), (1, 1, 0)),
    )
    res = cp.solve(p, SolveSettings(time_limit=5, threads=1))
    assert res.status is Status.FEASIBLE and "consecutive" in res.message
    assert validate(p, res.schedule) == []


def test_unknown_milp_solver_is_an_input_error() -> None:
    with pytest.raises(InputError) as err:
        milp.solve(tiny(1), SolveSettings(time_limit=1), solver="no_such_solver_xyz")
    assert err.value.field == "solver"


def test_unknown_cpsat_parameter_is_an_input_error() -> None:
    with pytest.raises(InputError) as err:
        cp.solve(tiny(1), SolveSettings(time_limit=1), no_such_parameter=3)
    assert err.value.field.endswith("no_such_parameter")  # the shared run layer names the option


@pytest.mark.skipif(not BU.exists(), reason=f"benchmark file {BU} is absent")
def test_time_limit_without_proof_is_feasible_with_bound() -> None:
    """EX71 stays open at 60 s on 2 threads (schedule 114, bound 92; benchmarks/README.md),
    so 2 s end without a proof: honest status, bound and trace. (EX44, used here before,
    is now proven within a second on a fast day.)"""
    from robosched.importers.bilge_ulusoy import read_bilge_ulusoy

    p = read_bilge_ulusoy(BU, "EX71")
    res = solve(p, "cpsat", time_limit=2, threads=1)
    assert res.status is Status.FEASIBLE
    assert res.bound is not None and res.bound < res.objective and res.gap > 0
    solutions = [t for t in res.trace if t.objective is not None]  # the trace also has bound-only points
    assert solutions and all(t.objective >= res.objective for t in solutions)
    assert validate(p, res.schedule) == []


@pytest.mark.skipif(not BU.exists(), reason=f"benchmark file {BU} is absent")
def test_bilge_ulusoy_ex52_solves_and_validates() -> None:
    from robosched.importers.bilge_ulusoy import read_bilge_ulusoy

    p = read_bilge_ulusoy(BU, "EX52")
    res = solve(p, "cpsat", time_limit=15, threads=1)
    assert res.status.has_schedule and validate(p, res.schedule) == []
    assert res.bound is not None and res.bound <= res.objective


def _swap_cell() -> TransportProblem:
    """Two jobs that swap machines (blocking), one robot, one buffer."""
    st = (Station("IN", "tray"), Station("M1"), Station("M2"), Station("B", "buffer", capacity=1), Station("OUT", "tray"))
    one = tuple(tuple(0 if a == b else 1 for b in range(len(st))) for a in range(len(st)))
    return TransportProblem(
        stations=st,
        jobs=(
            Job("a", (Operation(("M1",), 10), Operation(("M2",), 10)), "IN", "OUT"),
            Job("b", (Operation(("M2",), 10), Operation(("M1",), 10)), "IN", "OUT"),
        ),
        robots=(TransportRobot("r", "IN"),),
        loaded=one,
        empty=one,
        blocking=True,
        return_to_end=True,
    )


def test_cpsat_buffer_visits_validate_and_hint_completely() -> None:
    p = _swap_cell()
    with_buffers = cp.solve(p, SolveSettings(time_limit=10, threads=1), buffers=True)
    without = cp.solve(p, SolveSettings(time_limit=10, threads=1))
    assert with_buffers.objective <= without.objective
    for res in (with_buffers, without):
        assert validate(p, res.schedule) == []
        assert res.bound is not None and res.bound <= res.objective
        # either schedule is a complete, feasible hint for the model with buffer visits
        assert complete_hint(hint_log(cp.build(p, buffers=True), res.schedule))
    # a schedule that rests a job in the buffer is a complete hint too, and stays valid
    cm = cp.build(p, buffers=True)
    cm.model.add(sum(cm.visit.values()) >= 1)
    forced = cp.solve_model(cm, time_limit=10, threads=1)
    assert any(mv.destination == "B" for mv in forced.schedule.moves)
    assert validate(p, forced.schedule) == []
    assert complete_hint(hint_log(cp.build(p, buffers=True), forced.schedule))
    # the model without buffer visits cannot take it as a hint, and says why
    assert "buffer visit" in cp.add_hint(cp.build(p), forced.schedule)


def test_serial_schedule_is_feasible_everywhere() -> None:
    from robosched.analysis.transport import serial_schedule, serial_upper_bound

    for p in [tiny(i) for i in range(N_TINY)] + [_swap_cell()]:
        sched = serial_schedule(p)
        assert validate(p, sched) == []
        assert serial_upper_bound(p) == makespan(p, sched)


# ---------------------------------------------------------------------- return-trip bound
@pytest.mark.parametrize("i", [i for i in range(N_TINY) if i % 4 != 3][:8])
def test_return_trip_bound_is_valid(i: int) -> None:
    """The bound from the model without the return trip never cuts the proven optimum."""
    from robosched.formulations.cpsat.transport.bounds import return_trip_bound

    p = tiny(i)
    assert p.return_to_end
    best = cp.solve(p, SolveSettings(time_limit=20, threads=1))
    assert best.status is Status.OPTIMAL
    assert return_trip_bound(p, time_limit=5) <= best.objective
    res = cp.solve(p, SolveSettings(time_limit=20, threads=1), return_bound=True)
    assert res.metrics["return_bound"] <= res.objective == best.objective
    assert res.status is Status.OPTIMAL and validate(p, res.schedule) == []
    assert res.metrics["return_hint"] is True  # the tails model's plan was the hint


@pytest.mark.parametrize("i", [i for i in range(N_TINY) if i % 4 != 3][:6])
def test_return_trip_deliveries_on_robots_never_lose_the_plain_bound(i: int) -> None:
    """The tails model with the final deliveries on the robots is floored at the plain
    tails bound and stays a relaxation: never above the proven optimum."""
    from robosched.formulations.cpsat.transport.bounds import tails_relaxation

    p = tiny(i)
    best = cp.solve(p, SolveSettings(time_limit=20, threads=1))
    assert best.status is Status.OPTIMAL
    plain = tails_relaxation(p, time_limit=5, deliveries=False)
    strong = tails_relaxation(p, time_limit=5)
    assert plain.bound <= strong.bound <= best.objective
    assert strong.schedule is not None


def test_return_trip_plan_hints_all_but_the_final_deliveries() -> None:
    """The tails model's schedule hints every operation and every move but the final
    deliveries (left to CP-SAT); a schedule that does not fit hints nothing."""
    from robosched.formulations.cpsat.transport.bounds import hint_without_returns, tails_relaxation

    p = tiny(4)  # one robot, blocking, a merged operation: its chain's move keys skip an index
    cm = cp.build(p)
    assert p.return_to_end and [s.index for s in cm.moves[0]] != list(range(len(cm.moves[0])))
    plan = tails_relaxation(p, time_limit=5).schedule
    assert plan is not None
    assert hint_without_returns(cm, plan) > 0
    hinted = set(cm.model.proto.solution_hint.vars)
    assert all(v.index in hinted for v in cm.start.values())
    for chain in cm.moves:
        *before, final = chain
        assert final.dest_op is None and cm.pickup[final.key].index not in hinted
        assert all(cm.pickup[s.key].index in hinted and cm.dropoff[s.key].index in hinted for s in before)
    # a schedule with the return trip already has a move too many for the plan's chain
    full = cp.solve(p, SolveSettings(time_limit=5, threads=1)).schedule
    other = cp.build(p)
    assert hint_without_returns(other, full) == 0 and not other.model.proto.solution_hint.vars


def test_return_trip_bound_needs_a_return_trip() -> None:
    from robosched.formulations.cpsat.transport.bounds import return_trip_bound

    p = dataclasses.replace(tiny(0), return_to_end=False)
    assert return_trip_bound(p) == 0
    assert "return_bound" not in cp.solve(p, SolveSettings(time_limit=5, threads=1), return_bound=True).metrics


@pytest.mark.slow
@pytest.mark.skipif(not BU.exists(), reason=f"benchmark file {BU} is absent")
def test_return_trip_bound_lifts_ex14() -> None:
    """EX14 with the return trip: the relaxations give 97; the no-return tails model 122."""
    from robosched.formulations.cpsat.transport.bounds import return_trip_bound
    from robosched.importers.bilge_ulusoy import read_bilge_ulusoy

    p = read_bilge_ulusoy(BU, "EX14", return_to_end=True)
    assert return_trip_bound(p, time_limit=30) >= 117  # at least no-return optimum 103 + shortest trip 14


@pytest.mark.slow
@pytest.mark.skipif(not BU.exists(), reason=f"benchmark file {BU} is absent")
def test_return_trip_deliveries_on_robots_lift_ex73() -> None:
    """EX73 with the return trip: the plain tails model proves 80, the final deliveries on
    the two robots 87 (the best schedule known: 93)."""
    from robosched.formulations.cpsat.transport.bounds import tails_relaxation
    from robosched.importers.bilge_ulusoy import read_bilge_ulusoy

    p = read_bilge_ulusoy(BU, "EX73", return_to_end=True)
    assert tails_relaxation(p, time_limit=40, deliveries=False).bound == 80
    assert tails_relaxation(p, time_limit=40).bound >= 87


# ---------------------------------------------------------------------- zero-length operations
@pytest.mark.parametrize("blocking", [False, True])
def test_models_and_validator_agree_on_a_zero_length_operation(blocking: bool) -> None:
    """Makespan 2 needs B's zero-length operation inside A's: the validator rejects it, so
    the models' proven optimum 3 is the instance's."""
    p = inside(blocking)
    assert validate(p, inside_schedule(0, 1)) != []
    for solver in (cp, milp):
        r = solver.solve(p, SolveSettings(time_limit=10, threads=1))
        assert (r.status, r.objective) == (Status.OPTIMAL, 3) and validate(p, r.schedule) == []


def test_cpsat_solves_zero_length_revisits() -> None:
    p = revisit(False)
    r = cp.solve(p, SolveSettings(time_limit=10, threads=1))
    assert (r.status, r.objective) == (Status.OPTIMAL, 1) and validate(p, r.schedule) == []


def test_a_job_staying_on_its_machine_has_no_second_set_up_in_the_bound() -> None:
    """Two operations on M0 (set-up 5) with a robot: the job stays, so 5 + 1 + 1 = 7 (the
    bound counted 12 and CP-SAT then "proved" 12)."""
    zero = ((0, 0, 0), (0, 0, 0), (0, 0, 0))
    p = TransportProblem(
        stations=(Station("IN", "tray"), Station("OUT", "tray"), Station("M0", setup=5)),
        jobs=(Job("J", (Operation(("M0",), 1), Operation(("M0",), 1)), "IN", "OUT"),),
        robots=(TransportRobot("R0", "IN"),),
        loaded=zero,
        empty=zero,
    )
    assert trivial_lower_bound(p) == 7
    r = cp.solve(p, SolveSettings(time_limit=10, threads=1))
    assert (r.status, r.objective) == (Status.OPTIMAL, 7) and validate(p, r.schedule) == []
    assert milp.solve(p, SolveSettings(time_limit=10, threads=1)).objective == 7


@pytest.mark.parametrize("method", ["cpsat", "milp"])
@pytest.mark.parametrize(
    ("make", "optimum"),
    [
        (loaded_shortcut, 4),
        (detour, 7),
        (zero_instant_two_robots, 0),
        (zero_instant_one_robot, 2),
        (reach_through_a_move, 3),
        (functools.partial(reach_through_a_move, 5), 3),
    ],
)
def test_routes_through_other_moves_and_one_instant_keep_the_true_optimum(make, optimum: int, method: str) -> None:
    """The quickest-route travel, pairwise rows that allow a route through other moves
    (CP-SAT proved 11 on ``loaded_shortcut``), a job's first pick-up after its robot's
    other moves (CP-SAT proved 10, and every method "proved" infeasibility when the robot
    fails at 5), and moves at one instant listed as the model sequenced them (the
    validator rejected CP-SAT's own schedule: ``unknown``)."""
    p = make()
    r = solve(p, method, time_limit=10, threads=1)
    assert (r.status, r.objective) == (Status.OPTIMAL, optimum), r.message
    assert validate(p, r.schedule) == []


def test_pair_gap_is_below_every_route_through_another_move() -> None:
    # drop-off at M0, pick-up at IN: 8 empty directly, 1 through a delivery to OUT
    p = loaded_shortcut()
    assert p.empty_time("M0", "IN") == 8 and p.chain_time("M0", "IN") == 1
    assert pair_gap(p, "M0", "IN") == 1


def _moves(p: TransportProblem) -> int:
    return sum(len(j.operations) + 1 for j in p.jobs)


@settings(max_examples=12, deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(transport_problems())
def test_no_optimum_is_beaten_by_a_validated_schedule(p: TransportProblem) -> None:
    """Differential: on the drawn instances (travel that breaks the triangle inequality,
    zero times) every exact schedule validates and no proven optimum is above a
    schedule of the other exact model or of the dispatcher."""
    assume(p.robots and _moves(p) <= 9)
    found = [solve(p, m, time_limit=3, threads=1) for m in ("cpsat", "milp")]
    best = min(r.objective for r in (*found, solve(p, "fifo", time_limit=3, threads=1)) if r.schedule is not None)
    for r in found:
        assert r.schedule is None or validate(p, r.schedule) == []
        assert r.status is not Status.OPTIMAL or r.objective <= best, r.method


def test_reaching_a_job_through_another_move_is_no_infeasibility() -> None:
    # the presolve every method shares: the robot fails at 5, J0 is 8 away by the empty
    # drive but reached at 1 through J1's move
    p = reach_through_a_move(5)
    assert failure_infeasibility(p) is None and reach_time(p, "IN2", "IN") == 1
    r = solve(p, "fifo", time_limit=5, threads=1)
    assert r.status is Status.FEASIBLE and validate(p, r.schedule) == []
