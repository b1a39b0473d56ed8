"""cpsat-lns and its engine: every accepted schedule validates, the result is never worse
than its start, it never goes below (and on easy instances reaches) CP-SAT's proven
optimum, it returns within its limit, and parallel neighbourhoods give valid schedules."""

from __future__ import annotations

import random

import numpy as np
import pytest

from robosched.errors import InputError
from robosched.formulations.cpsat.temporal_lns import Neighbourhood, improve
from robosched.formulations.cpsat.temporal_lns import engine as lns_engine
from robosched.generators.temporal import sample
from robosched.problems.schedule import Assignment, Schedule
from robosched.problems.temporal import Event, Proximity, STNEdge, TemporalProblem
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import validate
from tests.helpers.temporal import task, temporal

LIMIT_S = 1.5


def _instance(seed: int, n: int = 16, robots: int = 3) -> TemporalProblem:
    return sample(np.random.default_rng(seed), n, robots, f"lns-{seed}")


def _start(problem: TemporalProblem) -> Schedule:
    first = solve(problem, "priority", time_limit=5, threads=1)
    assert first.schedule is not None
    return first.schedule


@pytest.fixture(scope="module")
def medium() -> tuple[TemporalProblem, Schedule]:
    """A 60-task, 4-robot instance with its priority-rule schedule."""
    problem = _instance(11, 60, 4)
    return problem, _start(problem)


def test_every_accepted_schedule_validates(medium: tuple[TemporalProblem, Schedule],
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    problem, start = medium
    accepted: list[Schedule] = []
    take = lns_engine._Search._take

    def recording(self: lns_engine._Search, cand: Schedule, sub: object) -> bool:
        ok = take(self, cand, sub)  # type: ignore[arg-type]
        if ok:
            accepted.append(self.view.schedule)
        return ok

    monkeypatch.setattr(lns_engine._Search, "_take", recording)
    out = improve(problem, start, time_limit=LIMIT_S, seed=3)
    assert out.rounds > 0 and accepted
    assert all(validate(problem, s) == [] for s in accepted)


def test_never_worse_than_the_start_and_the_trace_only_falls(medium: tuple[TemporalProblem, Schedule]) -> None:
    problem, start = medium
    first = max(a.end for a in start.assignments)
    out = improve(problem, start, time_limit=LIMIT_S, seed=1)
    makespans = [m for _, m in out.trace]
    assert makespans[0] <= first and out.makespan <= first
    assert makespans == sorted(makespans, reverse=True) and makespans[-1] == out.makespan
    assert validate(problem, out.schedule) == []


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 7, 8, 9])
def test_never_below_the_proven_optimum(seed: int) -> None:
    problem = _instance(seed)
    exact = solve(problem, "cpsat", time_limit=10, threads=1)
    assert exact.status is Status.OPTIMAL
    lns = solve(problem, "cpsat-lns", time_limit=LIMIT_S, threads=1)
    assert lns.status.has_schedule and lns.objective is not None and lns.bound is not None
    assert lns.objective >= exact.objective
    assert lns.bound <= exact.objective  # the relaxation bound never claims more than the optimum


@pytest.mark.parametrize("seed", [1, 2, 7, 8])
def test_reaches_the_optimum_on_easy_seeds(seed: int) -> None:
    problem = _instance(seed)
    exact = solve(problem, "cpsat", time_limit=10, threads=1)
    lns = solve(problem, "cpsat-lns", time_limit=5.0, threads=1)
    assert lns.objective == exact.objective
    assert lns.metrics["start"] == "priority"  # the search, not the fallback to the full model, got there


def test_returns_within_its_limit(medium: tuple[TemporalProblem, Schedule]) -> None:
    problem, _ = medium
    limit = 2.0
    r = solve(problem, "cpsat-lns", time_limit=limit, threads=1)
    assert r.status.has_schedule
    assert r.runtime_s <= limit + max(0.1 * limit, 1.0)
    assert r.trace[0].stage == "start:priority"
    assert all(p.time <= r.runtime_s for p in r.trace)


