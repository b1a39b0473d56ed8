"""Teams offered on demand (``offer_teams``) against a brute-force list of minimal teams.

The reference (``reference_teams`` of ``test_coalition_teams``) tries every subset; the
offer among some free robots must be its teams inside them, cheapest first (excess, size,
robot order), the first ``k`` of them, and with ``around`` every robot of some minimal
team must appear in an offer. Each search stops at its node bound, so an adversarial
requirement (13 of 26 robots) is answered at once, never listed.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from robosched.generators import generate
from robosched.generators.coalition import scaling_instance
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.coalition_offers import has_team, is_minimal_team, offer_search, offer_teams, team_covers
from tests.problems.test_coalition_teams import crowd, random_problem, reference_teams


def cheapest_first(problem: CoalitionProblem, task_id: str, free: set[str]) -> list[tuple[str, ...]]:
    pos = {r.id: i for i, r in enumerate(problem.robots)}
    inside = [t for t in reference_teams(problem, task_id) if free.issuperset(t)]
    return sorted(inside, key=lambda t: (problem.team_excess(t, task_id), len(t), [pos[r] for r in t]))


def small_problems() -> list[CoalitionProblem]:
    rng = np.random.default_rng(11)
    randoms = [p for p in (random_problem(rng) for _ in range(60)) if p is not None]
    scaled = [scaling_instance(np.random.default_rng(s), n, 20, k, "s") for s, (n, k) in enumerate(((8, 3), (9, 4)))]
    return randoms + generate("coalition", "6r-18t", 2, seed=3) + generate("coalition", "failure", 1) + scaled


def test_offers_are_the_cheapest_minimal_teams_among_the_free_robots() -> None:
    rng = np.random.default_rng(5)
    checked = 0
    for p in small_problems():
        ids = [r.id for r in p.robots]
        for t in p.tasks:
            free = {r for r in ids if rng.random() < 0.7}
            expected = cheapest_first(p, t.id, free)
            for k in (1, 2, 64):
                offer = offer_search(p, t.id, free, k=k, around=False)
                assert list(offer.teams) == expected[:k] and offer.complete
                assert list(offer.payloads) == [sum(p.robot(r).payload for r in tm) for tm in offer.teams]
                checked += 1
    assert checked > 300


def test_teams_around_every_robot_that_can_take_part() -> None:
    for p in small_problems():
        ids = [r.id for r in p.robots]
        for t in p.tasks:
            teams = offer_teams(p, t.id, ids, k=1)
            assert len(set(teams)) == len(teams) and all(is_minimal_team(p, t.id, tm) for tm in teams)
            able = {r for tm in reference_teams(p, t.id) for r in tm}
            assert {r for tm in teams for r in tm} == able


def test_adversarial_requirement_is_answered_without_listing() -> None:
    p = crowd()  # 13 of 26 robots: C(26, 13) = 10,400,600 minimal teams
    t0 = time.perf_counter()
    offer = offer_search(p, "T1", [r.id for r in p.robots], k=5, around=False)
    around = offer_search(p, "T1", [r.id for r in p.robots], k=5)
    assert time.perf_counter() - t0 < 2.0
    assert offer.complete and len(offer.teams) == 5 and around.teams[:5] == offer.teams
    assert offer.teams[0] == tuple(f"R{i}" for i in range(13))
    assert all(len(tm) == 13 and is_minimal_team(p, "T1", tm) for tm in around.teams)
    assert {r for tm in around.teams for r in tm} == {r.id for r in p.robots}


def test_node_bound_stops_a_search_and_says_so() -> None:
    rng = np.random.default_rng(0)
    p = scaling_instance(rng, 60, 40, 4, "bound")
    heavy = max(p.tasks, key=lambda t: t.payload)
    ids = [r.id for r in p.robots]
    cut = offer_search(p, heavy.id, ids, k=64, max_nodes=3, around=False)
    assert not cut.complete and all(is_minimal_team(p, heavy.id, tm) for tm in cut.teams)
    full = offer_search(p, heavy.id, ids, k=64, around=False)
    assert full.complete and full.teams


def test_checks_read_one_team() -> None:
    p = crowd()
    team = tuple(f"R{i}" for i in range(13))
    assert team_covers(p, "T1", team) and is_minimal_team(p, "T1", team)
    assert team_covers(p, "T1", (*team, "R13")) and not is_minimal_team(p, "T1", (*team, "R13"))
    assert not team_covers(p, "T1", team[:12])
    assert not team_covers(p, "T1", (*team[:12], "R0"))  # a robot twice
    assert not team_covers(p, "T1", (*team[:12], "nobody"))


@pytest.mark.parametrize("free", [[], ["R0"]])
def test_no_team_among_too_few_robots(free: list[str]) -> None:
    offer = offer_search(crowd(), "T1", free)
    assert offer.teams == () and offer.complete


def test_has_team_agrees_with_the_list() -> None:
    rng = np.random.default_rng(9)
    for p in small_problems():
        ids = [r.id for r in p.robots]
        for t in p.tasks:
            some = {r for r in ids if rng.random() < 0.5}
            assert has_team(p, t.id, some) is bool(cheapest_first(p, t.id, some))
    assert has_team(crowd(), "T1", [f"R{i}" for i in range(12)]) is False
    assert has_team(crowd(), "T1", [f"R{i}" for i in range(13)]) is True


def ten_capabilities(distinct_payloads: bool, max_team_size: int) -> dict:
    """40 robots, each with one of 10 capabilities; a task needing all 10 (teams of 10)."""
    caps = [f"c{i}" for i in range(10)]
    robots = [{"id": f"R{i + 1}", "capabilities": [caps[i % 10]], "payload": i + 1 if distinct_payloads else 1}
              for i in range(40)]
    return {"capabilities": caps, "robots": robots, "max_team_size": max_team_size,
            "tasks": [{"id": "T1", "duration": 5, "capabilities": caps, "payload": 5}]}


@pytest.mark.parametrize("distinct", [False, True])
def test_loading_decides_or_refuses_a_requirement_within_its_bound(distinct: bool) -> None:
    from robosched.errors import InputError
    from robosched.io import problem_from_dict

    t0 = time.perf_counter()
    with pytest.raises(InputError) as e:  # teams of at most 9 cannot hold 10 capabilities
        problem_from_dict({"kind": "coalition", "format_version": 1, **ten_capabilities(distinct, 9)})
    assert time.perf_counter() - t0 < 10.0
    # interchangeable robots are decided (no team); distinct payloads pass the search bound: refused, says so
    assert ("could not decide within" in str(e.value)) == distinct
    p = problem_from_dict({"kind": "coalition", "format_version": 1, **ten_capabilities(distinct, 10)})
    assert has_team(p, "T1", [r.id for r in p.robots]) is True
