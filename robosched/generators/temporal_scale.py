"""Warehouse-scale temporal instances (1,000-10,000 tasks), feasible by construction.

Presets: ``t1k-r50`` (1,000 tasks, 50 robots), ``t2k-r100`` (2,000, 100), ``t5k-r100``
(5,000, 100) and ``t10k-r200`` (10,000, 200). Why a recipe of their own: the xl/xxl draw
(:mod:`robosched.generators.temporal`) redraws an instance until its waits and deadlines
alone are consistent, but the robots and the proximity rule may still leave no schedule,
so a benchmark on it would partly measure luck. Here a *witness* schedule is built while
drawing and the deadlines are placed at or after its finish times, so every instance has
a schedule. The witness is not written to the file (:func:`draw_with_witness` returns it,
for tests).

The recipe, for N tasks and R robots:

- Durations as ScheduleNet: per task a mean ~ U{1..10} and a gap ~ U{1..3}; its duration
  on each robot ~ U{max(1, mean-gap) .. min(mean+gap, 10)}. Every robot can do every task.
- Locations uniform on a side x side grid of cells (1-based), side = round(sqrt(N / 2))
  as for xl/xxl (22, 32, 50, 71), so about two tasks share a cell; proximity: manhattan
  distance <= 1 (the same or a 4-adjacent cell).
- Waits as ScheduleNet: each ordered pair with probability 0.25/(N-1) (about N/4 waits),
  valued U{1..10}; the waits alone are redrawn until they are acyclic. The pairs are drawn
  as a binomial count of distinct ordered pairs, never as an N x N matrix.
- Witness: a list schedule over time steps. At each integer time, the free robots take
  ready tasks (every wait's first task done, plus its wait) whose neighbouring cells
  (manhattan <= 1) hold no running task, by priority: the longest chain of waits and
  shortest durations from the task to the end, then a random tie-break; each takes the
  free robot on which it is shortest. It respects the robots, the proximity rule and
  every drawn wait, so no wait is dropped.
- Deadlines: each task with probability 0.25 gets the deadline ``witness finish + slack``,
  slack ~ U{0 .. round(5N/R)} (the width of the xl/xxl deadline window, U{5N/R..10N/R},
  placed at the witness's finish instead of at 5N/R, where most draws would not bind).

Every step is a numpy operation over the tasks or one pass over the waits; the witness
costs one vectorised step per time unit plus one short loop per started task, so a
``t10k-r200`` instance is drawn in seconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from robosched.generators.temporal import map_side as side
from robosched.problems.common import find_cycle, topological_order
from robosched.problems.temporal import Proximity, TemporalProblem, TemporalTask, Wait

SCALE_PRESETS: dict[str, tuple[int, int]] = {
    "t1k-r50": (1000, 50),
    "t2k-r100": (2000, 100),
    "t5k-r100": (5000, 100),
    "t10k-r200": (10000, 200),
}
DEADLINE_SHARE = 0.25  # the share of tasks with a deadline (ScheduleNet's)
WAITS_PER_TASK = 0.25  # ScheduleNet's 0.25/(N-1) per ordered pair
PROXIMITY = Proximity(threshold=1.0, metric="manhattan")
# the cells within PROXIMITY of a cell: on an integer grid, manhattan <= 1 is the cell and its 4 neighbours
NEAR_CELLS = ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))
MAX_WAIT_DRAWS = 1000


@dataclass(frozen=True)
class Witness:
    """A feasible schedule of a drawn instance, by task index (task ``str(i + 1)``)."""

    robot: np.ndarray  # robot index per task
    start: np.ndarray
    finish: np.ndarray


def presets() -> dict[str, str]:
    """Preset name -> one-line description."""
    return {
        name: f"warehouse scale: {n} tasks, {r} robots, {side(n)}x{side(n)} map, feasible by construction"
        for name, (n, r) in SCALE_PRESETS.items()
    }


def generate_one(preset: str, rng: np.random.Generator, name: str) -> TemporalProblem:
    """One instance of ``preset`` (a key of :data:`SCALE_PRESETS`)."""
    n_tasks, n_robots = SCALE_PRESETS[preset]
    return draw_with_witness(rng, n_tasks, n_robots, name)[0]


def draw_with_witness(
    rng: np.random.Generator, n_tasks: int, n_robots: int, name: str
) -> tuple[TemporalProblem, Witness]:
    """An instance drawn by the module's recipe and the witness schedule that proves it feasible.

    Parameters
    ----------
    rng : numpy.random.Generator
        The instance's random stream.
    n_tasks, n_robots : int
        Its size (``n_tasks >= 2``, ``n_robots >= 1``).
    name : str
        The problem's name.

    Returns
    -------
    tuple[TemporalProblem, Witness]
        The instance, and a schedule of it meeting every constraint (not part of the instance).
    """
    means = rng.integers(1, 11, size=n_tasks)
    gaps = rng.integers(1, 4, size=n_tasks)
    lo, hi = np.maximum(1, means - gaps), np.minimum(means + gaps, 10)
    durations = rng.integers(lo[:, None], hi[:, None] + 1, size=(n_tasks, n_robots))
    cells = rng.integers(1, side(n_tasks) + 1, size=(n_tasks, 2))
    waits = _draw_waits(rng, n_tasks)
    witness = _witness(rng, durations, cells, waits)
    has_deadline = rng.random(n_tasks) < DEADLINE_SHARE
    slack = rng.integers(0, round(5 * n_tasks / n_robots) + 1, size=n_tasks)
    deadlines = np.where(has_deadline, witness.finish + slack, -1)
    return _problem(name, durations, cells, waits, deadlines), witness


def _draw_waits(rng: np.random.Generator, n: int) -> np.ndarray:
    """Rows (first, second, wait): distinct ordered pairs, each with probability
    ``WAITS_PER_TASK / (n - 1)``, redrawn until acyclic."""
    pairs = n * (n - 1)
    for _ in range(MAX_WAIT_DRAWS):
        k = int(rng.binomial(pairs, WAITS_PER_TASK / (n - 1)))
        q = np.sort(rng.choice(pairs, size=k, replace=False))
        second, rest = np.divmod(q, n - 1)
        first = rest + (rest >= second)  # skip the pair (i, i)
        rows = np.stack([first, second, rng.integers(1, 11, size=k)], axis=1)
        ids = [str(i) for i in range(n)]
        if not find_cycle(ids, ((str(a), str(b)) for a, b, _ in rows.tolist())):
            return rows
    raise RuntimeError(f"no acyclic waits in {MAX_WAIT_DRAWS} draws")  # pragma: no cover


def _priority(rng: np.random.Generator, durations: np.ndarray, waits: np.ndarray) -> np.ndarray:
    """Task indices, most urgent first: the longest chain of waits (shortest durations plus
    waits) from each task to the end, ties broken at random."""
    n = len(durations)
    tail = durations.min(axis=1).astype(np.int64)
    succ: dict[int, list[tuple[int, int]]] = {}
    for a, b, w in waits.tolist():
        succ.setdefault(a, []).append((b, w))
    order = topological_order([str(i) for i in range(n)], ((str(a), str(b)) for a, b, _ in waits.tolist()))
    own = tail.copy()
    for t in map(int, reversed(order)):
        for b, w in succ.get(t, ()):
            tail[t] = max(tail[t], own[t] + w + tail[b])
    return np.lexsort((rng.random(n), -tail))


def _witness(rng: np.random.Generator, durations: np.ndarray, cells: np.ndarray, waits: np.ndarray) -> Witness:
    """The list schedule of the module docstring (robots, proximity and waits all met)."""
    n, r = durations.shape
    order = _priority(rng, durations, waits)
    succ: dict[int, list[tuple[int, int]]] = {}
    n_pred = np.zeros(n, dtype=np.int64)
    for a, b, w in waits.tolist():
        succ.setdefault(a, []).append((b, w))
        n_pred[b] += 1
    ready_at = np.zeros(n, dtype=np.int64)
    start = np.full(n, -1, dtype=np.int64)
    finish = np.full(n, -1, dtype=np.int64)
    robot = np.full(n, -1, dtype=np.int64)
    robot_free = np.zeros(r, dtype=np.int64)
    cx, cy = cells[:, 0] + 1, cells[:, 1] + 1  # a margin of one empty cell around the map
    busy = np.zeros((int(cells.max()) + 3,) * 2, dtype=np.int64)  # latest finish in each cell
    near = [(cx + dx, cy + dy) for dx, dy in NEAR_CELLS]
    t, left = 0, n
    while left:
        free = np.flatnonzero(robot_free <= t)
        if free.size:
            blocked = np.maximum.reduce([busy[x, y] for x, y in near]) > t
            ok = (start < 0) & (n_pred == 0) & (ready_at <= t) & ~blocked
            for c in order[ok[order]].tolist():
                x, y = cx[c], cy[c]
                if max(busy[x + dx, y + dy] for dx, dy in NEAR_CELLS) > t:
                    continue  # a task started at this step is next to it
                k = int(np.argmin(durations[c, free]))
                rr = int(free[k])
                end = t + int(durations[c, rr])
                start[c], finish[c], robot[c] = t, end, rr
                busy[x, y] = max(busy[x, y], end)
                robot_free[rr] = end
                left -= 1
                for b, w in succ.get(c, ()):
                    n_pred[b] -= 1
                    ready_at[b] = max(ready_at[b], end + w)
                free = np.delete(free, k)
                if not free.size:
                    break
        t += 1
    return Witness(robot=robot, start=start, finish=finish)


def _problem(
    name: str, durations: np.ndarray, cells: np.ndarray, waits: np.ndarray, deadlines: np.ndarray
) -> TemporalProblem:
    """The instance with ids as the ScheduleNet-style generator writes them: robots ``0..R-1``, tasks ``1..N``."""
    robots = tuple(str(i) for i in range(durations.shape[1]))
    tasks = tuple(
        TemporalTask(
            id=str(i + 1),
            durations=dict(zip(robots, row, strict=True)),
            deadline=d if d >= 0 else None,
            location=(float(x), float(y)),
        )
        for i, (row, d, (x, y)) in enumerate(zip(durations.tolist(), deadlines.tolist(), cells.tolist(), strict=True))
    )
    return TemporalProblem(
        robots=robots,
        tasks=tasks,
        waits=tuple(Wait(first=str(a + 1), second=str(b + 1), wait=w) for a, b, w in waits.tolist()),
        proximity=PROXIMITY,
        name=name,
    )


__all__ = ["SCALE_PRESETS", "Witness", "draw_with_witness", "generate_one", "presets"]
