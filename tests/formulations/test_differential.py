"""Differential tests: CP-SAT, MILP and an independent enumeration agree on the optimum.

On small random instances where both exact models are exact (temporal: always, with the
default horizon; transport: no buffers and fixed machines, see ``restriction()`` in
robosched/analysis/transport.py), the CP-SAT and MILP optima equal the
brute-force optimum of ``tests/helpers/bruteforce_temporal.py`` / ``tests/helpers/bruteforce_transport.py``
(written from the problems' docstrings; they share no code with robosched/formulations),
infeasibility is agreed on, no reported bound exceeds the optimum, and no heuristic or
learned method returns a schedule better than it. The brute force's own optimum schedule
passes the independent validator (a check on the enumeration). Coalition: another file.
"""

from __future__ import annotations

import importlib.util
from collections import Counter
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from robosched.analysis.transport import restriction
from robosched.errors import InputError
from robosched.problems.temporal import Event, Proximity, STNEdge, TemporalProblem, TemporalTask, Wait
from robosched.problems.transport import Job, Operation, Station, TransportProblem, TransportRobot
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import makespan, validate
from tests.helpers.bruteforce_temporal import solve_bruteforce as brute_temporal
from tests.helpers.bruteforce_transport import in_scope
from tests.helpers.bruteforce_transport import solve_bruteforce as brute_transport

EXACT = ("cpsat", "milp")
HAS_TORCH = importlib.util.find_spec("torch") is not None
TEMPORAL_HEURISTICS = ("edf", "tercio", "priority", *(("gnn",) if HAS_TORCH else ()))
TRANSPORT_HEURISTICS = ("fifo", "priority")
TIME_LIMIT = 20.0  # generous: tiny instances prove optimality in well under a second

TALLY: Counter[str] = Counter()  # printed by test_zz_tally (pytest -s) for the lead's counts


# ---------------------------------------------------------------------------- instances
@st.composite
def temporal_problems(draw: st.DrawFn, max_tasks: int = 5) -> TemporalProblem:
    robots = ("a", "b")
    n = draw(st.integers(3, max_tasks))
    tasks = []
    for i in range(n):
        eligible = draw(st.sampled_from([robots, robots, robots, ("a",), ("b",)]))
        durations = {r: draw(st.integers(1, 6)) for r in eligible}
        release = draw(st.none() | st.integers(0, 6))
        deadline = None
        if draw(st.booleans()):
            deadline = (release or 0) + min(durations.values()) + draw(st.integers(0, 14))
        loc = draw(st.none() | st.tuples(st.integers(0, 3), st.integers(0, 3)))
        tasks.append(TemporalTask(str(i + 1), durations, deadline, release, loc))
    waits = []
    for a in range(n):
        for b in range(a + 1, n):
            if draw(st.integers(0, 4)) == 0:
                waits.append(Wait(str(a + 1), str(b + 1), draw(st.integers(0, 4))))
    events = ["origin"] + [f"{i + 1}:{p}" for i in range(n) for p in ("start", "finish")]
    edges = [
        STNEdge(Event.parse(draw(st.sampled_from(events))), Event.parse(draw(st.sampled_from(events))), draw(st.integers(-4, 25)))
        for _ in range(draw(st.integers(0, 2)))
    ]
    edges = [e for e in edges if e.source != e.target]
    prox = draw(st.sampled_from([None, Proximity(1.0, "manhattan"), Proximity(1.5, "euclidean"), Proximity(1.0, "chebyshev")]))
    try:
        return TemporalProblem(robots, tuple(tasks), tuple(waits), tuple(edges), prox, name="diff-temporal")
    except InputError:
        assume(False)
        raise


