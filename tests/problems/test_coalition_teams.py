"""Pruned, lazy team enumeration (``CoalitionProblem.feasible_teams``) against references.

Two references: a straightforward enumeration (every team of 1..max_team_size robots that
covers the task and has no covering proper subset, all subsets checked) and a copy of the
eager code that ``feasible_teams`` replaced (drop-one minimality, teams x tasks at load).
The pruned search must give the same teams in the same order on random small instances,
including corner cases (zero payloads, robots without capabilities, tasks needing several
capabilities or nothing, max_team_size above the number of robots).
"""

from __future__ import annotations

import time
from itertools import combinations

import numpy as np
import pytest

from robosched.errors import InputError
from robosched.generators import generate
from robosched.problems.coalition import CoalitionProblem, CoalitionRobot, CoalitionTask
from tests.helpers.legacy_teams import Teams, legacy_teams

CAPS = ("a", "b", "c")


def covers(problem: CoalitionProblem, team: tuple[str, ...], task: CoalitionTask) -> bool:
    caps: set[str] = set()
    for r in team:
        caps |= problem.robot(r).capabilities
    return task.capabilities <= caps and sum(problem.robot(r).payload for r in team) >= task.payload


def reference_teams(problem: CoalitionProblem, task_id: str) -> tuple[tuple[str, ...], ...]:
    """Every covering team with no covering proper non-empty subset (a single robot always
    counts), in ``combinations`` order by size."""
    task = problem.task(task_id)
    ids = [r.id for r in problem.robots]
    out = []
    for k in range(1, min(problem.max_team_size, len(ids)) + 1):
        for team in combinations(ids, k):
            if not covers(problem, team, task):
                continue
            if k > 1 and any(covers(problem, sub, task) for j in range(1, k) for sub in combinations(team, j)):
                continue
            out.append(team)
    return tuple(out)


def legacy(problem: CoalitionProblem) -> Teams:
    """The eager enumeration ``feasible_teams`` replaced, run to its end."""
    teams, _, share = legacy_teams(problem)  # no budget: it is never stopped
    assert teams is not None and share == 1.0
    return teams


def random_problem(rng: np.random.Generator) -> CoalitionProblem | None:
    n_robots = int(rng.integers(1, 8))
    n_caps = int(rng.integers(1, 4))
    caps = CAPS[:n_caps]
    hi = int(rng.integers(1, 12))
    robots = []
    for i in range(n_robots):
        held = frozenset(c for c in caps if rng.random() < 0.5)
        robots.append(CoalitionRobot(f"R{i}", held, int(rng.integers(0, hi + 1))))
    tasks = []
    for i in range(int(rng.integers(1, 7))):
        need = frozenset(c for c in caps if rng.random() < 0.4)
        tasks.append(CoalitionTask(f"T{i}", 1, need, int(rng.integers(0, 3 * hi + 1))))
    try:
        return CoalitionProblem(
            capabilities=caps,
            robots=tuple(robots),
            tasks=tuple(tasks),
            max_team_size=int(rng.integers(1, 6)),
            objective="weighted",
        )
    except InputError:
        return None


def test_matches_references_on_random_small_instances() -> None:
    rng = np.random.default_rng(2024)
    checked = refused = 0
    while checked < 400:
        p = random_problem(rng)
        if p is None:
            refused += 1
            continue
        eager = legacy(p)
        for t in p.tasks:
            got = p.feasible_teams(t.id)
            assert got == reference_teams(p, t.id), (p.to_dict(), t.id)
            assert got == eager[t.id], (p.to_dict(), t.id)
            assert got, "a loaded problem has a team for every task"
        checked += 1
    assert refused > 20  # the random draws also exercise tasks no team can do


def test_refusal_matches_reference() -> None:
    """A problem is refused at load exactly when some task has no team (reference)."""
    rng = np.random.default_rng(7)
    for _ in range(300):
        n = int(rng.integers(1, 6))
        robots = tuple(
            CoalitionRobot(f"R{i}", frozenset(c for c in CAPS if rng.random() < 0.4), int(rng.integers(0, 6)))
            for i in range(n)
        )
        task = CoalitionTask("T", 1, frozenset(c for c in CAPS if rng.random() < 0.3), int(rng.integers(0, 15)))
        size = int(rng.integers(1, 4))
        ok = any(
            {c for r in team for c in r.capabilities} >= task.capabilities
            and sum(r.payload for r in team) >= task.payload
            for k in range(1, min(size, n) + 1)
            for team in combinations(robots, k)
        )
        try:
            CoalitionProblem(capabilities=CAPS, robots=robots, tasks=(task,), max_team_size=size)
            assert ok
        except InputError:
            assert not ok


@pytest.mark.parametrize("preset", ["tiny", "6r-18t", "failure", "dbgm-table1-6r-18t"])
def test_matches_legacy_on_presets(preset: str) -> None:
    for p in generate("coalition", preset, 5, seed=3):
        eager = legacy(p)
        assert {t.id: p.feasible_teams(t.id) for t in p.tasks} == eager


