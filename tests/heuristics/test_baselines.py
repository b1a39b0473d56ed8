"""Heuristic baselines of every kind: valid schedules or explicit failures, never better
than a proven optimum, deadlock-free transport dispatching, reasons on failure."""

from __future__ import annotations

import importlib.util
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosched.errors import InputError
from robosched.generators import generate
from robosched.generators.temporal import sample
from robosched.heuristics.temporal_list import lower_bound as temporal_lower_bound
from robosched.heuristics.transport_dispatch import lower_bound as transport_lower_bound
from robosched.problems.coalition import CoalitionProblem, CoalitionRobot, CoalitionTask, RobotFailure
from robosched.problems.temporal import Event, Proximity, STNEdge, TemporalProblem, TemporalTask, Wait
from robosched.problems.transport import Job, MoveConflict, Operation, Station, TransportProblem, TransportRobot, Zone
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import objective_value, validate
from tests.helpers.transport_zero import buffer_swap, revisit

BENCH = Path(__file__).resolve().parents[2] / ".." / "shared" / "benchmarks"
TEMPORAL = [
    ("edf", {}),
    ("tercio", {"max_iterations": 5}),
    ("priority", {"rule": "est"}),
    ("priority", {"rule": "spt"}),
    ("priority", {"rule": "mwkr"}),
    ("priority", {"rule": "edd"}),
    ("edf", {"key": "finish"}),
]
COALITION = [("rand", {}), ("grp", {}), ("priority", {"rule": "cp"}), ("priority", {"rule": "spt"})]
TRANSPORT = [
    ("fifo", {}),
    ("priority", {"rule": "mwkr"}),
    ("priority", {"rule": "spt"}),
    ("priority", {"rule": "mor"}),
    ("priority", {"rule": "fdd_mwkr"}),
    ("priority", {"rule": "spt", "scheme": "active"}),
    ("fifo", {"scheme": "non-delay"}),
]
SETTINGS = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def check(problem, method: str, **options):
    """Run a heuristic; assert the result is a validated schedule or an explicit failure."""
    r = solve(problem, method, time_limit=5, threads=1, **options)
    if r.status is Status.FEASIBLE:
        assert r.schedule is not None
        assert validate(problem, r.schedule) == []
        assert r.objective == pytest.approx(objective_value(problem, r.schedule))
        assert r.bound is None or r.bound <= r.objective + 1e-9
        lb = cheap_bound(problem)
        assert lb is None or lb <= r.objective  # the bound a heuristic reports is valid
        assert len(r.trace) == 1 and r.trace[0].objective == r.objective
    elif r.status is Status.INFEASIBLE:  # only where the coalition presolve proves it
        from robosched.analysis.coalition import explain_infeasible

        assert isinstance(problem, CoalitionProblem) and r.message == explain_infeasible(problem)
        assert r.schedule is None and r.objective is None
    else:
        assert r.status is Status.UNKNOWN, r.status  # a heuristic never claims optimal
        assert r.schedule is None and r.objective is None
        assert r.message
    return r


def cheap_bound(problem) -> float | None:
    if isinstance(problem, TemporalProblem):
        return temporal_lower_bound(problem)
    if isinstance(problem, TransportProblem):
        return transport_lower_bound(problem)
    return None


def exact_available(kind: str) -> bool:
    return importlib.util.find_spec(f"robosched.formulations.cpsat.{kind}") is not None


# --------------------------------------------------------------------------- temporal
@pytest.mark.parametrize(("method", "options"), TEMPORAL)
def test_temporal_heuristics_on_generated_instances(method: str, options: dict) -> None:
    problems = generate("temporal", "small-r2", 4, seed=3) + generate("temporal", "small-r5", 4, seed=3)
    results = [check(p, method, **options) for p in problems]
    assert any(r.status is Status.FEASIBLE for r in results)


def test_tercio_solves_at_least_what_its_single_allocation_does() -> None:
    problems = generate("temporal", "small-r2", 5, seed=7)
    once = [check(p, "tercio", max_iterations=1) for p in problems]
    more = [check(p, "tercio", max_iterations=8) for p in problems]
    for a, b in zip(once, more):
        if a.status is Status.FEASIBLE:
            assert b.status is Status.FEASIBLE and b.objective <= a.objective
        assert b.metrics["iterations"] >= a.metrics["iterations"]


