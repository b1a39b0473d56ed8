"""The temporal MILP's neighbourhood search and ``gnn+milp`` around it."""

from __future__ import annotations

import pytest

from robosched.errors import InputError
from robosched.formulations.milp.temporal_lns import improve
from robosched.generators import generate
from robosched.problems.temporal import TemporalProblem
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import validate


def _with_edf(count: int, preset: str = "small-r5", seed: int = 31) -> list[tuple[TemporalProblem, float, object]]:
    """Instances with an EDF schedule (a poor start: 1.4-1.7x the optimum on average)."""
    out = []
    for p in generate("temporal", preset, count, seed=seed):
        edf = solve(p, "edf")
        if edf.status.has_schedule:
            out.append((p, float(edf.objective), edf.schedule))
    assert out, "EDF scheduled none of the instances"
    return out


def test_search_improves_a_poor_start_never_below_the_proven_optimum() -> None:
    """Every returned schedule is valid and no worse than its start; none beats CP-SAT's
    proven optimum; and on EDF's starts the search finds something better somewhere."""
    improved = 0
    for p, makespan, schedule in _with_edf(4):
        out = improve(p, schedule, time_limit=2.0, seed=1)
        assert validate(p, out.schedule) == []
        assert out.makespan == max(a.end for a in out.schedule.assignments) <= makespan
        exact = solve(p, "cpsat", time_limit=20, threads=1)
        assert exact.status is Status.OPTIMAL and out.makespan >= exact.objective
        improved += out.makespan < makespan
        assert out.rounds >= 1 and out.improvements >= (out.makespan < makespan)
    assert improved >= 1


def test_search_stops_at_once_when_the_start_meets_the_bound() -> None:
    p, makespan, schedule = _with_edf(1)[0]
    out = improve(p, schedule, time_limit=5.0, bound=makespan)
    assert out.stopped_at_bound and out.rounds == 0 and out.schedule is schedule


def test_search_stops_when_it_reaches_the_bound() -> None:
    """Given CP-SAT's proven optimum as the bound, the search ends as soon as it gets there."""
    for p, _, schedule in _with_edf(4):
        exact = solve(p, "cpsat", time_limit=20, threads=1)
        out = improve(p, schedule, time_limit=10.0, bound=exact.objective, seed=2)
        if out.makespan == exact.objective:
            assert out.stopped_at_bound
            return
        assert not out.stopped_at_bound
    pytest.skip("the search reached no optimum in 10 s on these instances")


def _gnn_feasible() -> TemporalProblem:
    for p in generate("temporal", "small-r5", 10, seed=77):
        if solve(p, "gnn").status is Status.FEASIBLE:
            return p
    pytest.fail("the shipped policy solved none of 10 small instances")


def test_gnn_milp_claims_optimal_only_at_its_bound_and_agrees_with_cpsat() -> None:
    p = _gnn_feasible()
    res = solve(p, "gnn+milp", time_limit=6.0, threads=1)
    exact = solve(p, "cpsat", time_limit=20, threads=1)
    assert res.status.has_schedule and validate(p, res.schedule) == []
    assert res.objective == max(a.end for a in res.schedule.assignments) >= exact.objective
    assert res.bound is not None and res.bound <= exact.objective
    if res.status is Status.OPTIMAL:
        assert res.objective == res.bound == exact.objective
    assert [t.objective for t in res.trace if t.objective is not None] == sorted(
        (t.objective for t in res.trace if t.objective is not None), reverse=True
    )


def test_gnn_milp_without_the_search_has_no_search_metrics() -> None:
    p = _gnn_feasible()
    res = solve(p, "gnn+milp", time_limit=3.0, threads=1, lns=False)
    assert res.status.has_schedule and "lns_rounds" not in res.metrics
    assert all(t.stage != "lns" for t in res.trace)


@pytest.mark.parametrize("options", [{"lns": "yes"}, {"bound_share": 0}, {"bound_share": 1.5}, {"bound_share": True}])
def test_gnn_milp_rejects_bad_search_options(options: dict) -> None:
    p = next(iter(generate("temporal", "small-r2", 1, seed=5)))
    with pytest.raises(InputError):
        solve(p, "gnn+milp", time_limit=2.0, threads=1, **options)


def test_stop_at_first_samples_nothing_once_the_rollout_completes() -> None:
    """``gnn+milp``'s fallback: with ``stop_at_first`` no sample runs after a complete schedule."""
    p = _gnn_feasible()
    plain = solve(p, "gnn", threads=1)
    res = solve(p, "gnn", threads=1, samples=6, stop_at_first=True)
    assert res.objective == plain.objective and res.metrics["best_sample"] == 0
    assert len(res.trace) == 1  # the deterministic rollout's point only
    with pytest.raises(InputError):
        solve(p, "gnn", samples=2, stop_at_first="yes")


def test_the_fallback_samples_without_rerunning_the_deterministic_rollout(monkeypatch: pytest.MonkeyPatch) -> None:
    """``gnn+milp``'s fallback (``policy.solve_sampled``) runs sampled rollouts only, each
    with noise, and stops at the first complete one; its schedule is valid."""
    from robosched.learning.temporal import policy

    p = _gnn_feasible()
    noises: list[float] = []
    real = policy.rollout

    def counting(*args, **kwargs):  # type: ignore[no-untyped-def]
        noises.append(kwargs.get("noise", 0.0))
        return real(*args, **kwargs)

    monkeypatch.setattr(policy, "rollout", counting)
    res = policy.solve_sampled(p, time_limit=30.0, threads=1, samples=5)
    assert res.schedule is not None and validate(p, res.schedule) == []
    assert noises and all(n > 0 for n in noises)
    assert len(noises) == res.metrics["best_sample"] == 1  # the first sample completes: no second one


def test_search_respects_a_robot_failure() -> None:
    """With a robot failing halfway, every schedule the search and ``gnn+milp`` return is
    valid, and neither claims better than CP-SAT's proven optimum."""
    from dataclasses import replace

    from robosched.problems.coalition import RobotFailure

    checked = 0
    for p in generate("temporal", "small-r5", 4, seed=99):
        base = solve(p, "cpsat", time_limit=10, threads=1)
        if base.status is not Status.OPTIMAL:
            continue
        q = replace(p, failures=(RobotFailure(p.robots[0], int(base.objective // 2)),))
        exact = solve(q, "cpsat", time_limit=10, threads=1)
        edf = solve(q, "edf")
        if exact.status is not Status.OPTIMAL or edf.schedule is None:
            continue
        out = improve(q, edf.schedule, time_limit=1.5)
        assert validate(q, out.schedule) == [] and exact.objective <= out.makespan <= edf.objective
        res = solve(q, "gnn+milp", time_limit=3.0, threads=1)
        if res.schedule is not None:
            assert validate(q, res.schedule) == [] and res.objective >= exact.objective
        checked += 1
    assert checked >= 2
