"""All three kinds (and schedules, results) round-trip exactly through files."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosched.errors import InputError
from robosched.io import (
    FORMAT_VERSION,
    load_problem,
    load_schedule,
    problem_to_dict,
    save_problem,
    save_result,
    write_json,
)
from robosched.problems import (
    Assignment,
    CoalitionProblem,
    CoalitionRobot,
    CoalitionTask,
    Event,
    Job,
    Move,
    MoveConflict,
    Operation,
    OperationRun,
    Proximity,
    RobotFailure,
    Schedule,
    Station,
    STNEdge,
    TemporalProblem,
    TemporalTask,
    TransportProblem,
    TransportRobot,
    Wait,
    Zone,
)
from robosched.result import Result, Status, TracePoint

REPO = Path(__file__).resolve().parents[1]
SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
names = st.text(alphabet="abcdefXYZ-_019 ", min_size=1, max_size=8)
coords = st.one_of(st.integers(-5, 5).map(float), st.floats(-100, 100, allow_nan=False, allow_infinity=False))


@st.composite
def temporal_problems(draw: st.DrawFn) -> TemporalProblem:
    robots = [f"r{i}" for i in range(draw(st.integers(1, 4)))]
    n = draw(st.integers(1, 6))
    tasks = []
    for i in range(n):
        able = draw(st.lists(st.sampled_from(robots), min_size=1, unique=True))
        durations = {r: draw(st.integers(0, 20)) for r in able}
        release = draw(st.none() | st.integers(0, 10))
        slack = draw(st.none() | st.integers(0, 30))
        deadline = None if slack is None else (release or 0) + min(durations.values()) + slack
        location = draw(st.none() | st.tuples(coords, coords))
        tasks.append(TemporalTask(f"t{i}", durations, deadline, release, location))
    ids = [t.id for t in tasks]
    pairs = [(a, b) for i, a in enumerate(ids) for b in ids[i + 1 :]]
    waits = [Wait(a, b, draw(st.integers(0, 10))) for a, b in draw(st.lists(st.sampled_from(pairs), unique=True, max_size=4))] if pairs else []
    events = [Event(None)] + [Event(t, p) for t in ids for p in ("start", "finish")]  # type: ignore[arg-type]
    edges = [STNEdge(draw(st.sampled_from(events)), draw(st.sampled_from(events)), draw(st.integers(-20, 20))) for _ in range(draw(st.integers(0, 3)))]
    prox = draw(st.none() | st.builds(Proximity, st.floats(0, 5, allow_nan=False), st.sampled_from(["manhattan", "euclidean", "chebyshev"])))
    return TemporalProblem(tuple(robots), tuple(tasks), tuple(waits), tuple(edges), prox, draw(names))


@st.composite
def coalition_problems(draw: st.DrawFn) -> CoalitionProblem:
    caps = [f"c{i}" for i in range(draw(st.integers(1, 3)))]
    robots = [
        CoalitionRobot(f"R{i}", frozenset(draw(st.lists(st.sampled_from(caps), unique=True))), draw(st.integers(0, 20)))
        for i in range(draw(st.integers(1, 4)))
    ]
    tasks = []
    for i in range(draw(st.integers(1, 6))):
        doer = draw(st.sampled_from(robots))  # a task its robot can do alone: always feasible
        need = frozenset(draw(st.lists(st.sampled_from(sorted(doer.capabilities)), unique=True))) if doer.capabilities else frozenset()
        tasks.append(CoalitionTask(f"T{i}", draw(st.integers(0, 10)), need, draw(st.integers(0, doer.payload))))
    ids = [t.id for t in tasks]
    pairs = [(a, b) for i, a in enumerate(ids) for b in ids[i + 1 :]]
    precedence = draw(st.lists(st.sampled_from(pairs), unique=True, max_size=4)) if pairs else []
    failures = [RobotFailure(r.id, draw(st.integers(0, 50))) for r in robots if draw(st.booleans())]
    return CoalitionProblem(
        tuple(caps),
        tuple(robots),
        tuple(tasks),
        tuple(precedence),
        draw(st.integers(1, 3)),
        tuple(failures),
        draw(st.sampled_from(["makespan", "resource_cost", "weighted"])),
        # a weight the exact models can scale to an integer (at most 6 decimals, README "Supported magnitudes")
        draw(st.integers(0, 10**7).map(lambda k: k / 10**6) | st.integers(0, 3)),
        draw(names),
    )


@st.composite
def transport_problems(draw: st.DrawFn) -> TransportProblem:
    machines = [Station(f"M{i}", "machine", None, draw(st.integers(0, 5))) for i in range(draw(st.integers(1, 3)))]
    others = [Station("IN", "tray"), Station("OUT", "tray", draw(st.none() | st.integers(1, 3)))]
    buffers = [Station(f"B{i}", "buffer", draw(st.integers(1, 3))) for i in range(draw(st.integers(0, 2)))]
    stations = others[:1] + machines + buffers + others[1:]
    ids = [s.id for s in stations]
    mids = [m.id for m in machines]
    with_robots = draw(st.booleans())
    ret = draw(st.booleans())
    jobs = []
    for j in range(draw(st.integers(1, 4))):
        ops = tuple(
            Operation(tuple(draw(st.lists(st.sampled_from(mids), min_size=1, unique=True))), draw(st.integers(0, 30)))
            for _ in range(draw(st.integers(1, 3)))
        )
        start = "IN" if with_robots or draw(st.booleans()) else None
        end = "OUT" if (with_robots and ret) or draw(st.booleans()) else None
        jobs.append(Job(f"J{j}", ops, start, end))
    n = len(stations)
    robots, loaded, empty = (), (), ()
    if with_robots:
        robots = tuple(TransportRobot(f"U{i}", draw(st.sampled_from(ids))) for i in range(draw(st.integers(1, 2))))
        matrix = st.lists(st.lists(st.integers(0, 20), min_size=n, max_size=n), min_size=n, max_size=n)
        loaded, empty = draw(matrix), draw(matrix)
    zones = tuple(Zone(f"z{i}", frozenset(draw(st.lists(st.sampled_from(ids), unique=True)))) for i in range(draw(st.integers(0, 2))))
    move = st.tuples(st.sampled_from(ids), st.sampled_from(ids))
    conflicts = tuple(MoveConflict(draw(move), draw(move)) for _ in range(draw(st.integers(0, 2))))
    return TransportProblem(
        tuple(stations), tuple(jobs), robots, loaded, empty, draw(st.booleans()), ret if with_robots else False, zones, conflicts, draw(names)
    )


def _roundtrip(problem: object, path: Path) -> None:
    save_problem(problem, path)  # type: ignore[arg-type]
    text = path.read_text()
    data = json.loads(text)
    assert data["kind"] == problem.kind and data["format_version"] == FORMAT_VERSION  # type: ignore[attr-defined]
    back = load_problem(path)
    assert back == problem
    assert problem_to_dict(back) == problem_to_dict(problem)  # type: ignore[arg-type]
    save_problem(back, path)
    assert path.read_text() == text  # byte-identical on the second trip


@SETTINGS
@given(problem=temporal_problems())
def test_temporal_roundtrip(problem: TemporalProblem, tmp_path: Path) -> None:
    _roundtrip(problem, tmp_path / "t.json")


@SETTINGS
@given(problem=coalition_problems())
def test_coalition_roundtrip(problem: CoalitionProblem, tmp_path: Path) -> None:
    _roundtrip(problem, tmp_path / "c.json")


@SETTINGS
@given(problem=transport_problems())
def test_transport_roundtrip(problem: TransportProblem, tmp_path: Path) -> None:
    _roundtrip(problem, tmp_path / "x.json")


@pytest.mark.parametrize("path", sorted((REPO / "instances").glob("*/*.json")), ids=lambda p: p.name)
def test_bundled_instances_roundtrip(path: Path, tmp_path: Path) -> None:
    problem = load_problem(path)
    assert path.parent.name == problem.kind
    _roundtrip(problem, tmp_path / path.name)
    assert json.loads(path.read_text()) == problem_to_dict(problem)  # the shipped file is canonical


def test_homogeneous_durations_shorthand(tmp_path: Path) -> None:
    f = tmp_path / "h.json"
    write_json(f, {"kind": "temporal", "robots": ["a", "b"], "tasks": [{"id": "1", "durations": 3}]})
    p = load_problem(f)
    assert isinstance(p, TemporalProblem) and dict(p.task("1").durations) == {"a": 3, "b": 3}


schedules = st.builds(
    Schedule,
    st.lists(st.builds(Assignment, names, st.lists(names, max_size=3).map(tuple), st.integers(0, 99), st.integers(0, 99)), max_size=4),
    st.lists(st.builds(OperationRun, names, st.integers(0, 5), names, st.integers(0, 99), st.integers(0, 99)), max_size=3),
    st.lists(st.builds(Move, names, names, names, names, st.integers(0, 99), st.integers(0, 99)), max_size=3),
    st.dictionaries(st.sampled_from(["seed", "note"]), st.integers(0, 9) | names, max_size=2),
)


@SETTINGS
@given(schedule=schedules)
def test_schedule_roundtrip(schedule: Schedule, tmp_path: Path) -> None:
    f = tmp_path / "s.json"
    write_json(f, schedule.to_dict())
    back, result = load_schedule(f)
    assert result is None and back == schedule


@SETTINGS
@given(
    schedule=st.none() | schedules,
    status=st.sampled_from(list(Status)),
    objective=st.none() | st.integers(0, 500).map(float),
    bound=st.none() | st.integers(0, 500).map(float),
    trace=st.lists(st.builds(TracePoint, st.floats(0, 10, allow_nan=False), st.none() | st.floats(0, 99, allow_nan=False), st.none() | st.integers(0, 9).map(float), names), max_size=3),
)
def test_result_roundtrip(schedule: Schedule | None, status: Status, objective: float | None, bound: float | None, trace: list[TracePoint], tmp_path: Path) -> None:
    r = Result("cpsat", status, "temporal", "x", objective, bound, 1.25, schedule, "OPTIMAL", "msg", tuple(trace), {"makespan": 3})
    f = tmp_path / "r.json"
    save_result(r, f)
    data = json.loads(f.read_text())
    for key in ("instance", "kind", "method", "status", "objective", "bound", "gap", "runtime_s", "schedule"):
        assert key in data  # the result contract of DESIGN.md
    sched, back = load_schedule(f)
    assert back == r and sched == schedule


def test_unknown_kind_and_version(tmp_path: Path) -> None:
    f = tmp_path / "k.json"
    write_json(f, {"kind": "factory", "robots": []})
    with pytest.raises(InputError) as err:
        load_problem(f)
    assert err.value.field == "kind" and err.value.file == str(f)
    write_json(f, {"kind": "temporal", "format_version": 99, "robots": ["a"], "tasks": [{"id": "1", "durations": 1}]})
    with pytest.raises(InputError) as err:
        load_problem(f)
    assert err.value.field == "format_version"
