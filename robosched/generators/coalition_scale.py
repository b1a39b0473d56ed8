"""Fleet-scale coalition instances (50-200 robots, 500-2,000 tasks), feasible by construction.

Presets: ``50r-500t`` (teams of at most 3), ``100r-1000t`` (4) and ``200r-2000t`` (4).
Why a recipe of its own: :func:`robosched.generators.coalition.scaling_instance` draws unit
tasks of one objective, and checks each heavy task with a team search; here durations,
releases and the objective vary as in the field, and every check is a closed form over
sorted payloads, so a 2,000-task instance is drawn in well under a second.

The recipe, for R robots, N tasks and team size m:

- Robots as the DBGM presets: capabilities a random non-empty subset of ``mobility`` and
  ``manipulation`` (each held by some robot), payload ~ U{2..20}. No failures.
- Each task needs one capability (the paper's one-hot) and lasts U{1..10}.
- A :data:`HEAVY_SHARE` of the tasks are heavy: a team size k ~ U{2..m} is drawn and the
  payload ~ U{20(k-1)+1 .. 20(k-1)+10}, so no k-1 robots (payloads <= 20) carry it; the
  other tasks need U{2..20}. A payload above what the best k robots with the capability
  can carry (:func:`best_payloads`) is lowered to it when that is still above 20(k-1),
  else k is lowered: every task has a team of at most m robots among the robots, none of
  which ever fails, which is all feasibility asks here (releases only delay, and the
  precedence graph is acyclic).
- 20% of the tasks (rounded) get one predecessor earlier in a random order (a DAG, as
  the DBGM presets).
- A :data:`RELEASE_SHARE` of the tasks arrive late: release ~ U{1 .. L/2}, where L is the
  work divided by the robots, sum(duration x k) / R (a makespan scale).
- Objective per instance, uniform among ``makespan``, ``resource_cost`` and ``weighted``;
  a weighted instance draws ``resource_weight`` from :data:`WEIGHTS`.

:func:`draw_with_witness` also returns a witness schedule (a list schedule over the tasks
in a precedence order, each on the earliest-free robots that cover it), which the tests
hand to the validator; it is not written to the file.
"""

from __future__ import annotations

import numpy as np

from robosched.generators.coalition import CAPABILITIES, _dependencies, _robots
from robosched.problems.coalition import CoalitionProblem, CoalitionRobot, CoalitionTask
from robosched.problems.common import topological_order
from robosched.problems.schedule import Assignment, Schedule

# preset -> (robots, tasks, max_team_size)
FLEET_PRESETS: dict[str, tuple[int, int, int]] = {
    "50r-500t": (50, 500, 3),
    "100r-1000t": (100, 1000, 4),
    "200r-2000t": (200, 2000, 4),
}
HEAVY_SHARE = 0.3
RELEASE_SHARE = 0.2
OBJECTIVES = ("makespan", "resource_cost", "weighted")
WEIGHTS = (0.05, 0.1, 0.25, 0.5, 1.0)
LIGHT_MAX = 20  # the largest robot payload, so the largest payload one robot may carry
HEAVY_SPAN = 10  # a heavy task of team size k needs 20(k-1) + U{1..HEAVY_SPAN}


def presets() -> dict[str, str]:
    """Preset name -> one-line description."""
    return {
        name: f"coalition fleet: {r} robots, {n} tasks, teams of at most {m}, mixed objectives, feasible by construction"
        for name, (r, n, m) in FLEET_PRESETS.items()
    }


def generate_one(preset: str, rng: np.random.Generator, name: str) -> CoalitionProblem:
    """One instance of ``preset`` (a key of :data:`FLEET_PRESETS`)."""
    return draw_with_witness(rng, *FLEET_PRESETS[preset], name)[0]


def best_payloads(robots: list[CoalitionRobot], capability: str, m: int) -> list[int]:
    """``out[k - 1]``: the most payload k robots (k = 1..m) carry when one of them has
    ``capability`` (0 when no robot has it): the k largest payloads if one of them has it,
    else the k-1 largest plus the largest capable one. Exact, since a task needs one
    capability; what a heavy task may ask for."""
    order = sorted(robots, key=lambda r: -r.payload)
    capable = [r.payload for r in order if capability in r.capabilities]
    if not capable:
        return [0] * m
    out = []
    for k in range(1, m + 1):
        top = order[:k]
        if any(capability in r.capabilities for r in top):
            out.append(sum(r.payload for r in top))
        else:
            out.append(sum(r.payload for r in top[: k - 1]) + capable[0])
    return out


def _task(rng: np.random.Generator, tid: str, best: dict[str, list[int]], m: int) -> tuple[CoalitionTask, int]:
    """One task and the team size it was drawn for (the module docstring's recipe)."""
    cap = CAPABILITIES[int(rng.integers(0, len(CAPABILITIES)))]
    duration = int(rng.integers(1, 11))
    k = int(rng.integers(2, m + 1)) if m > 1 and rng.random() < HEAVY_SHARE else 1
    while k > 1 and best[cap][k - 1] <= LIGHT_MAX * (k - 1):  # the best k cannot carry a heavy load
        k -= 1
    if k == 1:
        payload = min(int(rng.integers(2, LIGHT_MAX + 1)), best[cap][m - 1])
    else:
        low = LIGHT_MAX * (k - 1)
        payload = min(low + int(rng.integers(1, HEAVY_SPAN + 1)), best[cap][k - 1])
    return CoalitionTask(tid, duration, frozenset({cap}), payload), k