def tiny_temporal(seed: int) -> TemporalProblem:
    rng = np.random.default_rng(seed)
    return sample(rng, int(rng.integers(5, 8)), int(rng.integers(2, 4)), f"tiny-{seed}")


@pytest.mark.skipif(not exact_available("temporal"), reason="CP-SAT temporal model not written yet")
def test_temporal_heuristics_never_beat_a_proven_optimum() -> None:
    compared = 0
    for seed in range(6):
        p = tiny_temporal(seed)
        exact = solve(p, "cpsat", time_limit=10, threads=1)
        for method, options in TEMPORAL:
            r = check(p, method, **options)
            if exact.status is Status.INFEASIBLE:
                assert r.status is Status.UNKNOWN  # nobody finds a schedule of an infeasible instance
            if exact.status is Status.OPTIMAL and r.status is Status.FEASIBLE:
                assert r.objective >= exact.objective - 1e-9
                assert r.bound is None or r.bound <= exact.objective
                compared += 1
    assert compared > 0


def test_edf_reports_where_it_gets_stuck() -> None:
    # one robot, two tasks that must both finish by 5 but take 4 each: EDF cannot append the second.
    p = TemporalProblem(
        robots=("0",),
        tasks=(TemporalTask("a", {"0": 4}, deadline=5), TemporalTask("b", {"0": 4}, deadline=5)),
        proximity=None,
    )
    for method in ("edf", "priority", "tercio"):
        r = check(p, method)
        assert r.status is Status.UNKNOWN
    r = solve(p, "edf")
    assert "stuck after 1 of 2 tasks" in r.message and "deadline of" in r.message


def test_temporal_ordering_respects_waits_and_proximity() -> None:
    p = TemporalProblem(
        robots=("0", "1"),
        tasks=(
            TemporalTask("a", {"0": 3, "1": 3}, location=(1, 1)),
            TemporalTask("b", {"0": 2, "1": 2}, location=(1, 2)),  # next to a: no overlap
            TemporalTask("c", {"0": 2, "1": 2}, location=(3, 3)),
        ),
        waits=(Wait("a", "c", 4),),
        proximity=Proximity(1.0),
    )
    for method, options in TEMPORAL:
        r = check(p, method, **options)
        assert r.status is Status.FEASIBLE
        rows = r.schedule.by_task()
        assert rows["c"].start >= rows["a"].end + 4
        assert rows["a"].end <= rows["b"].start or rows["b"].end <= rows["a"].start


def test_bad_rule_names_the_field() -> None:
    p = tiny_temporal(0)
    with pytest.raises(InputError, match="rule"):
        solve(p, "priority", rule="nope")
    with pytest.raises(InputError, match="key"):
        solve(p, "edf", key="nope")
    with pytest.raises(InputError, match="max_iterations"):
        solve(p, "tercio", max_iterations=0)
    for kind, method in [("coalition", "priority"), ("transport", "priority")]:
        with pytest.raises(InputError, match="rule"):
            solve(generate(kind, "tiny", 1)[0], method, rule="nope")


@st.composite
def temporal_problems(draw) -> TemporalProblem:
    n = draw(st.integers(1, 7))
    robots = tuple(str(r) for r in range(draw(st.integers(1, 3))))
    tasks = []
    for i in range(n):
        able = draw(st.lists(st.sampled_from(robots), min_size=1, max_size=len(robots), unique=True))
        durations = {r: draw(st.integers(0, 6)) for r in able}
        release = draw(st.none() | st.integers(0, 5))
        deadline = draw(st.none() | st.integers((release or 0) + min(durations.values()), 30))
        loc = draw(st.none() | st.tuples(st.integers(1, 3), st.integers(1, 3)))
        tasks.append(TemporalTask(str(i), durations, deadline=deadline, release=release, location=loc))
    waits = []
    for i in range(n):
        for j in range(i + 1, n):
            if draw(st.integers(0, 5)) == 0:
                waits.append(Wait(str(i), str(j), draw(st.integers(0, 5))))
    events = [Event(None)] + [Event(str(i), pt) for i in range(n) for pt in ("start", "finish")]
    edges = draw(
        st.lists(st.builds(STNEdge, st.sampled_from(events), st.sampled_from(events), st.integers(-5, 15)), max_size=2)
    )
    return TemporalProblem(
        robots=robots, tasks=tuple(tasks), waits=tuple(waits), stn_edges=tuple(edges), proximity=Proximity(1.0)
    )


