"""Coalition cpsat-lns and dbgm+lns, and the full models' restricted team sets: every
returned schedule validates, the result is never worse than its start, never below CP-SAT's
proven optimum and optimal only at it, within its limit; a restricted model claims
optimal only at the bound over all teams and never infeasible."""

from __future__ import annotations

import random
import time

import numpy as np
import pytest

from robosched.analysis.coalition_bounds import objective_lower_bound
from robosched.errors import InputError
from robosched.formulations import coalition_teams
from robosched.formulations.cpsat.coalition_lns import improve
from robosched.formulations.cpsat.coalition_lns.construct import _earliest, improve_serial, serial
from robosched.formulations.cpsat.coalition_lns.teams import Offers
from robosched.formulations.cpsat.coalition_lns.view import CoalitionIndex, Incumbent
from robosched.generators.coalition import random_instance, scaling_instance
from robosched.problems.coalition import CoalitionProblem
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import objective_value, validate

LIMIT_S = 2.0


def _small(seed: int, objective: str = "weighted") -> CoalitionProblem:
    p = random_instance(np.random.default_rng(seed), 4, 8, f"lns-{seed}")
    return CoalitionProblem(p.capabilities, p.robots, p.tasks, p.precedence, p.max_team_size, p.failures,
                            objective, p.resource_weight, p.name)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def optima() -> dict[tuple[int, str], float]:
    """CP-SAT's proven optima of the small instances."""
    out = {}
    for seed in (1, 2):
        for objective in ("makespan", "resource_cost", "weighted"):
            r = solve(_small(seed, objective), "cpsat", time_limit=20, threads=1)
            assert r.status is Status.OPTIMAL
            out[(seed, objective)] = float(r.objective)  # type: ignore[arg-type]
    return out


@pytest.mark.parametrize("objective", ["makespan", "resource_cost", "weighted"])
@pytest.mark.parametrize("seed", [1, 2])
def test_cpsat_lns_is_valid_never_below_the_optimum_and_optimal_only_there(
    seed: int, objective: str, optima: dict[tuple[int, str], float]
) -> None:
    p = _small(seed, objective)
    t0 = time.perf_counter()
    r = solve(p, "cpsat-lns", time_limit=LIMIT_S, threads=1)
    assert time.perf_counter() - t0 <= LIMIT_S + max(0.1 * LIMIT_S, 1.0)
    assert r.status.has_schedule and r.schedule is not None and validate(p, r.schedule) == []
    best = optima[(seed, objective)]
    assert r.objective >= best - 1e-9 and r.bound <= best + 1e-9
    assert r.objective <= r.metrics["start_objective"]
    if r.status is Status.OPTIMAL:
        assert r.objective == pytest.approx(best) == pytest.approx(r.bound)


def test_the_search_reaches_the_optimum_of_an_easy_instance_and_stops_at_the_bound() -> None:
    p = _small(1, "resource_cost")  # the bound is exact for resource_cost without failures
    start = solve(p, "priority", time_limit=5, threads=1).schedule
    bound = objective_lower_bound(p).value
    out = improve(p, start, time_limit=5, bound=bound)
    assert validate(p, out.schedule) == [] and out.objective == pytest.approx(objective_value(p, out.schedule))
    assert out.objective == pytest.approx(bound) and out.stopped == "bound"
    values = [v for _, v in out.trace]
    assert values == sorted(values, reverse=True)


def test_cpsat_lns_improves_a_fleet_instance_within_its_limit() -> None:
    p = scaling_instance(np.random.default_rng(3), 30, 150, 3, "fleet-lite")
    t0 = time.perf_counter()
    r = solve(p, "cpsat-lns", time_limit=6, threads=1)
    assert time.perf_counter() - t0 <= 6 + 1.0
    assert r.status.has_schedule and validate(p, r.schedule) == []
    assert r.objective < r.metrics["start_objective"] and r.bound <= r.objective
    assert r.trace[0].stage == f"start:{r.metrics['start']}" and r.trace[-1].objective == r.objective


