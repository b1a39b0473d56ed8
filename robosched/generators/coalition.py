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
* objective ``weighted`` with ``resource_weight`` 0.1: robosched's own linear weight on
  the excess payload. It is *not* the paper's lambda = 0.1, which weighs the two imitation
  losses (L = L_exp + lambda L_non, Eqs. 15-16); the paper's Eq. (7) adds the normalised
  payload ratio with weight 1 (reported as ``paper_objective`` by
  :func:`robosched.validate.coalition.coalition_metrics`).

``failure``: Table II's set-up. Six robots ``R1..R6`` with payloads 14, 14, 12, 5, 5, 10,
all with both capabilities; seven tasks needing 16, 18, 20, 22, 24, 26, 28 (individually
uncompletable: only pairs can do them) plus 11 random tasks needing U{2..14}, 18 tasks in
all, 20% of the random ones with a dependency. Robot ``R1`` (the largest payload) fails at
a time drawn from U{T/4..T/2}, T = total duration / 6, but never before the longest task
that needs it could finish, so the instance stays feasible. The tasks of Table II have no
predecessors, so each can run before the failure.

``tiny``: 3 robots, 6 tasks, same distributions; small enough for exact-vs-exact tests.

``dbgm-table1-6r-18t``, ``dbgm-table1-6r-100t``, ``dbgm-table1-10r-100t``: the setting of the
paper's Table I, as far as the paper pins it down, for comparing numbers with it:

* unit durations (every task lasts 1). The paper gives no durations, but Table I's
  makespans (5.73 for 18 tasks on 6 robots, 21.05 for 100 on 6, 13.25 for 100 on 10) are
  a few times tasks/robots, as unit tasks give, and with unit tasks its IR column is
  exactly robots x MS - tasks in all nine cells (e.g. 6 x 21.05 - 100 = 26.30);
* one robot per task (``max_team_size`` 1): the expert's Eq. (8) assigns one robot to a
  task, Eq. (12) needs that robot's payload to cover the task's, and subteams are formed
  only for tasks no robot can do (Algorithm 2, line 4), which here never happen; the IR
  identity above also says no task of Table I occupied two robots;
* K = 2 capabilities; a robot has a random non-empty subset (every capability held by
  some robot); a task needs one capability (one-hot ``c^t``);
* payloads of robots and tasks ~ U{2..20}; a task that no single robot can do (capability
  and payload) is redrawn;
* 20% of the tasks (rounded) have a dependency, drawn as for the random presets (a DAG);
* objective ``weighted``, ``resource_weight`` 0.1 (see above; compare with the paper on
  the ``paper_*`` metrics).

:func:`table2_instance`: the instance of the paper's Table II (no preset: it is one fixed
instance): robots R1..R6 with payloads 14, 14, 12, 5, 5, 10 and both capabilities, tasks
needing 16, 18, 20, 22, 24, 26, 28 (no single robot can do any), unit durations, no
precedence, teams of 2; ``failed=True`` adds robot R1 failing at time 0 and allows teams
of 3, since without R1 no pair carries 28 (14 + 12 = 26).

:func:`scaling_instance`: instances of any size for speed and team-enumeration
measurements (Fig. 4): the Table I distributions with subteams of up to ``max_team_size``
and a share of heavy tasks that need a subteam.

Fleet scale (50-200 robots, teams of 3-4, mixed objectives, feasible by construction):
``50r-500t``, ``100r-1000t`` and ``200r-2000t``, drawn by :mod:`robosched.generators.coalition_scale`.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np

from robosched.problems.coalition import CoalitionProblem, CoalitionRobot, CoalitionTask, RobotFailure
from robosched.problems.coalition_teams import _minimal_teams

CAPABILITIES = ("mobility", "manipulation")
RANDOM_SIZES: dict[str, tuple[int, int]] = {"tiny": (3, 6), "6r-18t": (6, 18), "6r-100t": (6, 100), "10r-100t": (10, 100)}
FAILURE_PAYLOADS = (14, 14, 12, 5, 5, 10)
TABLE_II_REQUIRED = (16, 18, 20, 22, 24, 26, 28)
MAX_TEAM = 2
TABLE_I_SIZES: dict[str, tuple[int, int]] = {
    "dbgm-table1-6r-18t": (6, 18),
    "dbgm-table1-6r-100t": (6, 100),
    "dbgm-table1-10r-100t": (10, 100),
}
# Table II: the paper's minimum-payload subteam (1-based robot indices) for each required payload.
TABLE_II_PAPER_SUBTEAMS = ((3, 4), (1, 4), (3, 6), (3, 6), (1, 6), (1, 3), (1, 2))