def test_team_size_four_larger_instance_matches_reference() -> None:
    """12 robots, teams of 4, heavy tasks: many minimal teams of every size."""
    rng = np.random.default_rng(11)
    robots = tuple(
        CoalitionRobot(f"R{i}", frozenset(c for c in CAPS[:2] if rng.random() < 0.6), int(rng.integers(2, 21)))
        for i in range(12)
    )
    tasks = tuple(CoalitionTask(f"T{i}", 1, frozenset({CAPS[i % 2]}), int(rng.integers(2, 46))) for i in range(10))
    p = CoalitionProblem(capabilities=CAPS[:2], robots=robots, tasks=tasks, max_team_size=4)
    for t in p.tasks:
        assert p.feasible_teams(t.id) == reference_teams(p, t.id)


def test_loading_enumerates_nothing_and_is_fast_at_100_robots_teams_of_4() -> None:
    from robosched.generators.coalition import scaling_instance

    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    p = scaling_instance(rng, 100, 100, 4, "scale")
    loaded = time.perf_counter() - t0
    assert p._team_cache == {}  # nothing enumerated at load
    assert loaded < 5.0  # the eager code took minutes here (C(100, 4) ~ 3.9 million teams x tasks)
    teams = p.feasible_teams(p.tasks[0].id)
    assert teams and all(len(t) <= 4 for t in teams)
    assert p.feasible_teams(p.tasks[0].id) is teams  # cached


def test_shared_requirements_share_one_enumeration() -> None:
    robots = tuple(CoalitionRobot(f"R{i}", frozenset({"a"}), 3 + i) for i in range(5))
    tasks = (CoalitionTask("T1", 1, frozenset({"a"}), 9), CoalitionTask("T2", 4, frozenset({"a"}), 9))
    p = CoalitionProblem(capabilities=("a",), robots=robots, tasks=tasks, max_team_size=3)
    assert p.feasible_teams("T1") is p.feasible_teams("T2")
    assert len(p._team_cache) == 1


# ---------------------------------------------------------------- bounded team search
def crowd(n: int = 26, need: int = 13, failures: tuple = ()) -> CoalitionProblem:
    """``n`` unit-payload robots, one task needing ``need`` of them: C(26, 13) = 10,400,600
    minimal teams (a search listing them all ran past 15 s and grew by 45 MB/s)."""
    from robosched.problems.coalition import RobotFailure

    return CoalitionProblem(
        capabilities=("lift",),
        robots=tuple(CoalitionRobot(f"R{i}", frozenset({"lift"}), 1) for i in range(n)),
        tasks=(CoalitionTask("T2", 2, frozenset({"lift"}), 1), CoalitionTask("T1", 3, frozenset({"lift"}), need)),
        precedence=(("T2", "T1"),),
        max_team_size=n,
        failures=tuple(RobotFailure(r, t) for r, t in failures),
        name="crowd",
    )


def test_exact_models_restrict_a_task_with_too_many_teams_to_offered_ones() -> None:
    """13 of 26 robots: too many minimal teams to list, so the models take offered teams
    and claim optimal only at the bound over all teams (here met: 2 + 3, no excess)."""
    from robosched.result import Status
    from robosched.solve import solve

    p = crowd()
    assert p.many_teams("T1") and not p.many_teams("T2")
    for method in ("cpsat", "milp"):
        r = solve(p, method, time_limit=10)
        assert r.metrics["restricted_teams"] and "restricted team sets" in r.message
        assert r.status is Status.OPTIMAL and r.objective == r.bound == 5.0


@pytest.mark.parametrize("method", ["grp", "priority", "rand"])
def test_heuristics_offer_teams_lazily_within_the_limit(method: str) -> None:
    from robosched.result import Status
    from robosched.solve import solve

    t0 = time.perf_counter()
    r = solve(crowd(), method, time_limit=1)
    assert time.perf_counter() - t0 <= 3 * (1 + 1)
    assert r.status is Status.FEASIBLE
    team = next(a.robots for a in r.schedule.assignments if a.task == "T1")
    assert len(team) == 13


def test_failures_are_read_without_listing_every_team() -> None:
    """explain_infeasible proves with bounded searches: 13 robots fail at 1, so only 13
    are left for T1, which must wait for T2 (start 2): still feasible; with 14 failing, not."""
    from robosched.analysis.coalition import explain_infeasible

    assert explain_infeasible(crowd(failures=tuple((f"R{i}", 1) for i in range(13)))) is None
    reason = explain_infeasible(crowd(failures=tuple((f"R{i}", 1) for i in range(14))))
    assert reason is not None and "'T1'" in reason


def test_teams_among_is_bounded_and_agrees_with_the_full_list() -> None:
    p = crowd()
    some = p.teams_among("T1", [r.id for r in p.robots], 50)
    assert len(some) == 50 and all(len(t) == 13 and p.team_covers(t, "T1") for t in some)
    assert p.has_team_among("T1", [f"R{i}" for i in range(12)]) is False
    assert p.has_team_among("T1", [f"R{i}" for i in range(13)]) is True
    for q in generate("coalition", "6r-18t", 2, seed=5):
        for t in q.tasks:
            assert q.teams_among(t.id, [r.id for r in q.robots], 10**6) == q.feasible_teams(t.id)


def test_info_does_not_enumerate_teams(tmp_path) -> None:
    import json
    import subprocess
    import sys

    from robosched.io import problem_to_dict

    path = tmp_path / "crowd.json"
    path.write_text(json.dumps(problem_to_dict(crowd())))
    out = subprocess.run([sys.executable, "-m", "robosched", "info", str(path)], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    assert "1 need a subteam" in out.stdout