def test_parallel_neighbourhoods_give_valid_schedules(medium: tuple[TemporalProblem, Schedule]) -> None:
    problem, start = medium
    r = solve(problem, "cpsat-lns", time_limit=6.0, threads=1, workers=2, warm_start=start)
    assert r.status.has_schedule and r.schedule is not None
    assert validate(problem, r.schedule) == []
    assert r.objective <= max(a.end for a in start.assignments)
    assert r.metrics["workers"] == 2 and r.metrics["lns_rounds"] > 0
    assert r.runtime_s <= 6.0 + 1.0


def test_fixed_tasks_keep_stn_edges_zero_length_tasks_and_proximity() -> None:
    """A schedule with slack on an instance the decoder does not cover (an STN edge), with
    an instant task and a proximity pair: the search shortens it and every bound holds."""
    tasks = [task("a", 3, location=(0, 0)), task("b", 3, location=(0, 1)), task("z", 0),
             task("c", 2), task("d", 4, deadline=20)]
    edges = [STNEdge(Event("a", "finish"), Event("c", "start"), 6)]  # c starts within 6 of a's end
    problem = temporal(tasks, waits=[("a", "d", 1)], edges=edges, proximity=Proximity(1.0))
    slack = Schedule((Assignment("a", ("0",), 0, 3), Assignment("b", ("1",), 5, 8), Assignment("z", ("0",), 4, 4),
                      Assignment("c", ("1",), 9, 11), Assignment("d", ("0",), 10, 14)))
    assert validate(problem, slack) == []
    out = improve(problem, slack, time_limit=1.0, seed=0)
    assert validate(problem, out.schedule) == []
    assert out.makespan < 14


def test_a_given_proposer_is_used_and_hears_the_outcomes(medium: tuple[TemporalProblem, Schedule]) -> None:
    problem, start = medium
    heard: list[float] = []

    class Everything:
        def __call__(self, view: object, size: int, rng: random.Random) -> Neighbourhood:
            chosen = rng.sample(problem.task_ids, 8)
            return Neighbourhood("mine", frozenset(chosen))

        def feedback(self, nb: Neighbourhood, score: float) -> None:
            heard.append(score)

    out = improve(problem, start, time_limit=1.0, choose=Everything())
    assert set(out.by_kind) == {"mine"} and len(heard) == out.rounds > 0


def test_no_start_schedule_small_runs_the_full_model_large_is_unknown(monkeypatch: pytest.MonkeyPatch) -> None:
    from robosched import seeded_lns
    from robosched.io import load_problem
    from tests.helpers.paths import REPO

    problem = load_problem(REPO / "instances" / "temporal" / "small-r5-0001.json")  # priority dead-ends on it
    assert not solve(problem, "priority", time_limit=3, threads=1).status.has_schedule
    other = solve(problem, "cpsat-lns", time_limit=3, threads=1)  # edf, the next list rule, has one
    assert other.metrics["start"] == "edf (priority gave none)" and "priority gave no schedule" in other.message
    assert other.status.has_schedule and validate(problem, other.schedule) == []
    assert other.trace[0].stage == "start:edf (priority gave none)"
    monkeypatch.setattr(seeded_lns, "FALLBACK_STARTS", ())
    full = solve(problem, "cpsat-lns", time_limit=3, threads=1)
    assert full.status is Status.OPTIMAL and full.metrics["start"] == "cpsat (full model)"
    monkeypatch.setattr(seeded_lns, "FULL_MODEL_MAX_TASKS", 0)
    none = solve(problem, "cpsat-lns", time_limit=3, threads=1)
    assert none.status is Status.UNKNOWN and none.schedule is None
    assert "gave no schedule" in none.message


@pytest.mark.parametrize("start", ["cpsat-lns", "no-such-method"])
def test_a_start_that_is_not_another_temporal_method_is_refused(start: str) -> None:
    with pytest.raises(InputError, match="start"):
        solve(_instance(0), "cpsat-lns", time_limit=1, start=start)


def test_an_invalid_schedule_is_refused() -> None:
    problem = _instance(0)
    with pytest.raises(InputError, match="valid schedule"):
        improve(problem, Schedule(()), time_limit=1.0)
