"""Disruptions in the problem kinds: temporal robot failures, coalition task releases.

Why these tests: execution simulation checks an executed schedule against the realised
instance with the kind's own validator, so both fields must parse, round-trip, be
refused when wrong (naming the field), be caught by the validator, and be honoured by
every registered method of the kind (or refused clearly). The exact models must agree
on the optimum with the field present, and an instance the field makes impossible must
come out ``infeasible``, never as a crash or an invalid schedule.
"""

from __future__ import annotations

import random
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosched.adapt import adapt, with_failure
from robosched.errors import InputError
from robosched.generators import generate
from robosched.io import problem_from_dict
from robosched.problems import (
    Assignment,
    CoalitionProblem,
    CoalitionRobot,
    CoalitionTask,
    RobotFailure,
    Schedule,
    TemporalProblem,
    TemporalTask,
)
from robosched.result import Status
from robosched.solve import methods_for, solve
from robosched.validate import validate

EXACT = ("cpsat", "milp")
SHORT = 3.0  # seconds per solve: the instances here are small


# --------------------------------------------------------------------------- instances


def three_tasks(fail_at: int | None = 2) -> TemporalProblem:
    """Robot A does a task in 2, B in 4. Without a failure A takes two tasks (makespan 4);
    A failing at 2 can end only one, so B does two: makespan 8."""
    tasks = [TemporalTask(t, {"A": 2, "B": 4}) for t in ("t1", "t2", "t3")]
    failures = () if fail_at is None else (RobotFailure("A", fail_at),)
    return TemporalProblem(("A", "B"), tuple(tasks), proximity=None, name="three", failures=failures)


def released_pair() -> CoalitionProblem:
    """One robot; T1 (2 long) arrives at 3, T2 (1 long) at 0: T2 at 0-1, T1 at 3-5, makespan 5."""
    return CoalitionProblem(
        capabilities=("a",),
        robots=(CoalitionRobot("R1", frozenset({"a"}), 5),),
        tasks=(CoalitionTask("T1", 2, frozenset({"a"}), 1, release=3), CoalitionTask("T2", 1, frozenset({"a"}), 1)),
        objective="makespan",
        name="released",
    )


