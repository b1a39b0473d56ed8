"""Which tasks a round of the search frees: four kinds of neighbourhood, and the adaptive
choice between them.

Why four kinds: each frees tasks that the others keep apart, and the makespan of a large
schedule falls only where the right tasks move together.

* ``window``: a short stretch of time on many robots (a slice of the schedule re-packed:
  tasks change robots and order within it);
* ``robots``: a long stretch of time on a few robots, one of them on the critical chain,
  others among the least loaded (load balancing);
* ``region``: the tasks nearest one place on the map within a band of time (the proximity
  rule's conflicts re-ordered);
* ``waits``: tasks tied by waits, grown from one along its waits and its robot's
  neighbours (a chain of precedences moved as a whole).

Every kind grows from a seed task, most often one on the critical chain (no other move
shortens the makespan; the rest only makes room). The free tasks may use only the
neighbourhood's robots: a task that may go to any of 50 robots is 50 optional intervals,
and a sub-model of that size no longer solves in a fraction of a second. :class:`AdaptiveChooser` takes each
kind in turn once, then draws kinds by weights that follow what each one gained.
"""

from __future__ import annotations

import math
import random
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from robosched.formulations.cpsat.temporal_lns.view import ScheduleView

KINDS = ("window", "robots", "region", "waits")
#: the chance that a neighbourhood grows from a task of the critical chain
CRITICAL_SEED = 0.7
#: a region's band of time, in neighbourhood sizes of tasks by start on either side of its seed
REGION_BAND = 4
#: a window's tasks per robot; the robots of a ``robots`` neighbourhood; the least loaded
#: robots a region or a wait chain may also use
WINDOW_TASKS_PER_ROBOT = 3
FEW_ROBOTS = 3
SPARE_ROBOTS = 2


@dataclass(frozen=True)
class Neighbourhood:
    """The tasks to free (``tasks``), and the robots they may use (``robots``; ``None``:
    every robot able to do them). ``kind`` names who proposed it."""

    kind: str
    tasks: frozenset[str]
    robots: frozenset[str] | None = None


def _seed(view: ScheduleView, rng: random.Random, among: list[str] | None = None) -> str:
    """A task to grow from: most often one of the critical chain (or of ``among``)."""
    pool = among if among else view.critical
    if pool and rng.random() < CRITICAL_SEED:
        return rng.choice(pool)
    return rng.choice(view.by_start)


def _idle_first(view: ScheduleView, rng: random.Random, but: set[str]) -> list[str]:
    """The robots outside ``but``, those whose last task ends first ahead (ties at random)."""
    def last_end(r: str) -> int:
        seq = view.by_robot[r]
        return view.rows[seq[-1]].end if seq else 0

    return sorted((r for r in view.problem.robots if r not in but), key=lambda r: (last_end(r), rng.random()))