@SETTINGS
@given(temporal_problems())
def test_temporal_property_valid_or_explicit_failure(p: TemporalProblem) -> None:
    for method, options in TEMPORAL:
        check(p, method, **options)


# --------------------------------------------------------------------------- coalition
@pytest.mark.parametrize(("method", "options"), COALITION)
def test_coalition_heuristics_on_generated_instances(method: str, options: dict) -> None:
    problems = generate("coalition", "6r-18t", 3, seed=1) + generate("coalition", "failure", 2, seed=1)
    for p in problems:
        assert check(p, method, **options).status is Status.FEASIBLE


def test_rand_is_reproducible_and_seed_dependent() -> None:
    p = generate("coalition", "6r-18t", 1, seed=4)[0]
    a, b = solve(p, "rand", seed=1), solve(p, "rand", seed=1)
    assert a.schedule == b.schedule
    others = {solve(p, "rand", seed=s).schedule.assignments for s in range(2, 8)}
    assert len(others | {a.schedule.assignments}) > 1


def test_grp_uses_the_least_payload_team() -> None:
    p = CoalitionProblem(
        capabilities=("move",),
        robots=(CoalitionRobot("big", {"move"}, 20), CoalitionRobot("small", {"move"}, 6)),
        tasks=(CoalitionTask("t", 3, {"move"}, payload=5),),
    )
    assert solve(p, "grp").schedule.assignments[0].robots == ("small",)
    assert solve(p, "priority").schedule.assignments[0].robots == ("small",)


@pytest.mark.skipif(not exact_available("coalition"), reason="CP-SAT coalition model not written yet")
def test_coalition_heuristics_never_beat_a_proven_optimum() -> None:
    compared = 0
    for p in generate("coalition", "tiny", 4, seed=2):
        exact = solve(p, "cpsat", time_limit=10, threads=1)
        for method, options in COALITION:
            r = check(p, method, **options)
            if exact.status is Status.OPTIMAL:
                assert r.objective >= exact.objective - 1e-6
                compared += 1
    assert compared > 0


def test_coalition_failure_too_early_is_reported() -> None:
    p = CoalitionProblem(
        capabilities=("lift",),
        robots=(CoalitionRobot("r1", {"lift"}, 10), CoalitionRobot("r2", {"lift"}, 10)),
        tasks=(CoalitionTask("a", 4, {"lift"}, payload=15), CoalitionTask("b", 4, {"lift"}, payload=5)),
        precedence=(("b", "a"),),
        failures=(RobotFailure("r2", 6),),  # a needs both robots from time 4 to 8
    )
    for method, _ in COALITION:
        r = check(p, method)
        assert r.status is Status.INFEASIBLE  # proven by the presolve reason, not a dead end
        assert "'a'" in r.message and "fails" in r.message


@st.composite
def coalition_problems(draw) -> CoalitionProblem:
    caps = ("a", "b")
    robots = []
    for i in range(draw(st.integers(1, 4))):
        rc = draw(st.sets(st.sampled_from(caps), min_size=1))
        robots.append(CoalitionRobot(f"r{i}", rc, draw(st.integers(1, 10))))
    max_team = draw(st.integers(1, 3))
    tasks = []
    for i in range(draw(st.integers(1, 6))):
        members = draw(st.lists(st.sampled_from(robots), min_size=1, max_size=max_team, unique_by=lambda r: r.id))
        need_caps = draw(st.sets(st.sampled_from(sorted(set().union(*(m.capabilities for m in members))))))
        need = draw(st.integers(0, sum(m.payload for m in members)))
        tasks.append(CoalitionTask(f"t{i}", draw(st.integers(0, 6)), need_caps, need))
    ids = [t.id for t in tasks]
    prec = [(ids[i], ids[j]) for i in range(len(ids)) for j in range(i + 1, len(ids)) if draw(st.booleans())]
    fails = []
    if draw(st.booleans()):
        fails.append(RobotFailure(draw(st.sampled_from(robots)).id, draw(st.integers(0, 20))))
    return CoalitionProblem(caps, robots, tasks, prec, max_team_size=max_team, failures=fails)  # it makes the tuples