def small_temporal_with_failure() -> tuple[TemporalProblem, int]:
    """A generated small instance and a failure of its first robot at half CP-SAT's optimum."""
    p = generate("temporal", "small", 1, seed=0)[0]
    ms = int(solve(p, "cpsat", time_limit=SHORT).objective)
    return replace(p, failures=(RobotFailure(p.robots[0], ms // 2),)), ms


def tiny_coalition_with_releases(seed: int = 0) -> CoalitionProblem:
    c = generate("coalition", "tiny", 1, seed=seed)[0]
    tasks = list(c.tasks)
    tasks[0] = replace(tasks[0], release=5)
    tasks[-1] = replace(tasks[-1], release=3)
    return replace(c, tasks=tuple(tasks))


# --------------------------------------------------------------------------- parse


def test_temporal_failures_round_trip() -> None:
    p = three_tasks()
    d = p.to_dict()
    assert d["failures"] == [{"robot": "A", "time": 2}]
    back = problem_from_dict(d)
    assert back == p and back.failure_time("A") == 2 and back.failure_time("B") is None
    # absent field: nothing written, nothing failing (files without failures stay as they were)
    plain = three_tasks(None)
    assert "failures" not in plain.to_dict()
    assert problem_from_dict(plain.to_dict()).failures == ()


def test_temporal_positional_construction_keeps_working() -> None:
    p = three_tasks(None)
    q = TemporalProblem(p.robots, p.tasks, p.waits, p.stn_edges, p.proximity, p.name)
    assert q == p and q.failures == ()


def test_coalition_release_round_trip() -> None:
    c = released_pair()
    d = c.to_dict()
    assert d["tasks"][0]["release"] == 3
    assert "release" not in d["tasks"][1]  # written only when nonzero
    assert problem_from_dict(d) == c
    d["tasks"][1]["release"] = None  # null means none
    assert problem_from_dict(d).task("T2").release == 0


def _temporal_dict(**extra: object) -> dict:
    d = three_tasks(None).to_dict()
    d.update(extra)
    return d


@pytest.mark.parametrize(
    ("failures", "field"),
    [
        ([{"robot": "Z", "time": 4}], "failures[0].robot"),
        ([{"robot": "A", "time": -1}], "failures[0].time"),
        ([{"robot": "A", "time": 2.5}], "failures[0].time"),
        ([{"robot": "A", "time": 2}, {"robot": "A", "time": 5}], "failures[1].robot"),
        ([{"robot": "A", "tiem": 2}], "failures[0].tiem"),
        ([{"time": 2}], "failures[0].robot"),
        ("A@2", "failures"),
    ],
)
def test_temporal_bad_failures_name_the_field(failures: object, field: str) -> None:
    with pytest.raises(InputError) as err:
        problem_from_dict(_temporal_dict(failures=failures))
    assert err.value.field == field


def test_temporal_misspelt_failures_key_is_refused() -> None:
    with pytest.raises(InputError) as err:
        problem_from_dict(_temporal_dict(failure=[{"robot": "A", "time": 2}]))
    assert err.value.field == "failure" and "failures" in err.value.message


@pytest.mark.parametrize(
    ("key", "value", "field"),
    [
        ("relase", 3, "tasks[0].relase"),
        ("release", -1, "tasks[0].release"),
        ("release", "3", "tasks[0].release"),
        ("release", True, "tasks[0].release"),
    ],
)
def test_coalition_bad_release_names_the_field(key: str, value: object, field: str) -> None:
    d = released_pair().to_dict()
    d["tasks"][0].pop("release")
    d["tasks"][0][key] = value
    with pytest.raises(InputError) as err:
        problem_from_dict(d)
    assert err.value.field == field
    if key == "relase":
        assert "release" in err.value.message  # the hint names the right spelling


# --------------------------------------------------------------------------- validators


def test_temporal_validator_catches_work_after_failure() -> None:
    p = three_tasks()
    ok = Schedule((Assignment("t1", ("A",), 0, 2), Assignment("t2", ("B",), 0, 4), Assignment("t3", ("B",), 4, 8)))
    assert validate(p, ok) == []  # ending exactly at the failure is fine
    bad = Schedule((Assignment("t1", ("A",), 0, 2), Assignment("t2", ("A",), 2, 4), Assignment("t3", ("B",), 0, 4)))
    found = validate(p, bad)
    assert [(v.constraint, v.ids) for v in found] == [("failure", ("A", "t2"))]
    assert validate(three_tasks(None), bad) == []
    # one violation per task that breaks it
    worse = Schedule((Assignment("t1", ("A",), 1, 3), Assignment("t2", ("A",), 3, 5), Assignment("t3", ("B",), 0, 4)))
    assert sorted(v.ids for v in validate(p, worse) if v.constraint == "failure") == [("A", "t1"), ("A", "t2")]


def test_coalition_validator_catches_start_before_release() -> None:
    c = released_pair()
    ok = Schedule((Assignment("T2", ("R1",), 0, 1), Assignment("T1", ("R1",), 3, 5)))
    assert validate(c, ok) == []
    early = Schedule((Assignment("T2", ("R1",), 0, 1), Assignment("T1", ("R1",), 1, 3)))
    assert [(v.constraint, v.ids) for v in validate(c, early)] == [("release", ("T1",))]


# --------------------------------------------------------------------------- methods


def test_every_temporal_method_honours_failures_on_hand_instance() -> None:
    p = three_tasks()
    for method in methods_for("temporal"):
        r = solve(p, method, time_limit=SHORT)
        assert r.status.has_schedule, (method, r.status, r.message)
        assert validate(p, r.schedule) == [], method
        assert r.objective >= 8, method
        if method in EXACT:
            assert r.status is Status.OPTIMAL and r.objective == 8, method
    assert solve(three_tasks(None), "cpsat", time_limit=SHORT).objective == 4


def test_every_temporal_method_honours_failures_on_generated_instance() -> None:
    pf, ms = small_temporal_with_failure()
    fail = pf.failures[0]
    objectives = {}
    for method in methods_for("temporal"):
        r = solve(pf, method, time_limit=SHORT)
        assert r.status is not Status.INFEASIBLE, (method, r.message)
        if r.schedule is not None:
            assert validate(pf, r.schedule) == [], method
            assert all(a.end <= fail.time for a in r.schedule.assignments if a.robots == (fail.robot,)), method
            objectives[method] = r.objective
    assert "cpsat" in objectives and objectives["cpsat"] >= ms


def test_every_coalition_method_honours_releases() -> None:
    c = released_pair()
    for method in methods_for("coalition"):
        r = solve(c, method, time_limit=SHORT)
        assert r.status.has_schedule, (method, r.message)
        assert validate(c, r.schedule) == [], method
        assert r.objective == 5, method
    g = tiny_coalition_with_releases()
    for method in methods_for("coalition"):
        r = solve(g, method, time_limit=SHORT)
        assert r.status.has_schedule, (method, r.message)
        assert validate(g, r.schedule) == [], method
        assert r.schedule.by_task()[g.tasks[0].id].start >= 5


def test_releases_with_failures_and_precedence() -> None:
    """Releases meet the coalition kind's other fields: a failing robot and precedence."""
    c = generate("coalition", "tiny", 1, seed=1)[0]  # precedence T2 -> T5
    tasks = [replace(t, release=(i % 3) * 2) for i, t in enumerate(c.tasks)]
    g = replace(c, tasks=tuple(tasks), failures=(RobotFailure(c.robots[0].id, 6),))
    assert g.precedence
    values = {}
    for method in methods_for("coalition"):
        r = solve(g, method, time_limit=SHORT)
        if r.schedule is not None:
            assert validate(g, r.schedule) == [], method
        if method in EXACT:
            assert r.status is Status.OPTIMAL, (method, r.message)
            values[method] = r.objective
    assert values["cpsat"] == pytest.approx(values["milp"])


def test_failures_that_leave_a_task_no_robot_are_infeasible_for_every_method() -> None:
    p = three_tasks()
    impossible = replace(p, failures=(RobotFailure("A", 1), RobotFailure("B", 3)))
    for method in methods_for("temporal"):
        r = solve(impossible, method, time_limit=SHORT)
        assert r.status is Status.INFEASIBLE, (method, r.status, r.message)
        assert "fails" in r.message, method


def test_failures_infeasible_by_capacity_are_proved_by_the_exact_models() -> None:
    """Each robot can end each task in time, but not all of them: only a search proves it."""
    p = three_tasks()
    tight = replace(p, failures=(RobotFailure("A", 2), RobotFailure("B", 4)))
    for method in EXACT:
        r = solve(tight, method, time_limit=SHORT)
        assert r.status is Status.INFEASIBLE, (method, r.message)
    for method in set(methods_for("temporal")) - set(EXACT):
        r = solve(tight, method, time_limit=SHORT)
        assert r.status in (Status.INFEASIBLE, Status.UNKNOWN), (method, r.status)


def test_release_after_every_failure_is_infeasible_for_every_method() -> None:
    c = released_pair()
    late = replace(c, failures=(RobotFailure("R1", 4),))  # T1 arrives at 3 and needs 2
    for method in methods_for("coalition"):
        r = solve(late, method, time_limit=SHORT)
        assert r.status is Status.INFEASIBLE, (method, r.status, r.message)
        assert "T1" in r.message, method


@pytest.mark.parametrize("method", ["cpsat", "milp", "greedy", "dbgm"])
def test_failure_adaptation_keeps_releases(method: str) -> None:
    """``replan_state`` (through ``adapt``): the re-plan never starts a task before it arrives."""
    g = tiny_coalition_with_releases()
    plan = solve(g, "cpsat", time_limit=SHORT).schedule
    busy = [a for a in plan.assignments if a.start > 0]
    failure = RobotFailure(busy[0].robots[0], busy[0].start)
    r = adapt(g, plan, failure, method=method, time_limit=SHORT)
    assert r.status.has_schedule, (method, r.message)
    assert validate(with_failure(g, failure), r.schedule) == []


# --------------------------------------------------------------------------- properties


@st.composite
def temporal_instances(draw: st.DrawFn) -> TemporalProblem:
    robots = ("A", "B", "C")[: draw(st.integers(2, 3))]
    tasks = []
    for i in range(draw(st.integers(2, 5))):
        able = draw(st.lists(st.sampled_from(robots), min_size=1, max_size=len(robots), unique=True))
        tasks.append(TemporalTask(f"t{i}", {r: draw(st.integers(1, 5)) for r in able},
                                  release=draw(st.one_of(st.none(), st.integers(0, 4)))))
    failed = draw(st.lists(st.sampled_from(robots), max_size=len(robots) - 1, unique=True))
    failures = tuple(RobotFailure(r, draw(st.integers(0, 12))) for r in failed)
    return TemporalProblem(robots, tuple(tasks), proximity=None, name="drawn", failures=failures)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(temporal_instances())
def test_exact_temporal_models_agree_with_failures(p: TemporalProblem) -> None:
    a, b = (solve(p, m, time_limit=SHORT) for m in EXACT)
    assert a.status is b.status and a.status in (Status.OPTIMAL, Status.INFEASIBLE), (a.message, b.message)
    if a.status is Status.OPTIMAL:
        assert a.objective == b.objective
        for method in ("edf", "priority"):
            h = solve(p, method, time_limit=SHORT)
            if h.schedule is not None:
                assert validate(p, h.schedule) == [] and h.objective >= a.objective


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 50), st.lists(st.integers(0, 8), min_size=6, max_size=6))
def test_exact_coalition_models_agree_with_releases(seed: int, releases: list[int]) -> None:
    c = generate("coalition", "tiny", 1, seed=seed)[0]
    g = replace(c, tasks=tuple(replace(t, release=r) for t, r in zip(c.tasks, releases, strict=False)))
    a, b = (solve(g, m, time_limit=SHORT) for m in EXACT)
    assert a.status is b.status, (a.message, b.message)
    if a.status is Status.OPTIMAL:
        assert a.objective == pytest.approx(b.objective)
        for method in ("grp", "priority", "rand"):
            h = solve(g, method, time_limit=SHORT)
            if h.schedule is not None:
                assert validate(g, h.schedule) == [] and h.objective >= a.objective - 1e-9


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(temporal_instances(), st.randoms(use_true_random=False))
def test_gnn_state_offers_exactly_the_appends_that_end_before_failure(p: TemporalProblem, rnd: random.Random) -> None:
    """The GNN state's validity test is exact with failures: without the lookahead (and with
    no waits, so every unscheduled task is ready), a pair is offered iff appending it keeps
    the STN consistent, failure edge included; a random walk over offered pairs checks every
    state on the way."""
    from robosched.learning.temporal.state import ScheduleState

    state = ScheduleState(p, lookahead=False)
    if not state.consistent:
        return
    while not state.done:
        mask = state.valid_mask()
        for t in np.flatnonzero(state.robot_of < 0):
            for j in np.flatnonzero(state.can[t]):
                trial = state.copy()
                try:
                    trial.commit(int(t), int(j))
                    ok = True
                except ValueError:
                    ok = False
                assert ok == bool(mask[t, j]), (p.task_ids[t], state.robots[j])
        offered = np.argwhere(mask)
        if not len(offered):
            return
        t, j = offered[rnd.randrange(len(offered))]
        state.commit(int(t), int(j))
    assert validate(p, state.schedule()) == []
