"""Coalition instances after the DBGM paper (section IV-A and Table II).

Random presets ``6r-18t``, ``6r-100t``, ``10r-100t`` (robots x tasks):

* K = 2 capabilities, ``mobility`` and ``manipulation``; a robot has a random non-empty
  subset (every capability is held by some robot); a task needs one of them (the paper's
  one-hot ``c^t``);
* payloads of robots and tasks ~ U{2..20} (the paper's U(2, 20), integral here);
* 20% of the tasks (rounded) have a dependency: each such task gets one predecessor drawn
  among the tasks before it in a random order, so the precedence graph is a DAG;
* durations ~ U{1..10} (the paper does not state them; documented choice);
* subteams of at most 2 robots; a task that no robot or pair can do is redrawn;
* objective ``weighted`` with the paper's lambda = 0.1 as ``resource_weight``.

``failure``: Table II's set-up. Six robots ``R1..R6`` with payloads 14, 14, 12, 5, 5, 10,
all with both capabilities; seven tasks needing 16, 18, 20, 22, 24, 26, 28 (individually
uncompletable: only pairs can do them) plus 11 random tasks needing U{2..14}, 18 tasks in
all, 20% of the random ones with a dependency. Robot ``R1`` (the largest payload) fails at
a time drawn from U{T/4..T/2}, T = total duration / 6, but never before the longest task
that needs it could finish, so the instance stays feasible. The tasks of Table II have no
predecessors, so each can run before the failure.

``tiny``: 3 robots, 6 tasks, same distributions; small enough for exact-vs-exact tests.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from robosched.problems.coalition import CoalitionProblem, CoalitionRobot, CoalitionTask, RobotFailure

CAPABILITIES = ("mobility", "manipulation")
RANDOM_SIZES: dict[str, tuple[int, int]] = {"tiny": (3, 6), "6r-18t": (6, 18), "6r-100t": (6, 100), "10r-100t": (10, 100)}
FAILURE_PAYLOADS = (14, 14, 12, 5, 5, 10)
TABLE_II_REQUIRED = (16, 18, 20, 22, 24, 26, 28)
MAX_TEAM = 2


def presets() -> dict[str, str]:
    out = {name: f"DBGM random: {r} robots, {t} tasks" for name, (r, t) in RANDOM_SIZES.items()}
    out["tiny"] = "3 robots, 6 tasks (DBGM distributions), for exact-vs-exact tests"
    out["failure"] = "DBGM Table II: payloads 14,14,12,5,5,10, tasks needing 16..28, robot R1 fails"
    return out


def _robots(rng: np.random.Generator, n: int) -> list[CoalitionRobot]:
    while True:
        caps = []
        for _ in range(n):
            mask = int(rng.integers(1, 4))  # 1, 2 or 3: a non-empty subset of 2 capabilities
            caps.append(frozenset(c for k, c in enumerate(CAPABILITIES) if mask >> k & 1))
        if frozenset().union(*caps) == frozenset(CAPABILITIES):
            break
    payloads = rng.integers(2, 21, size=n)
    return [CoalitionRobot(f"R{i + 1}", caps[i], int(payloads[i])) for i in range(n)]


def _doable(robots: list[CoalitionRobot], cap: str, payload: int) -> bool:
    """Whether some robot or pair (at most MAX_TEAM) covers the capability and payload."""
    for k in range(1, MAX_TEAM + 1):
        for team in combinations(robots, k):
            if any(cap in r.capabilities for r in team) and sum(r.payload for r in team) >= payload:
                return True
    return False


def _random_task(rng: np.random.Generator, robots: list[CoalitionRobot], tid: str, payload_hi: int = 20) -> CoalitionTask:
    while True:
        cap = CAPABILITIES[int(rng.integers(0, len(CAPABILITIES)))]
        payload = int(rng.integers(2, payload_hi + 1))
        if _doable(robots, cap, payload):
            return CoalitionTask(tid, int(rng.integers(1, 11)), frozenset({cap}), payload)


def _dependencies(rng: np.random.Generator, ids: list[str]) -> list[tuple[str, str]]:
    """20% of ``ids`` (rounded) get one predecessor earlier in a random order: a DAG."""
    if len(ids) < 2:
        return []
    order = [ids[i] for i in rng.permutation(len(ids))]
    k = min(round(0.2 * len(ids)), len(ids) - 1)
    dependent = sorted(int(p) for p in rng.choice(np.arange(1, len(ids)), size=k, replace=False))
    return [(order[int(rng.integers(0, pos))], order[pos]) for pos in dependent]


def random_instance(rng: np.random.Generator, n_robots: int, n_tasks: int, name: str) -> CoalitionProblem:
    robots = _robots(rng, n_robots)
    tasks = [_random_task(rng, robots, f"T{i + 1}") for i in range(n_tasks)]
    return CoalitionProblem(
        capabilities=CAPABILITIES,
        robots=tuple(robots),
        tasks=tuple(tasks),
        precedence=tuple(_dependencies(rng, [t.id for t in tasks])),
        max_team_size=MAX_TEAM,
        objective="weighted",
        resource_weight=0.1,
        name=name,
    )


def failure_instance(rng: np.random.Generator, name: str) -> CoalitionProblem:
    robots = [CoalitionRobot(f"R{i + 1}", frozenset(CAPABILITIES), p) for i, p in enumerate(FAILURE_PAYLOADS)]
    tasks = [
        CoalitionTask(f"T{i + 1}", int(rng.integers(1, 11)), frozenset({CAPABILITIES[int(rng.integers(0, 2))]}), req)
        for i, req in enumerate(TABLE_II_REQUIRED)
    ]
    extra = [_random_task(rng, robots, f"T{len(tasks) + i + 1}", payload_hi=14) for i in range(18 - len(tasks))]
    tasks += extra
    total = sum(t.duration for t in tasks)
    t_scale = total / len(robots)
    fail_at = int(rng.integers(max(1, round(t_scale / 4)), max(2, round(t_scale / 2)) + 1))
    # Task needing 28 can only be done by R1+R2: it must fit before R1 fails.
    needs_r1 = max(t.duration for t in tasks if t.payload > 26)
    fail_at = max(fail_at, needs_r1)
    return CoalitionProblem(
        capabilities=CAPABILITIES,
        robots=tuple(robots),
        tasks=tuple(tasks),
        precedence=tuple(_dependencies(rng, [t.id for t in extra])),
        max_team_size=MAX_TEAM,
        failures=(RobotFailure("R1", fail_at),),
        objective="weighted",
        resource_weight=0.1,
        name=name,
    )


def generate_one(preset: str, rng: np.random.Generator, name: str) -> CoalitionProblem:
    if preset == "failure":
        return failure_instance(rng, name)
    n_robots, n_tasks = RANDOM_SIZES[preset]
    return random_instance(rng, n_robots, n_tasks, name)