@st.composite
def transport_problems(draw: st.DrawFn) -> TransportProblem:
    with_robot = draw(st.integers(0, 2)) > 0
    n_machines = draw(st.integers(2, 3))
    machines = [f"M{i + 1}" for i in range(n_machines)]
    stations = [Station("IN", "tray")] + [Station(m, "machine", setup=draw(st.integers(0, 2))) for m in machines]
    stations.append(Station("OUT", "tray"))
    return_to_end = with_robot and draw(st.booleans())
    n_jobs = draw(st.integers(2, 3)) if not return_to_end else 2
    jobs = []
    for j in range(n_jobs):
        n_ops = draw(st.integers(1, 2 if with_robot else 3))
        ops, prev = [], None
        for _ in range(n_ops):
            m = draw(st.sampled_from([x for x in machines if x != prev] if with_robot else machines))
            ops.append(Operation((m,), draw(st.integers(1, 6))))
            prev = m
        jobs.append(Job(f"J{j + 1}", tuple(ops), "IN", "OUT"))
    ns = len(stations)
    robots: tuple[TransportRobot, ...] = ()
    loaded: list[list[int]] = []
    empty: list[list[int]] = []
    if with_robot:
        robots = (TransportRobot("R1", draw(st.sampled_from([s.id for s in stations]))),)
        loaded = [[0 if a == b else draw(st.integers(1, 4)) for b in range(ns)] for a in range(ns)]
        empty = [[0 if a == b else draw(st.integers(0, 4)) for b in range(ns)] for a in range(ns)]
    return TransportProblem(
        tuple(stations),
        tuple(jobs),
        robots,
        tuple(map(tuple, loaded)),
        tuple(map(tuple, empty)),
        blocking=draw(st.sampled_from([True, False])),
        return_to_end=return_to_end,
        name="diff-transport",
    )


# ---------------------------------------------------------------------------- the comparison
def compare(problem: Any, optimum: int | None, exact: tuple[str, ...], heuristics: tuple[str, ...]) -> None:
    kind = problem.kind
    for method in exact:
        r = solve(problem, method, time_limit=TIME_LIMIT, threads=1)
        where = f"{method} on {problem.to_dict()}: {r.status.value} obj {r.objective} bound {r.bound} ({r.message})"
        if optimum is None:
            assert r.status is Status.INFEASIBLE, f"brute force: infeasible; {where}"
            TALLY[f"{kind} {method} agrees: infeasible"] += 1
            continue
        assert r.status is Status.OPTIMAL, f"brute force: optimum {optimum}; {where}"
        assert r.objective == pytest.approx(optimum), f"brute force: optimum {optimum}; {where}"
        assert r.bound is not None and r.bound <= optimum + 1e-6, where
        TALLY[f"{kind} {method} agrees: optimal"] += 1
    for method in heuristics:
        r = solve(problem, method, time_limit=5, threads=1)
        where = f"{method}: {r.status.value} obj {r.objective} bound {r.bound} ({r.message})"
        if r.schedule is not None and r.status.has_schedule:
            assert optimum is not None, f"brute force says infeasible but {where}"
            assert not validate(problem, r.schedule)
            assert makespan(problem, r.schedule) >= optimum, f"beats the optimum {optimum}: {where}"
            TALLY[f"{kind} {method}: schedule >= optimum"] += 1
        else:
            TALLY[f"{kind} {method}: no schedule ({r.status.value})"] += 1
        if optimum is not None and r.bound is not None:
            assert r.bound <= optimum + 1e-6, f"bound above the optimum {optimum}: {where}"
        if r.status is Status.INFEASIBLE:
            assert optimum is None, f"{method} claims infeasible, optimum is {optimum}: {where}"


DIFF = settings(max_examples=30, deadline=None, derandomize=True, database=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])


@DIFF
@given(problem=temporal_problems())
def test_temporal_exact_models_match_bruteforce(problem: TemporalProblem) -> None:
    brute = brute_temporal(problem)
    if brute.schedule is not None:
        assert not validate(problem, brute.schedule), "the enumeration's own optimum must be valid"
        assert makespan(problem, brute.schedule) == brute.makespan
    event("temporal: infeasible" if brute.makespan is None else "temporal: feasible")
    TALLY["temporal instances"] += 1
    TALLY[f"temporal instances {'infeasible' if brute.makespan is None else 'feasible'}"] += 1
    compare(problem, brute.makespan, EXACT, TEMPORAL_HEURISTICS)


