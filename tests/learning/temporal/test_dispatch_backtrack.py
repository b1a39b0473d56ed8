"""The dispatcher's bounded backtracking after a dead end: it repairs a missed deadline,
keeps its bound on undone decisions and the time limit, and leaves greedy schedules alone."""

from __future__ import annotations

import numpy as np
import pytest

from robosched.generators import generate
from robosched.heuristics.temporal_list import TemporalListScheduler, by_columns, problem_stn
from robosched.learning.temporal import dispatch_backtrack as bt
from robosched.learning.temporal import dispatch_policy
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import validate
from tests.helpers.temporal import task, temporal

ONE = ("0",)
BY_INDEX = by_columns(lambda c: [c.task, c.robot])  # instance order: blind to deadlines


def _decisions(sched: TemporalListScheduler) -> list[tuple[int, int, float]]:
    return [(sched.task_pos[t], sched.robot_pos[r], 0.0) for t, r in sched.robot_of.items()]


def _resume(at: TemporalListScheduler, prefix: list[tuple[int, int, float]]):
    out = at.run(BY_INDEX)
    return out, _decisions(at), at


def test_a_missed_deadline_is_repaired_by_promoting_the_stuck_task() -> None:
    """One robot; taken in instance order, a and b fill it past c's deadline (a dead end
    after 2 of 3 tasks); c promoted before a's decision meets it."""
    p = temporal([task("a", 5, ONE), task("b", 5, ONE), task("c", 2, ONE, deadline=4)], robots=ONE)
    sched = TemporalListScheduler(p)
    dead = sched.run(BY_INDEX)
    assert dead.schedule is None and "stuck after 2 of 3" in dead.message
    assert bt.stuck_task(sched) == 2 and bt.blocking_points(sched, 2, _decisions(sched)) == [0]
    out, decisions, info = bt.search(p, problem_stn(p), sched, _decisions(sched), _resume, 4, None)
    assert out is not None and out.schedule is not None and validate(p, out.schedule) == []
    assert [d[0] for d in decisions] == [2, 0, 1]
    assert (info.backtracks, info.undone) == (1, 2)
    assert max(a.end for a in out.schedule.assignments) == 12


def test_no_backtrack_when_none_is_allowed() -> None:
    p = temporal([task("a", 5, ONE), task("b", 5, ONE), task("c", 2, ONE, deadline=4)], robots=ONE)
    sched = TemporalListScheduler(p)
    sched.run(BY_INDEX)
    out, _, info = bt.search(p, problem_stn(p), sched, _decisions(sched), _resume, 0, None)
    assert out is None and info.backtracks == 0 == info.undone


@pytest.fixture(scope="module")
def dead_ends() -> list:
    """ScheduleNet instances on which the greedy dispatcher dead-ends."""
    net, _ = dispatch_policy.load_model()
    found = [p for p in generate("temporal", "small", 10, seed=900)
             if dispatch_policy.rollout(p, net).outcome.schedule is None]
    assert len(found) >= 2
    return found


def test_backtracking_finds_schedules_where_greedy_dead_ends(dead_ends: list) -> None:
    net, _ = dispatch_policy.load_model()
    for p in dead_ends:
        r = dispatch_policy.rollout(p, net, max_backtracks=bt.DEFAULT_BACKTRACKS)
        assert r.outcome.schedule is not None, r.outcome.message
        assert validate(p, r.outcome.schedule) == []
        assert 1 <= r.backtracks <= bt.DEFAULT_BACKTRACKS and r.undone <= bt.UNDO_ROLLOUTS * len(p.tasks)
        assert len(r.decisions) == len(p.tasks) and sorted(d.task for d in r.decisions) == list(range(len(p.tasks)))


@pytest.mark.parametrize("limit", [1, 3])
def test_the_bound_on_backtracks_and_undone_decisions_holds(dead_ends: list, limit: int) -> None:
    net, _ = dispatch_policy.load_model()
    for p in dead_ends:
        r = dispatch_policy.rollout(p, net, max_backtracks=limit)
        assert r.backtracks <= limit and r.undone <= bt.UNDO_ROLLOUTS * len(p.tasks)
        assert r.outcome.schedule is not None or r.backtracks == limit or "stuck" in r.outcome.message


def test_greedy_schedules_are_unchanged_without_a_dead_end() -> None:
    net, _ = dispatch_policy.load_model()
    for p in generate("temporal", "small", 4, seed=11):
        plain = dispatch_policy.rollout(p, net)
        if plain.outcome.schedule is None:
            continue
        more = dispatch_policy.rollout(p, net, max_backtracks=bt.DEFAULT_BACKTRACKS)
        assert more.outcome.schedule == plain.outcome.schedule and more.decisions == plain.decisions
        assert more.backtracks == 0


def test_the_time_limit_holds_while_backtracking(dead_ends: list) -> None:
    for p in dead_ends:
        r = solve(p, "dispatch", time_limit=0.5, max_backtracks=10**6)
        assert r.runtime_s <= 0.5 + 1.0
        assert r.status in (Status.FEASIBLE, Status.UNKNOWN)
        if r.schedule is not None:
            assert validate(p, r.schedule) == []
        assert r.metrics["backtracks"] >= 1


def test_solve_reports_the_search_and_checks_the_option(dead_ends: list) -> None:
    p = dead_ends[0]
    r = solve(p, "dispatch", time_limit=10.0)
    assert r.schedule is not None and r.metrics["backtracks"] >= 1 and r.metrics["rollouts"] == 1
    greedy = solve(p, "dispatch", time_limit=10.0, max_backtracks=0)
    assert greedy.metrics["backtracks"] == 0 == greedy.metrics["undone"]
    with pytest.raises(Exception, match="max_backtracks"):
        solve(p, "dispatch", max_backtracks=-1)
    assert np.isfinite(r.objective)


def test_the_undo_budget_binds(dead_ends: list, monkeypatch: pytest.MonkeyPatch) -> None:
    """A budget of one rollout's decisions: never more undone, however many backtracks are allowed."""
    monkeypatch.setattr(bt, "UNDO_ROLLOUTS", 1)
    net, _ = dispatch_policy.load_model()
    for p in dead_ends:
        r = dispatch_policy.rollout(p, net, max_backtracks=10**6)
        assert r.backtracks >= 1 and r.undone <= len(p.tasks)
