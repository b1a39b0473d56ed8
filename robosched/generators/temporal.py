"""Temporal instances drawn from ScheduleNet's distribution (``gen/mrc.py``).

Per task: a mean ~ U{1..10} and a gap ~ U{1..3}; its duration on each robot
~ U{max(1, mean-gap) .. min(mean+gap, 10)}. A deadline with probability 0.25, valued
U{1..round(10N/R)}; robosched refuses a deadline below the task's shortest duration (an
input error), so such a value is redrawn until it is at least that duration. A wait on
each ordered pair with probability 0.25/(N-1), valued U{1..10}. Locations uniform on a
3x3 grid (1-based cells); proximity: manhattan distance <= 1 (same or 4-adjacent cell).

As in ScheduleNet, an instance is redrawn until the waits are acyclic and the wait/deadline
network alone (durations at their per-task minimum) is consistent; the robots and the
proximity rule may still make it infeasible, which is a solver's finding, not an error.

Presets: ``small`` (16-20 tasks), ``medium`` (40-50), ``large`` (80-100). With a suffix
``-r2``, ``-r5`` or ``-r10`` the team size is fixed; the plain name draws it per instance
from U{2..5}, the range of the RoboGNN paper's experiments.

Beyond ScheduleNet's sizes (where CP-SAT's search is slow): ``xl`` (200 tasks)
and ``xxl`` (500 tasks), with ``-r10`` or ``-r20`` robots (the plain name draws 10 or
20). Drawn the same way, except that the map grows with the task count (a side of
``round(sqrt(N / 2))`` cells: 10x10 for 200 tasks, 16x16 for 500), so that the proximity
rule does not serialise the whole instance, and deadlines are drawn from
U{round(5N/R)..round(10N/R)} (ScheduleNet's upper end; its lower end of 1 would make
most large instances infeasible: a mean duration of 5.5 gives a mean load of 5.5N/R).

Warehouse scale (1,000-10,000 tasks, feasible by construction): ``t1k-r50``, ``t2k-r100``,
``t5k-r100`` and ``t10k-r200``, drawn by :mod:`robosched.generators.temporal_scale`.
"""

from __future__ import annotations

import numpy as np

from robosched.problems.common import find_cycle, topological_order
from robosched.problems.temporal import Proximity, TemporalProblem, TemporalTask, Wait

SIZES: dict[str, tuple[int, int]] = {"small": (16, 20), "medium": (40, 50), "large": (80, 100)}
TEAM_SIZES = (2, 5, 10)
SCALE_SIZES: dict[str, tuple[int, int]] = {"xl": (200, 200), "xxl": (500, 500)}
SCALE_TEAM_SIZES = (10, 20)
MAX_TRIES = 10_000


def presets() -> dict[str, str]:
    """Preset name -> one-line description."""
    out = {}
    for size, (lo, hi) in SIZES.items():
        out[size] = f"ScheduleNet {size}: {lo}-{hi} tasks, 2-5 robots"
        for r in TEAM_SIZES:
            out[f"{size}-r{r}"] = f"ScheduleNet {size}: {lo}-{hi} tasks, {r} robots"
    for size, (lo, _hi) in SCALE_SIZES.items():
        side = map_side(lo)
        out[size] = f"beyond ScheduleNet: {lo} tasks, 10 or 20 robots, {side}x{side} map"
        for r in SCALE_TEAM_SIZES:
            out[f"{size}-r{r}"] = f"beyond ScheduleNet: {lo} tasks, {r} robots, {side}x{side} map"
    from robosched.generators import temporal_scale  # it imports map_side from here: imported at call time

    return out | temporal_scale.presets()


def map_side(n_tasks: int) -> int:
    """The map's side: ScheduleNet's 3 up to its sizes, growing with the task count beyond."""
    return max(3, round(float(np.sqrt(n_tasks / 2))))


def _parse(preset: str) -> tuple[tuple[int, int], int | None]:
    size, _, robots = preset.partition("-r")
    return {**SIZES, **SCALE_SIZES}[size], (int(robots) if robots else None)