@DIFF
@given(problem=transport_problems())
def test_transport_exact_models_match_bruteforce(problem: TransportProblem) -> None:
    assert in_scope(problem) and restriction(problem) == ""  # both models are exact here
    brute = brute_transport(problem)
    assert brute.schedule is not None, "a job shop without buffers always has a schedule"
    violations = validate(problem, brute.schedule)
    assert not violations, f"the enumeration's own optimum must be valid: {violations}"
    assert makespan(problem, brute.schedule) == brute.makespan
    shape = f"{'robot' if problem.robots else 'no robot'}, {'blocking' if problem.blocking else 'non-blocking'}"
    event(f"transport: {shape}")
    TALLY["transport instances"] += 1
    TALLY[f"transport instances ({shape})"] += 1
    compare(problem, brute.makespan, EXACT, TRANSPORT_HEURISTICS)


def test_bruteforce_temporal_known_optimum() -> None:
    """Hand-checked: two tasks only robot a can do (3 and 2), a wait of 1 between them, a
    third task (4 on b) near task 1 so they cannot overlap: 1 [0,3], 2 [4,6], 3 [3,7] -> 7."""
    p = TemporalProblem(
        ("a", "b"),
        (
            TemporalTask("1", {"a": 3}, location=(0, 0)),
            TemporalTask("2", {"a": 2}),
            TemporalTask("3", {"b": 4}, location=(1, 0)),
        ),
        (Wait("1", "2", 1),),
    )
    assert brute_temporal(p).makespan == 7
    p2 = TemporalProblem(p.robots, p.tasks, p.waits, (STNEdge(Event.parse("origin"), Event.parse("3:finish"), 5),))
    assert brute_temporal(p2).makespan == 10  # 3 must end by 5, so it goes first: 3 [0,4], 1 [4,7], 2 [8,10]
    p3 = TemporalProblem(p.robots, p.tasks, p.waits, (STNEdge(Event.parse("origin"), Event.parse("2:finish"), 3),))
    assert brute_temporal(p3).makespan is None  # 1 (3) + wait 1 + 2 (2) cannot end by 3


def test_bruteforce_transport_known_optimum() -> None:
    """Classic 2x2 job shop: J1 = M1(3) M2(2), J2 = M2(2) M1(4): optimum 7 (J1 on M1 [0,3],
    J2 on M2 [0,2], J2 on M1 [3,7], J1 on M2 [3,5])."""
    p = TransportProblem(
        (Station("M1"), Station("M2")),
        (
            Job("J1", (Operation(("M1",), 3), Operation(("M2",), 2))),
            Job("J2", (Operation(("M2",), 2), Operation(("M1",), 4))),
        ),
    )
    assert brute_transport(p).makespan == 7


def test_milp_transport_mip_start_values() -> None:
    """Classic job shop (no robots), J1 = M1(1) M1(1) M2(1), J2 = M1(1): the optimum is 3
    (brute force, CP-SAT, fifo). Found by this file: HiGHS, once presolve had reduced the
    model and found the serial MIP start optimal in the reduced space, handed back the
    start's original values (J2 on M1 at [3, 4], makespan 4) with objective 3, and main
    said "optimal 3" with a makespan-4 schedule. ``solve_pyomo`` now checks the loaded
    values against the reported objective and solves again without the start."""
    p = TransportProblem(
        (Station("M1"), Station("M2")),
        (
            Job("J1", (Operation(("M1",), 1), Operation(("M1",), 1), Operation(("M2",), 1))),
            Job("J2", (Operation(("M1",), 1),)),
        ),
    )
    assert brute_transport(p).makespan == 3
    r = solve(p, "milp", time_limit=10, threads=1)
    assert r.status is Status.OPTIMAL and r.objective == 3, r
    assert r.schedule is not None and makespan(p, r.schedule) == 3


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
@given(problem=temporal_problems(max_tasks=6))
def test_temporal_differential_heavy(problem: TemporalProblem) -> None:
    compare(problem, brute_temporal(problem).makespan, EXACT, TEMPORAL_HEURISTICS)


@pytest.mark.slow
@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(problem=transport_problems())
def test_transport_differential_heavy(problem: TransportProblem) -> None:
    compare(problem, brute_transport(problem).makespan, EXACT, TRANSPORT_HEURISTICS)


def test_zz_tally(capsys: pytest.CaptureFixture[str]) -> None:
    """Prints what the differential tests compared in this process (``pytest -s``)."""
    with capsys.disabled():
        for k, v in sorted(TALLY.items()):
            print(f"  {k}: {v}")
