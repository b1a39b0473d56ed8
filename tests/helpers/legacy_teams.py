"""The eager team enumeration ``CoalitionProblem`` ran at load before team search became
lazy, kept verbatim as a reference.

Shared by ``tests/problems/test_coalition_teams.py`` (the lazy ``feasible_teams`` must
give the same teams) and ``benchmarks/coalition_teams.py`` (its time, before and after)."""

from __future__ import annotations

import math
import time
from itertools import combinations

from robosched.problems.coalition import CoalitionProblem

Teams = dict[str, tuple[tuple[str, ...], ...]]


def legacy_teams(problem: CoalitionProblem, budget: float = math.inf) -> tuple[Teams | None, float, float]:
    """Every minimal team of 1..max_team_size robots for every task, by trying every
    combination against every task (a drop-one minimality check).

    Returns (the teams per task, or None where it ran past ``budget`` seconds; the seconds
    it took; the share of the combinations it went through)."""
    ids = [r.id for r in problem.robots]
    total = sum(math.comb(len(ids), k) for k in range(1, min(problem.max_team_size, len(ids)) + 1))
    out: dict[str, list[tuple[str, ...]]] = {t.id: [] for t in problem.tasks}
    done = 0
    t0 = time.perf_counter()
    for k in range(1, min(problem.max_team_size, len(ids)) + 1):
        for team in combinations(ids, k):
            for t in problem.tasks:
                if problem.team_covers(team, t.id) and not any(
                    problem.team_covers(tuple(m for m in team if m != x), t.id) for x in team if k > 1
                ):
                    out[t.id].append(team)
            done += 1
            if done % 2000 == 0 and time.perf_counter() - t0 > budget:
                return None, time.perf_counter() - t0, done / total
    return {k: tuple(v) for k, v in out.items()}, time.perf_counter() - t0, 1.0
