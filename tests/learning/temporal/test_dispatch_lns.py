"""dispatch+lns: the dispatcher's schedule as the neighbourhood search's start, its regrets
steering the neighbourhoods; validated, never worse than its start, within its limit, the
priority start where the dispatcher has none, and the steering deterministic for a seed."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from robosched.errors import InputError
from robosched.formulations.cpsat.temporal_lns import ProblemIndex, ScheduleView
from robosched.generators.temporal import sample
from robosched.learning.temporal import dispatch_policy
from robosched.learning.temporal.pipelines.steer import KIND, DoubtChooser, doubts
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status
from robosched.solve import solve
from robosched.validate import validate

LIMIT_S = 2.0


@pytest.fixture(scope="module")
def problem() -> TemporalProblem:
    """A 60-task, 4-robot instance the dispatcher schedules (once here, and the search once, so
    that no timed run pays for compiling the kernels or importing the search's modules: the
    method's clock starts before its import, and scipy's alone took over a second of a 2 s
    limit on a loaded machine)."""
    p = sample(np.random.default_rng(11), 60, 4, "dispatch-lns")
    assert solve(p, "dispatch", time_limit=30.0).schedule is not None
    assert solve(p, "dispatch+lns", time_limit=10.0, threads=1).schedule is not None
    return p


def _within(result: Result, limit: float) -> bool:
    return result.runtime_s <= limit + max(0.1 * limit, 1.0)


def test_validates_never_worse_than_its_start_within_its_limit(problem: TemporalProblem) -> None:
    res = solve(problem, "dispatch+lns", time_limit=LIMIT_S, threads=1, seed=2)
    assert res.status.has_schedule and res.schedule is not None and validate(problem, res.schedule) == []
    assert res.metrics["start"] == "dispatch" and res.metrics["steer"] is False
    assert res.objective is not None and res.objective <= res.metrics["start_makespan"]
    assert res.bound is not None and res.bound <= res.objective
    assert _within(res, LIMIT_S)
    stages = [p.stage for p in res.trace]
    times = [p.time for p in res.trace]
    assert stages[0] == "start:dispatch" and times == sorted(times) and times[-1] <= res.runtime_s
    assert [p.objective for p in res.trace][-1] == res.objective


@pytest.mark.parametrize("steer", [False, True])
def test_steer_decides_who_proposes_neighbourhoods(problem: TemporalProblem, steer: bool) -> None:
    res = solve(problem, "dispatch+lns", time_limit=LIMIT_S, threads=1, seed=2, steer=steer)
    assert (res.metrics["steered"] > 0) is steer and (KIND in res.metrics["lns_by_kind"]) is steer
    assert res.schedule is not None and validate(problem, res.schedule) == [] and _within(res, LIMIT_S)
    assert res.objective is not None and res.objective <= res.metrics["start_makespan"]


def test_falls_back_to_priority_when_the_dispatcher_has_no_schedule(
        problem: TemporalProblem, monkeypatch: pytest.MonkeyPatch) -> None:
    def dead_end(p: TemporalProblem, settings: object, **_: object) -> tuple[Result, None]:
        return Result(method="dispatch+lns", status=Status.UNKNOWN, kind="temporal", instance=p.name,
                      message="dead end after 3 of 60 tasks"), None

    monkeypatch.setattr(dispatch_policy, "best_rollout", dead_end)
    res = solve(problem, "dispatch+lns", time_limit=1.0, threads=1)
    assert res.method == "dispatch+lns" and res.metrics["start"] == "priority"
    assert "dead end" in (res.message or "")
    assert res.schedule is not None and validate(problem, res.schedule) == [] and _within(res, 1.0)


def test_doubt_is_the_rank_by_regret(problem: TemporalProblem) -> None:
    d = doubts(problem, [(0, 0.5), (1, -math.inf), (2, math.inf), (3, 0.1)])
    ids = problem.task_ids
    assert d[ids[1]] == 1.0 and d[ids[2]] == 0.0 and d[ids[3]] > d[ids[0]]
    assert d[ids[4]] == 0.5  # no decision recorded


def _view_and_doubts(problem: TemporalProblem) -> tuple[ScheduleView, dict[str, float]]:
    from robosched.settings import SolveSettings

    first, roll = dispatch_policy.best_rollout(problem, SolveSettings(10.0))
    assert first.schedule is not None and roll is not None
    view = ScheduleView.of(ProblemIndex.of(problem), first.schedule)
    return view, doubts(problem, ((x.task, x.regret) for x in roll.decisions))


def test_steering_is_deterministic_for_a_seed(problem: TemporalProblem) -> None:
    view, doubt = _view_and_doubts(problem)

    def draws(seed: int) -> list[object]:
        chooser, rng = DoubtChooser(doubt), random.Random(seed)
        return [chooser(view, 12, rng) for _ in range(30)]

    first = draws(4)
    assert first == draws(4) and first != draws(5)
    steered = [nb for nb in first if nb is not None]
    assert steered and all(nb.kind == KIND and 1 <= len(nb.tasks) <= 12 for nb in steered)
    assert all(nb.robots is not None and {view.robot_of(t) for t in nb.tasks} <= nb.robots for nb in steered)


def test_steering_that_does_not_pay_is_drawn_less(problem: TemporalProblem) -> None:
    view, doubt = _view_and_doubts(problem)
    chooser, rng = DoubtChooser(doubt), random.Random(0)
    for _ in range(40):
        nb = chooser.propose(view, 10, rng)
        chooser.feedback(nb, 0.0)
    assert chooser.weights[KIND] == pytest.approx(chooser.floor)
    share = sum(chooser(view, 10, rng) is not None for _ in range(200)) / 200
    assert share < 0.2


@pytest.mark.parametrize("options", [{"steer": "yes"}, {"dispatch_share": 0}, {"start": "edf"}])
def test_bad_options_are_one_clear_error(problem: TemporalProblem, options: dict[str, object]) -> None:
    with pytest.raises(InputError):
        solve(problem, "dispatch+lns", time_limit=1.0, **options)