def presets() -> dict[str, str]:
    out = {name: f"DBGM random: {r} robots, {t} tasks" for name, (r, t) in RANDOM_SIZES.items()}
    out["tiny"] = "3 robots, 6 tasks (DBGM distributions), for exact-vs-exact tests"
    out["failure"] = "DBGM Table II: payloads 14,14,12,5,5,10, tasks needing 16..28, robot R1 fails"
    for name, (r, t) in TABLE_I_SIZES.items():
        out[name] = f"DBGM Table I setting: {r} robots, {t} unit tasks, one robot per task"
    from robosched.generators import coalition_scale  # it imports _robots from here: imported at call time

    return out | coalition_scale.presets()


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


def table1_instance(rng: np.random.Generator, n_robots: int, n_tasks: int, name: str) -> CoalitionProblem:
    """The paper's Table I setting (module docstring): unit tasks, one robot per task."""
    robots = _robots(rng, n_robots)
    tasks = []
    for i in range(n_tasks):
        while True:
            cap = CAPABILITIES[int(rng.integers(0, len(CAPABILITIES)))]
            payload = int(rng.integers(2, 21))
            if any(cap in r.capabilities and r.payload >= payload for r in robots):
                break
        tasks.append(CoalitionTask(f"T{i + 1}", 1, frozenset({cap}), payload))
    return CoalitionProblem(
        capabilities=CAPABILITIES,
        robots=tuple(robots),
        tasks=tuple(tasks),
        precedence=tuple(_dependencies(rng, [t.id for t in tasks])),
        max_team_size=1,
        objective="weighted",
        resource_weight=0.1,
        name=name,
    )


def table2_instance(
    failed: bool = False, required: tuple[int, ...] = TABLE_II_REQUIRED, name: str | None = None
) -> CoalitionProblem:
    """The paper's Table II instance (module docstring); ``required``: the tasks' payloads
    (one task per entry, ids ``T<payload>``), e.g. ``(18,)`` for one row of the table."""
    robots = tuple(CoalitionRobot(f"R{i + 1}", frozenset(CAPABILITIES), p) for i, p in enumerate(FAILURE_PAYLOADS))
    tasks = tuple(CoalitionTask(f"T{w}", 1, frozenset({CAPABILITIES[0]}), w) for w in required)
    return CoalitionProblem(
        capabilities=CAPABILITIES,
        robots=robots,
        tasks=tasks,
        max_team_size=3 if failed else 2,
        failures=(RobotFailure("R1", 0),) if failed else (),
        objective="weighted",
        resource_weight=0.1,
        name=name or ("table2-r1-failed" if failed else "table2"),
    )


def scaling_instance(
    rng: np.random.Generator,
    n_robots: int,
    n_tasks: int,
    max_team_size: int,
    name: str,
    heavy_share: float = 0.2,
) -> CoalitionProblem:
    """Any size, for speed measurements: robots and light tasks as in Table I (payload
    U{2..20}, one capability, unit durations, 20% with a dependency); a ``heavy_share`` of
    the tasks need U{21..10 * (max_team_size + 1)} (a subteam), redrawn until some team of
    at most ``max_team_size`` robots can do them."""
    robots = _robots(rng, n_robots)
    masks = [sum(1 << k for k, c in enumerate(CAPABILITIES) if c in r.capabilities) for r in robots]
    payloads = [r.payload for r in robots]
    heavy_hi = 10 * (max_team_size + 1)
    tasks = []
    for i in range(n_tasks):
        heavy = max_team_size > 1 and rng.random() < heavy_share
        for attempt in range(1000):  # a heavy task falls back to a light one on too weak a team
            k = int(rng.integers(0, len(CAPABILITIES)))
            light = not heavy or attempt >= 100
            payload = int(rng.integers(2, 21)) if light else int(rng.integers(21, heavy_hi + 1))
            if _minimal_teams(masks, payloads, max_team_size, 1 << k, payload, first_only=True):
                break
        tasks.append(CoalitionTask(f"T{i + 1}", 1, frozenset({CAPABILITIES[k]}), payload))
    return CoalitionProblem(
        capabilities=CAPABILITIES,
        robots=tuple(robots),
        tasks=tuple(tasks),
        precedence=tuple(_dependencies(rng, [t.id for t in tasks])),
        max_team_size=max_team_size,
        objective="weighted",
        resource_weight=0.1,
        name=name,
    )


def generate_one(preset: str, rng: np.random.Generator, name: str) -> CoalitionProblem:
    from robosched.generators import coalition_scale

    if preset in coalition_scale.FLEET_PRESETS:  # fleet scale, feasible by construction
        return coalition_scale.generate_one(preset, rng, name)
    if preset == "failure":
        return failure_instance(rng, name)
    if preset in TABLE_I_SIZES:
        return table1_instance(rng, *TABLE_I_SIZES[preset], name)
    n_robots, n_tasks = RANDOM_SIZES[preset]
    return random_instance(rng, n_robots, n_tasks, name)