def _slice(view: ScheduleView, robots: set[str], seed: str, size: int) -> list[str]:
    """The ``size`` tasks of ``robots`` nearest ``seed`` in start order."""
    tasks = [t for t in view.by_start if view.robot_of(t) in robots]
    if len(tasks) <= size:
        return tasks
    at = view.rows[seed].start
    near = min(range(len(tasks)), key=lambda i: abs(view.rows[tasks[i]].start - at))
    lo = max(0, min(near - size // 2, len(tasks) - size))
    return tasks[lo:lo + size]


def _cut(kind: str, view: ScheduleView, seed: str, size: int, k: int, rng: random.Random) -> Neighbourhood:
    """The tasks of ``k`` robots (the seed's, half of the rest among the least loaded, half
    at random) nearest the seed in time, free to trade among these robots."""
    home = view.robot_of(seed)
    idle = _idle_first(view, rng, {home})
    k = min(k, len(idle) + 1)
    spare = idle[: max(1, (k - 1) // 2)]
    rest = [r for r in idle if r not in spare]
    chosen = {home, *spare, *rng.sample(rest, min(len(rest), k - 1 - len(spare)))}
    return Neighbourhood(kind, frozenset(_slice(view, chosen, seed, size)), frozenset(chosen))


def window(view: ScheduleView, size: int, rng: random.Random) -> Neighbourhood:
    """A short stretch of time on many robots: about :data:`WINDOW_TASKS_PER_ROBOT` tasks
    on each of ``size / WINDOW_TASKS_PER_ROBOT`` robots, around a seed."""
    k = max(2, round(size / WINDOW_TASKS_PER_ROBOT))
    return _cut("window", view, _seed(view, rng), size, k, rng)


def robots(view: ScheduleView, size: int, rng: random.Random) -> Neighbourhood:
    """A long stretch of time on a few robots: the seed's, the least loaded and one at
    random (:data:`FEW_ROBOTS` in all), a slice around the seed where they hold more
    than ``size`` tasks."""
    return _cut("robots", view, _seed(view, rng), size, FEW_ROBOTS, rng)


def _with_spare(kind: str, view: ScheduleView, tasks: set[str], rng: random.Random) -> Neighbourhood:
    """``tasks`` free on the robots they use now, plus :data:`SPARE_ROBOTS` of the least loaded."""
    used = {view.robot_of(t) for t in tasks}
    return Neighbourhood(kind, frozenset(tasks), frozenset(used | set(_idle_first(view, rng, used)[:SPARE_ROBOTS])))


def region(view: ScheduleView, size: int, rng: random.Random) -> Neighbourhood:
    """The ``size`` located tasks nearest a seed's place, within a band of time around it."""
    problem = view.problem
    located = [t for t in view.critical if problem.task(t).location is not None]
    seed = _seed(view, rng, located)
    here = problem.task(seed).location
    if here is None:
        return window(view, size, rng)
    k = view.position[seed]
    band = view.by_start[max(0, k - REGION_BAND * size):k + REGION_BAND * size]

    def distance(t: str) -> float:
        loc = problem.task(t).location
        return math.inf if loc is None else math.dist(here, loc)

    near = sorted(band, key=lambda t: (distance(t), rng.random()))[:size]
    return _with_spare("region", view, set(near), rng)


def waits(view: ScheduleView, size: int, rng: random.Random) -> Neighbourhood:
    """Tasks tied by waits: from a seed with waits, along its waits first, then its robot's
    previous and next tasks, breadth first, to ``size`` tasks."""
    index = view.index
    tied = [t for t in view.critical if index.preds[t] or index.succs[t]]
    seed = _seed(view, rng, tied)
    if not (index.preds[seed] or index.succs[seed]):
        anywhere = [t for t in view.by_start if index.preds[t] or index.succs[t]]
        if not anywhere:
            return window(view, size, rng)
        seed = rng.choice(anywhere)
    chosen: set[str] = set()
    queue = deque([seed])
    while queue and len(chosen) < size:
        t = queue.popleft()
        if t in chosen:
            continue
        chosen.add(t)
        queue.extend(p for p, _ in index.preds[t])
        queue.extend(s for s, _ in index.succs[t])
        seq = view.by_robot[view.robot_of(t)]
        i = view.on_robot[t]
        queue.extend(seq[j] for j in (i - 1, i + 1) if 0 <= j < len(seq))
    return _with_spare("waits", view, chosen, rng)


Proposer = Callable[[ScheduleView, int, random.Random], Neighbourhood]
PROPOSERS: dict[str, Proposer] = {"window": window, "robots": robots, "region": region, "waits": waits}


class AdaptiveChooser:
    """Each kind once in turn, then kinds drawn by weights that follow their gains.

    A kind's weight moves towards each outcome's score (``decay`` of the way): 1 for a
    lower makespan, 0.3 for earlier ends alone, 0 for nothing; a floor keeps every kind
    drawn now and then, so one that starts to pay again is seen."""

    def __init__(self, rng: random.Random, kinds: tuple[str, ...] = KINDS, decay: float = 0.2,
                 floor: float = 0.05) -> None:
        self.rng, self.kinds, self.decay, self.floor = rng, kinds, decay, floor
        self.weights = dict.fromkeys(kinds, 1.0)
        self.turn = 0

    def pick(self) -> str:
        """The next kind."""
        if self.turn < len(self.kinds):
            self.turn += 1
            return self.kinds[self.turn - 1]
        return self.rng.choices(self.kinds, weights=[self.weights[k] for k in self.kinds])[0]

    def reward(self, kind: str, score: float) -> None:
        """Record one outcome of ``kind`` (a score in [0, 1])."""
        if kind in self.weights:
            w = self.weights[kind]
            self.weights[kind] = max(self.floor, w + self.decay * (score - w))


__all__ = ["KINDS", "PROPOSERS", "AdaptiveChooser", "Neighbourhood", "region", "robots", "waits", "window"]