@pytest.mark.parametrize("objective", ["makespan", "resource_cost"])
def test_the_default_start_is_the_better_of_both_list_schedulers(objective: str) -> None:
    p = scaling_instance(np.random.default_rng(4), 30, 150, 3, "two-starts")
    p = CoalitionProblem(p.capabilities, p.robots, p.tasks, p.precedence, p.max_team_size, p.failures,
                         objective, p.resource_weight, p.name)  # type: ignore[arg-type]
    alone = {m: solve(p, m, time_limit=5, threads=1).objective for m in ("grp", "priority")}
    r = solve(p, "cpsat-lns", time_limit=3, threads=1)
    assert r.metrics["start_objectives"] == pytest.approx(alone)
    assert alone[r.metrics["start"]] == min(alone.values())
    assert r.trace[0].objective <= min(alone.values()) and validate(p, r.schedule) == []
    one = solve(p, "cpsat-lns", time_limit=3, threads=1, start="grp")
    assert one.metrics["start"] == "grp" and "start_objectives" not in one.metrics


def test_a_valid_warm_start_replaces_the_start_method(coalition_tiny: CoalitionProblem) -> None:
    first = solve(coalition_tiny, "rand", time_limit=2, threads=1)
    r = solve(coalition_tiny, "cpsat-lns", time_limit=1, threads=1, warm_start=first.schedule)
    assert r.metrics["start"] == "warm_start" and r.objective <= first.objective


def test_cpsat_lns_refuses_itself_or_an_unknown_method_as_its_start(coalition_tiny: CoalitionProblem) -> None:
    for start in ("cpsat-lns", "dbgm+lns", "nope", "grp,nope", ","):
        with pytest.raises(InputError):
            solve(coalition_tiny, "cpsat-lns", time_limit=1, start=start)


def test_dbgm_lns_starts_from_dbgm(coalition_tiny: CoalitionProblem) -> None:
    # DBGM once first: importing torch and reading the checkpoint can take longer than the start's second
    solve(coalition_tiny, "dbgm", time_limit=10, threads=1, samples=0)
    r = solve(coalition_tiny, "dbgm+lns", time_limit=2, threads=1, samples=0)
    assert r.status.has_schedule and validate(coalition_tiny, r.schedule) == []
    assert r.metrics["start"] == "dbgm" and r.trace[0].stage == "start:dbgm"
    assert r.objective <= r.metrics["start_objective"]



# ---------------------------------------------------------------- the serial schedule
def test_the_earliest_common_free_time_matches_a_scan_of_every_time() -> None:
    rng = random.Random(1)

    def scan(busy: dict[str, list[tuple[int, int]]], team: tuple[str, ...], at: int, d: int) -> int:
        t = at
        while any((d > 0 and s < t + d and e > t) or (d == 0 and s < t < e) for r in team for s, e in busy[r]):
            t += 1
        return t

    for _ in range(2000):
        busy: dict[str, list[tuple[int, int]]] = {}
        for r in "abcd":
            items, t = [], 0
            for _ in range(rng.randrange(8)):
                t += rng.randrange(4)
                d = rng.randrange(4)
                items.append((t, t + d))
                t += d
            busy[r] = items
        team = tuple(rng.sample("abcd", rng.randrange(1, 4)))
        at, d = rng.randrange(20), rng.randrange(4)
        assert _earliest(busy, team, at, d) == scan(busy, team, at, d)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_serial_schedule_is_valid_and_reaches_the_least_resource_cost(seed: int) -> None:
    p = scaling_instance(np.random.default_rng(seed), 12, 40, 3, f"serial-{seed}")
    p = CoalitionProblem(p.capabilities, p.robots, p.tasks, p.precedence, p.max_team_size, (),
                         "resource_cost", p.resource_weight, p.name)
    start = solve(p, "grp", time_limit=5, threads=1).schedule
    inc = Incumbent.from_schedule(CoalitionIndex.of(p), start)
    listed = serial(inc, Offers(p))
    assert listed is not None
    out = Incumbent.of(inc.index, *listed)
    assert validate(p, out.schedule()) == []
    # without failures every task can take its cheapest team: the bound's resource cost
    assert out.objective == pytest.approx(objective_lower_bound(p).parts["resource_cost"])
    assert serial(inc, Offers(p), deadline=time.perf_counter() - 1) is None


