"""Each result is validated once inside ``solve()``: a heuristic's own check and the
contract's ask about the same schedule, and the second answer is the first verdict."""

from __future__ import annotations

from dataclasses import replace

import pytest

import robosched.validate as validation
from robosched.contract import enforce
from robosched.problems import Assignment, Schedule
from robosched.result import Status
from robosched.solve import solve


@pytest.fixture
def calls(monkeypatch) -> list[int]:
    """How many times each kind's validator really runs (one entry per run)."""
    seen: list[int] = []
    real = validation._check

    def counting(problem, schedule):
        seen.append(len(schedule))
        return real(problem, schedule)

    monkeypatch.setattr(validation, "_check", counting)
    validation._recent.clear()
    return seen


@pytest.mark.parametrize(
    ("kind", "method"),
    [("temporal", "edf"), ("temporal", "priority"), ("coalition", "grp"), ("transport", "fifo")],
)
def test_a_heuristic_result_is_validated_once_inside_solve(
    kind, method, calls, temporal_tiny, coalition_tiny, transport_tiny
) -> None:
    problem = {"temporal": temporal_tiny, "coalition": coalition_tiny, "transport": transport_tiny}[kind]
    r = solve(problem, method, time_limit=10)
    assert r.status is Status.FEASIBLE and r.schedule is not None, r.message
    assert calls == [len(r.schedule)]


def test_another_schedule_object_is_validated_again(calls, temporal_tiny) -> None:
    r = solve(temporal_tiny, "edf", time_limit=10)
    assert r.schedule is not None
    twin = Schedule(tuple(r.schedule.assignments))  # equal content, another object
    assert validation.validate(temporal_tiny, twin) == []
    assert len(calls) == 2


def test_the_contract_still_rejects_a_broken_schedule_after_a_clean_verdict(calls, temporal_tiny) -> None:
    r = solve(temporal_tiny, "edf", time_limit=10)
    assert r.schedule is not None
    first = r.schedule.assignments[0]
    broken = Schedule((Assignment(first.task, first.robots, first.start, first.end + 1), *r.schedule.assignments[1:]))
    out = enforce(temporal_tiny, replace(r, schedule=broken))
    assert out.status is Status.UNKNOWN and "rejected by the validator" in out.message


def test_the_cached_verdict_is_a_copy(calls, temporal_tiny) -> None:
    r = solve(temporal_tiny, "edf", time_limit=10)
    assert r.schedule is not None
    found = validation.validate(temporal_tiny, r.schedule)
    found.append("not a violation")  # type: ignore[arg-type]
    assert validation.validate(temporal_tiny, r.schedule) == []


def test_the_local_search_and_the_contract_share_one_validation(calls, temporal_tiny) -> None:
    from robosched.heuristics import temporal_local_search as local_search

    start = solve(temporal_tiny, "edf", time_limit=10)
    assert start.schedule is not None and local_search.supported(temporal_tiny)
    calls.clear()
    out = local_search.improve(temporal_tiny, start.schedule, time_limit=1, seed=1)
    assert out.schedule is not None and out.schedule is not start.schedule  # improved: 45 -> 35
    checked = enforce(temporal_tiny, replace(start, schedule=out.schedule, objective=float(out.makespan)))
    assert checked.status is Status.FEASIBLE, checked.message
    assert len(calls) == 1