def draw_with_witness(
    rng: np.random.Generator, n_robots: int, n_tasks: int, max_team_size: int, name: str
) -> tuple[CoalitionProblem, Schedule]:
    """One fleet instance and a feasible schedule of it (the witness).

    Parameters
    ----------
    rng : the random stream (one instance's, see :func:`robosched.generators.rng_for`).
    n_robots, n_tasks, max_team_size : the sizes (a preset's, or any for tests).
    name : the instance's name.

    Returns
    -------
    (problem, witness) : the instance, and a schedule of it the validator accepts.
    """
    robots = _robots(rng, n_robots)
    best = {c: best_payloads(robots, c, max_team_size) for c in CAPABILITIES}
    drawn = [_task(rng, f"T{i + 1}", best, max_team_size) for i in range(n_tasks)]
    scale = sum(t.duration * k for t, k in drawn) / n_robots
    late = rng.random(n_tasks) < RELEASE_SHARE
    release_hi = max(1, round(scale / 2))
    tasks = [
        CoalitionTask(t.id, t.duration, t.capabilities, t.payload, int(rng.integers(1, release_hi + 1)))
        if late[i] else t
        for i, (t, _k) in enumerate(drawn)
    ]
    objective = OBJECTIVES[int(rng.integers(0, len(OBJECTIVES)))]
    weight = float(WEIGHTS[int(rng.integers(0, len(WEIGHTS)))]) if objective == "weighted" else 0.1
    problem = CoalitionProblem(
        capabilities=CAPABILITIES,
        robots=tuple(robots),
        tasks=tuple(tasks),
        precedence=tuple(_dependencies(rng, [t.id for t in tasks])),
        max_team_size=max_team_size,
        objective=objective,  # type: ignore[arg-type]
        resource_weight=weight,
        name=name,
    )
    return problem, witness_schedule(problem)


def _completable(team: list[CoalitionRobot], by_payload: list[CoalitionRobot], cap: str, need: int, m: int) -> bool:
    """Whether the best robots outside ``team`` (``by_payload``: all, largest payload first)
    can make it a covering team of at most ``m``: the largest fill, as in :func:`best_payloads`."""
    slots = m - len(team)
    if slots < 0:
        return False
    inside = {r.id for r in team}
    rest = []
    for r in by_payload:
        if len(rest) == slots:
            break
        if r.id not in inside:
            rest.append(r)
    have = sum(r.payload for r in team)
    if any(cap in r.capabilities for r in (*team, *rest)):
        return have + sum(r.payload for r in rest) >= need
    capable = next((r for r in by_payload if r.id not in inside and cap in r.capabilities), None)
    if capable is None or slots == 0:
        return False
    return have + capable.payload + sum(r.payload for r in rest[: slots - 1]) >= need


def _witness_team(problem: CoalitionProblem, task: CoalitionTask, free_at: dict[str, int]) -> tuple[str, ...]:
    """A covering team of at most ``max_team_size`` robots: robots by earliest free time (then
    larger payload), each taken when the team stays completable (:func:`_completable`), until
    it covers; then pruned of members it does not need. Greedy but complete: a robot of some
    completion, met earlier, would have been taken, so the scan always ends covering."""
    cap = next(iter(task.capabilities))
    m = problem.max_team_size
    by_payload = sorted(problem.robots, key=lambda r: (-r.payload, r.id))
    team: list[CoalitionRobot] = []
    for r in sorted(problem.robots, key=lambda r: (free_at[r.id], -r.payload, r.id)):
        if _completable([*team, r], by_payload, cap, task.payload, m):
            team.append(r)
            if problem.team_covers(tuple(x.id for x in team), task.id):
                break
    ids = tuple(r.id for r in team)
    for rid in sorted(ids, key=lambda x: problem.robot(x).payload):
        smaller = tuple(x for x in ids if x != rid)
        if smaller and problem.team_covers(smaller, task.id):
            ids = smaller
    return ids


def witness_schedule(problem: CoalitionProblem) -> Schedule:
    """A list schedule: tasks in a precedence order, each as early as its release, its
    predecessors and its team (:func:`_witness_team`) allow. Feasible for any instance
    without failures whose tasks have a team."""
    free_at = {r.id: 0 for r in problem.robots}
    preds: dict[str, list[str]] = {t.id: [] for t in problem.tasks}
    for a, b in problem.precedence:
        preds[b].append(a)
    end: dict[str, int] = {}
    rows = []
    for tid in topological_order([t.id for t in problem.tasks], problem.precedence):
        task = problem.task(tid)
        team = _witness_team(problem, task, free_at)
        start = max([task.release, *(end[p] for p in preds[tid]), *(free_at[r] for r in team)])
        end[tid] = start + task.duration
        for r in team:
            free_at[r] = end[tid]
        rows.append(Assignment(tid, team, start, end[tid]))
    return Schedule(tuple(rows))
