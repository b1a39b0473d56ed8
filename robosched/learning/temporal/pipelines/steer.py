"""The learned dispatcher steering the CP-SAT neighbourhood search (``dispatch+lns``).

Why regret: the dispatcher records, for every pair it appended, how far its score stood
above the best pair of another task (:class:`~robosched.learning.temporal.dispatch_policy.Decision`).
A small margin is a choice the policy was unsure of; a pair from the unscored rest of the
table (margin ``-inf``) is one it did not choose at all. Those are the decisions worth
re-opening, so :class:`DoubtChooser` grows neighbourhoods from them: a seed among the
critical chain's tasks (most often), drawn by doubt, and the most doubtful tasks near it
in time on the seed's robot and the robots that hold most doubt there, plus the least
loaded one.

Doubt is a task's rank by margin (0: the surest, 1: the least sure), so the network's
score scale does not matter. The chooser shares the rounds with the engine's own adaptive
choice: each side's weight follows its outcomes (as
:class:`~robosched.formulations.cpsat.temporal_lns.neighbourhoods.AdaptiveChooser` does
for kinds), so steering that stops paying is drawn less. Every draw comes from the
engine's seeded ``rng``: the same seed gives the same neighbourhoods.
"""

from __future__ import annotations

import math
import random
from collections.abc import Iterable

from robosched.formulations.cpsat.temporal_lns.neighbourhoods import Neighbourhood
from robosched.formulations.cpsat.temporal_lns.view import ScheduleView
from robosched.problems.temporal import TemporalProblem

KIND = "doubt"
#: the chance a steered neighbourhood grows from the critical chain (else from any task)
CRITICAL_SEED = 0.7
#: the band of time a neighbourhood is cut from: this many sizes of tasks by start on either side
BAND = 3
#: robots a steered neighbourhood uses besides the seed's (by doubt), and the least loaded added
DOUBT_ROBOTS = 3
SPARE_ROBOTS = 1


def doubts(problem: TemporalProblem, decisions: Iterable[tuple[int, float]]) -> dict[str, float]:
    """Each task's doubt in [0, 1] from ``(task index, regret)`` pairs: its rank by regret,
    lowest regret (``-inf`` first) the most doubtful; tasks without a decision get 0.5."""
    ids = problem.task_ids
    rows = sorted(((-math.inf if math.isnan(r) else r), t) for t, r in decisions)
    n = len(rows)
    out = dict.fromkeys(ids, 0.5)
    for k, (_, t) in enumerate(rows):
        out[ids[t]] = 1.0 - k / max(1, n - 1) if n > 1 else 1.0
    return out


class DoubtChooser:
    """A ``choose`` for :func:`~robosched.formulations.cpsat.temporal_lns.improve`: a
    neighbourhood of doubtful tasks, or ``None`` (the engine's own choice) by the two
    sides' weights.

    Parameters
    ----------
    doubt
        Each task's doubt (:func:`doubts`).
    decay, floor
        How far a side's weight moves towards each outcome's score, and its least weight.
    """

    def __init__(self, doubt: dict[str, float], decay: float = 0.2, floor: float = 0.05) -> None:
        self.doubt, self.decay, self.floor = doubt, decay, floor
        self.weights = {KIND: 1.0, "default": 1.0}
        self.steered = 0

    def __call__(self, view: ScheduleView, size: int, rng: random.Random) -> Neighbourhood | None:
        w = self.weights
        if rng.random() >= w[KIND] / (w[KIND] + w["default"]):
            return None
        self.steered += 1
        return self.propose(view, size, rng)

    def propose(self, view: ScheduleView, size: int, rng: random.Random) -> Neighbourhood:
        """The ``size`` most doubtful tasks near a doubtful seed, on a few robots."""
        seed = self._seed(view, rng)
        k = view.position[seed]
        band = view.by_start[max(0, k - BAND * size):k + BAND * size + 1]
        home = view.robot_of(seed)
        held: dict[str, float] = {}
        for t in band:
            held[view.robot_of(t)] = held.get(view.robot_of(t), 0.0) + self.doubt.get(t, 0.5)
        others = sorted((r for r in held if r != home), key=lambda r: (-held[r], r))[:DOUBT_ROBOTS]
        robots = {home, *others}
        idle = sorted((r for r in view.problem.robots if r not in robots),
                      key=lambda r: (view.rows[view.by_robot[r][-1]].end if view.by_robot[r] else 0, r))
        robots |= set(idle[:SPARE_ROBOTS])
        pool = [t for t in band if view.robot_of(t) in robots and t != seed]
        pool.sort(key=lambda t: (-self.doubt.get(t, 0.5), abs(view.position[t] - k), t))
        return Neighbourhood(KIND, frozenset([seed, *pool[:max(0, size - 1)]]), frozenset(robots))

    def _seed(self, view: ScheduleView, rng: random.Random) -> str:
        """A task drawn by doubt squared, from the critical chain most often."""
        pool = view.critical if view.critical and rng.random() < CRITICAL_SEED else view.by_start
        weights = [self.doubt.get(t, 0.5) ** 2 + 1e-3 for t in pool]
        return rng.choices(pool, weights=weights)[0]

    def feedback(self, nb: Neighbourhood, score: float) -> None:
        """Move the weight of the side that proposed ``nb`` towards ``score``."""
        side = KIND if nb.kind == KIND else "default"
        w = self.weights[side]
        self.weights[side] = max(self.floor, w + self.decay * (score - w))


__all__ = ["KIND", "DoubtChooser", "doubts"]