def _consistent(n: int, durations: list[list[int]], deadlines: dict[int, int], waits: list[tuple[int, int, int]]) -> bool:
    """Whether the wait/deadline STN alone admits a schedule (earliest times by longest path)."""
    ids = [str(i) for i in range(n)]
    order = topological_order(ids, ((str(a), str(b)) for a, b, _ in waits))
    preds: dict[int, list[tuple[int, int]]] = {i: [] for i in range(n)}
    for first, second, w in waits:
        preds[second].append((first, w))
    finish: dict[int, int] = {}
    for t in map(int, order):
        start = max((finish[p] + w for p, w in preds[t]), default=0)
        finish[t] = start + min(durations[t])
        if t in deadlines and finish[t] > deadlines[t]:
            return False
    return True


def sample(rng: np.random.Generator, n_tasks: int, n_robots: int, name: str, scale: bool = False) -> TemporalProblem:
    """One instance with ``n_tasks`` tasks and ``n_robots`` robots (``scale``: the map and
    deadlines of the presets beyond ScheduleNet's sizes, see the module docstring)."""
    side = map_side(n_tasks) if scale else 3
    robots = tuple(str(r) for r in range(n_robots))
    for _ in range(MAX_TRIES):
        durations = []
        for _t in range(n_tasks):
            mean = int(rng.integers(1, 11))
            gap = int(rng.integers(1, 4))
            lo, hi = max(1, mean - gap), min(mean + gap, 10)
            durations.append([int(v) for v in rng.integers(lo, hi + 1, size=n_robots)])
        dl_max = max(1, round(10 * n_tasks / n_robots))
        deadlines: dict[int, int] = {}
        for t in range(n_tasks):
            if rng.random() < 0.25:
                shortest = min(durations[t])
                d = int(rng.integers(round(5 * n_tasks / n_robots) if scale else 1, dl_max + 1))
                if d < shortest:  # redraw from the values >= shortest: uniform as by rejection
                    d = int(rng.integers(shortest, max(dl_max, shortest) + 1))
                deadlines[t] = d
        p_wait = 0.25 / max(1, n_tasks - 1)
        waits = []
        hits = rng.random((n_tasks, n_tasks)) < p_wait
        for i in range(n_tasks):
            for j in range(n_tasks):
                if i != j and hits[i, j]:
                    waits.append((j, i, int(rng.integers(1, 11))))  # i starts >= w after j finishes
        locations = rng.integers(1, side + 1, size=(n_tasks, 2))
        if find_cycle([str(i) for i in range(n_tasks)], ((str(a), str(b)) for a, b, _ in waits)):
            continue
        if not _consistent(n_tasks, durations, deadlines, waits):
            continue
        tasks = tuple(
            TemporalTask(
                id=str(t + 1),
                durations=dict(zip(robots, durations[t])),
                deadline=deadlines.get(t),
                location=(float(locations[t, 0]), float(locations[t, 1])),
            )
            for t in range(n_tasks)
        )
        return TemporalProblem(
            robots=robots,
            tasks=tasks,
            waits=tuple(Wait(first=str(a + 1), second=str(b + 1), wait=w) for a, b, w in waits),
            proximity=Proximity(threshold=1.0, metric="manhattan"),
            name=name,
        )
    raise RuntimeError(f"no consistent instance in {MAX_TRIES} draws")  # pragma: no cover


def generate_one(preset: str, rng: np.random.Generator, name: str) -> TemporalProblem:
    from robosched.generators import temporal_scale

    if preset in temporal_scale.SCALE_PRESETS:  # warehouse scale, feasible by construction
        return temporal_scale.generate_one(preset, rng, name)
    (lo, hi), robots = _parse(preset)
    scale = preset.partition("-r")[0] in SCALE_SIZES
    n_tasks = int(rng.integers(lo, hi + 1))
    if robots is None:
        robots = int(rng.choice(SCALE_TEAM_SIZES)) if scale else int(rng.integers(2, 6))
    return sample(rng, n_tasks, robots, name, scale=scale)