@SETTINGS
@given(coalition_problems())
def test_coalition_property_valid_or_explicit_failure(p: CoalitionProblem) -> None:
    results = [check(p, method, **options) for method, options in COALITION]
    if not p.failures:  # without failures a list scheduler always finishes
        assert all(r.status is Status.FEASIBLE for r in results)


# --------------------------------------------------------------------------- transport
@pytest.mark.parametrize(("method", "options"), TRANSPORT)
def test_transport_heuristics_on_generated_instances(method: str, options: dict) -> None:
    problems = generate("transport", "tiny", 4, seed=0) + generate("transport", "ifac-random", 3, seed=0)
    for p in problems:
        assert check(p, method, **options).status is Status.FEASIBLE


def without_buffers(p: TransportProblem) -> TransportProblem:
    """The instance without its buffers (the exact models prove optima only without them)."""
    keep = [i for i, s in enumerate(p.stations) if s.kind != "buffer"]

    def sub(m: tuple[tuple[int, ...], ...]) -> tuple[tuple[int, ...], ...]:
        return tuple(tuple(m[a][b] for b in keep) for a in keep)

    return replace(p, stations=tuple(p.stations[i] for i in keep), loaded=sub(p.loaded), empty=sub(p.empty))


@pytest.mark.skipif(not exact_available("transport"), reason="CP-SAT transport model not written yet")
def test_transport_heuristics_never_beat_a_proven_optimum() -> None:
    compared = 0
    for p in map(without_buffers, generate("transport", "tiny", 3, seed=5)):
        exact = solve(p, "cpsat", time_limit=10, threads=1)
        for method, options in TRANSPORT:
            r = check(p, method, **options)
            if exact.status is Status.OPTIMAL:
                assert r.objective >= exact.objective
                assert transport_lower_bound(p) <= exact.objective
                compared += 1
            if exact.bound is not None:
                assert r.objective >= exact.bound - 1e-9
    assert compared > 0


def test_blocking_cross_routes_do_not_deadlock() -> None:
    # J1 goes M1 -> M2 and J2 M2 -> M1, no buffer: taking both onto their first machine deadlocks.
    stations = (Station("IN", "tray"), Station("M1"), Station("M2"), Station("OUT", "tray"))
    travel = tuple(tuple(0 if a == b else 2 for b in range(4)) for a in range(4))
    p = TransportProblem(
        stations=stations,
        jobs=(
            Job("J1", (Operation(("M1",), 5), Operation(("M2",), 5)), "IN", "OUT"),
            Job("J2", (Operation(("M2",), 5), Operation(("M1",), 5)), "IN", "OUT"),
        ),
        robots=(TransportRobot("U1", "IN"), TransportRobot("U2", "OUT")),
        loaded=travel,
        empty=travel,
        blocking=True,
        return_to_end=True,
    )
    for method, options in TRANSPORT:
        assert check(p, method, **options).status is Status.FEASIBLE
    with_buffer = TransportProblem(
        stations=(*stations, Station("B", "buffer", capacity=1)),
        jobs=p.jobs,
        robots=p.robots,
        blocking=True,
        return_to_end=True,
        loaded=tuple(tuple(0 if a == b else 2 for b in range(5)) for a in range(5)),
        empty=tuple(tuple(0 if a == b else 2 for b in range(5)) for a in range(5)),
    )
    r = check(with_buffer, "fifo")
    assert r.status is Status.FEASIBLE


@pytest.mark.parametrize("blocking", [False, True])
def test_zero_length_revisits_of_a_machine_give_valid_schedules(blocking: bool) -> None:
    # J1 leaves M0 and comes back at time 0 while J2 starts there (found by the property test)
    for method, options in TRANSPORT:
        assert check(revisit(blocking), method, **options).status is Status.FEASIBLE


def test_a_robot_never_swaps_jobs_at_a_full_buffer() -> None:
    # one gripper: it may not drop a job at B0 and take another away at that instant
    for method, options in TRANSPORT:
        assert check(buffer_swap(), method, **options).status is Status.FEASIBLE