@pytest.mark.parametrize("objective", ["weighted", "makespan"])
def test_forward_backward_passes_are_valid_and_never_worse_than_the_first(objective: str) -> None:
    p = scaling_instance(np.random.default_rng(5), 12, 40, 3, "fb")
    p = CoalitionProblem(p.capabilities, p.robots, p.tasks, p.precedence, p.max_team_size, p.failures,
                         objective, 0.25, p.name)  # type: ignore[arg-type]
    inc = Incumbent.from_schedule(CoalitionIndex.of(p), solve(p, "grp", time_limit=5, threads=1).schedule)
    first, best = serial(inc, Offers(p)), improve_serial(inc, Offers(p))
    assert first is not None and best is not None
    a, b = Incumbent.of(inc.index, *first), Incumbent.of(inc.index, *best)
    assert validate(p, b.schedule()) == [] and b.main <= a.main

# ---------------------------------------------------------------- restricted full models
@pytest.fixture()
def restricted(monkeypatch: pytest.MonkeyPatch) -> None:
    """Every full model restricted (as if its teams could not be listed), one offered team a task."""
    monkeypatch.setattr(coalition_teams, "MAX_MODEL_TEAMS", -1)
    monkeypatch.setattr(coalition_teams, "RESTRICTED_K", 1)
    real = coalition_teams.offer_teams
    monkeypatch.setattr(coalition_teams, "offer_teams", lambda *a, **k: real(*a, **{**k, "around": False}))


@pytest.mark.parametrize("method", ["cpsat", "milp"])
def test_a_restricted_model_claims_optimal_only_at_the_bound_over_all_teams(
    method: str, restricted: None, optima: dict[tuple[int, str], float]
) -> None:
    for seed in (1, 2):
        p = _small(seed, "weighted")
        r = solve(p, method, time_limit=10, threads=1)
        bound = objective_lower_bound(p).value
        assert r.metrics.get("restricted_teams") and "restricted team sets" in r.message, (r.status, r.message)
        assert r.status is not Status.INFEASIBLE and r.bound == pytest.approx(bound)
        assert r.status.has_schedule and validate(p, r.schedule) == []
        assert r.objective >= optima[(seed, "weighted")] - 1e-9
        assert (r.status is Status.OPTIMAL) == (r.objective == pytest.approx(bound))
        assert all(pt.bound is None or pt.bound == pytest.approx(bound) for pt in r.trace)


@pytest.mark.parametrize("method", ["cpsat", "milp"])
def test_a_restricted_model_without_a_schedule_is_unknown_not_infeasible(
    method: str, restricted: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    p = _small(1, "weighted")
    monkeypatch.setattr(coalition_teams, "offer_teams", lambda problem, task, *a, **k: ())  # no choice at all
    r = solve(p, method, time_limit=5, threads=1)
    assert r.status is Status.UNKNOWN and r.schedule is None and "proves nothing" in r.message


def test_the_full_models_are_unrestricted_where_every_team_is_listed(coalition_tiny: CoalitionProblem) -> None:
    choice = coalition_teams.model_teams(coalition_tiny)
    assert not choice.restricted
    assert choice.teams == {t.id: coalition_tiny.feasible_teams(t.id) for t in coalition_tiny.tasks}
    r = solve(coalition_tiny, "cpsat", time_limit=10, threads=1)
    assert r.status is Status.OPTIMAL and "restricted_teams" not in r.metrics