def test_classic_job_shop_fifo_is_earliest_arrival_first() -> None:
    # two jobs need M1 first; J2 is listed first but J1 arrives at M1 earlier (J1 has no
    # earlier operation, J2 first spends 3 on M2).
    p = TransportProblem(
        stations=(Station("M1"), Station("M2")),
        jobs=(
            Job("J2", (Operation(("M2",), 3), Operation(("M1",), 4))),
            Job("J1", (Operation(("M1",), 5),)),
            Job("J3", (Operation(("M1",), 1),)),
        ),
    )
    r = check(p, "fifo")
    runs = {(o.job, o.operation): o for o in r.schedule.operations}
    assert runs[("J1", 0)].start == 0  # arrived at 0, first of the ties by instance order after J2's op
    assert runs[("J2", 1)].start >= runs[("J1", 0)].end or runs[("J2", 1)].start >= 3


JSSP_OPTIMA = {"ft06": 55, "ft10": 930, "ft20": 1165, "la01": 666, "la02": 655, "la03": 597, "la04": 590, "la05": 593}


@pytest.mark.skipif(not (BENCH / "jssp").is_dir(), reason="shared benchmarks absent (../shared/benchmarks)")
@pytest.mark.parametrize("blocking", [False, True])
def test_dispatching_real_job_shops_is_valid_and_above_the_optimum(blocking: bool) -> None:
    # blocking ft20 once deadlocked the dispatcher: its safety plan must match its own moves.
    from robosched.importers.jssp import read_jssp

    for name, optimum in JSSP_OPTIMA.items():
        p = replace(read_jssp(BENCH / "jssp" / f"{name}.txt"), blocking=blocking)
        for method, options in [*TRANSPORT, ("priority", {"rule": "lwkr"})]:
            r = check(p, method, **options)
            assert r.status is Status.FEASIBLE, (name, method, r.message)
            assert r.objective >= optimum  # blocking only removes schedules


@st.composite
def transport_problems(draw) -> TransportProblem:
    n_m = draw(st.integers(1, 3))
    n_b = draw(st.integers(0, 2))
    stations = [Station("IN", "tray"), Station("OUT", "tray")]
    stations += [Station(f"M{i}", "machine", setup=draw(st.integers(0, 2))) for i in range(n_m)]
    stations += [Station(f"B{i}", "buffer", capacity=draw(st.integers(1, 2))) for i in range(n_b)]
    machines = [s.id for s in stations if s.kind == "machine"]
    jobs = []
    for j in range(draw(st.integers(1, 5))):
        ops = [
            Operation(
                tuple(draw(st.lists(st.sampled_from(machines), min_size=1, max_size=2, unique=True))),
                draw(st.integers(0, 6)),
            )
            for _ in range(draw(st.integers(1, 4)))
        ]
        jobs.append(Job(f"J{j}", tuple(ops), "IN", "OUT"))
    n = len(stations)
    with_robots = draw(st.booleans())
    robots = (
        [
            TransportRobot(f"R{i}", draw(st.sampled_from([s.id for s in stations])))
            for i in range(draw(st.integers(1, 2)))
        ]
        if with_robots
        else []
    )
    mat = [[0 if a == b else draw(st.integers(0, 4)) for b in range(n)] for a in range(n)] if with_robots else []
    # An empty robot may drive faster or slower than a loaded one (and a route through
    # another station may be quicker than the direct one): draw its own matrix half the time.
    empty = mat
    if with_robots and draw(st.booleans()):
        empty = [[0 if a == b else draw(st.integers(0, 4)) for b in range(n)] for a in range(n)]
    ids = [s.id for s in stations]
    zones = [Zone("z", frozenset(draw(st.sets(st.sampled_from(ids), min_size=1))))] if draw(st.booleans()) else []
    conflicts = [MoveConflict(("M0", "IN"), ("IN", "M0"))] if draw(st.booleans()) else []
    return TransportProblem(
        stations=tuple(stations),
        jobs=tuple(jobs),
        robots=tuple(robots),
        loaded=tuple(map(tuple, mat)),
        empty=tuple(map(tuple, empty)),
        blocking=draw(st.booleans()),
        return_to_end=draw(st.booleans()),
        zones=tuple(zones),
        move_conflicts=tuple(conflicts),
    )


@SETTINGS
@given(transport_problems())
def test_transport_property_always_a_valid_schedule(p: TransportProblem) -> None:
    for method, options in TRANSPORT:
        r = check(p, method, **options)
        assert r.status is Status.FEASIBLE, r.message  # the dispatcher avoids deadlock by design
