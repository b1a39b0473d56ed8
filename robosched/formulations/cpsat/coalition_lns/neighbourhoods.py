"""Which tasks a round of the coalition search frees: four kinds of neighbourhood.

* ``window``: the tasks starting in a stretch of time, on every robot (a slice of the
  schedule re-packed: tasks change teams and order within it); half the time the stretch
  holds a task that ends last;
* ``chain``: tasks tied by precedence, grown from one along its predecessors and
  successors and its members' previous and next tasks (a chain moved as a whole);
* ``robots``: a few robots (a seed task's team and some with room near it) and their
  tasks nearest the seed in time; the freed tasks re-form their teams among these robots
  and the freed tasks' own members (work traded inside a group);
* ``costly``: tasks whose teams carry far more payload than the cheapest could, near one
  another in time, with the tasks that hold their cheapest teams' robots at their times,
  so the cheap teams can be freed for them (resource cost traded against time).

A task that takes no time is never freed (see :mod:`.submodel`). The kinds are drawn by
:class:`~robosched.formulations.cpsat.temporal_lns.neighbourhoods.AdaptiveChooser`, the
same adaptive choice the temporal search uses.
"""

from __future__ import annotations

import random
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from robosched.formulations.cpsat.coalition_lns.teams import Offers
from robosched.formulations.cpsat.coalition_lns.view import Incumbent

KINDS = ("window", "chain", "robots", "costly")
#: the chance a window or chain grows from a task that ends last
LATE_SEED = 0.5
#: the robots of a ``robots`` neighbourhood beside the seed's team
EXTRA_ROBOTS = 3
#: a ``costly`` neighbourhood takes one costly task per this many tasks of its size (the rest hold their cheap teams)
COSTLY_PER_SEED = 4


@dataclass(frozen=True)
class Neighbourhood:
    """The tasks to free (``tasks``); ``pool``: robots the free tasks' teams are offered
    among, beside the robots with room in the span (``None``: those alone)."""

    kind: str
    tasks: frozenset[str]
    pool: frozenset[str] | None = None


@dataclass
class Cheapest:
    """What a task's team costs above the least any team could (the bound's team table,
    :func:`robosched.analysis.coalition_bounds.team_table`, read once), and its cheapest
    offered team (:class:`.teams.Offers`)."""

    offers: Offers
    least: dict[str, float] | None = None

    def gap(self, inc: Incumbent, task: str) -> float:
        if self.least is None:
            from robosched.analysis.coalition_bounds import team_table

            self.least = {t: min(row) for t, row in team_table(inc.index.problem).items()}
        return inc.index.excess(task, inc.teams[task]) - self.least[task]

    def team(self, task: str) -> tuple[str, ...] | None:
        teams = self.offers.of(task)
        return teams[0] if teams else None


def _movable(inc: Incumbent, tasks: list[str]) -> list[str]:
    return [t for t in tasks if inc.index.dur[t] > 0]


def _late(inc: Incumbent) -> list[str]:
    ms = inc.makespan
    return [t for _, t in inc.starts_sorted[::-1] if inc.end(t) == ms]


def _seed(inc: Incumbent, rng: random.Random) -> str:
    late = _late(inc)
    if late and rng.random() < LATE_SEED:
        return rng.choice(late)
    return rng.choice(inc.starts_sorted)[1]


def _around(inc: Incumbent, seed: str, size: int, among: Callable[[str], bool] | None = None) -> list[str]:
    """The ``size`` tasks (of ``among``) nearest ``seed`` in start order."""
    order = [t for _, t in inc.starts_sorted if among is None or among(t)]
    if seed not in order:
        order.append(seed)
        order.sort(key=lambda t: (inc.starts[t], t))
    at = order.index(seed)
    lo = max(0, min(at - size // 2, len(order) - size))
    return order[lo:lo + size]


def window(inc: Incumbent, size: int, rng: random.Random, cheap: Cheapest) -> Neighbourhood:
    """The ``size`` tasks nearest a seed in start order, on every robot."""
    return Neighbourhood("window", frozenset(_movable(inc, _around(inc, _seed(inc, rng), size))))


def chain(inc: Incumbent, size: int, rng: random.Random, cheap: Cheapest) -> Neighbourhood:
    """From a seed with precedence, breadth first along precedence and the members' neighbours."""
    index = inc.index
    tied = [t for t in _late(inc) if index.preds[t] or index.succs[t]]
    if not tied or rng.random() >= LATE_SEED:
        tied = [t for _, t in inc.starts_sorted if index.preds[t] or index.succs[t]]
    if not tied:
        return window(inc, size, rng, cheap)
    chosen: list[str] = []
    seen: set[str] = set()
    queue = deque([rng.choice(tied)])
    while queue and len(chosen) < size:
        t = queue.popleft()
        if t in seen:
            continue
        seen.add(t)
        chosen.append(t)
        queue.extend(index.preds[t])
        queue.extend(index.succs[t])
        for r in inc.teams[t]:
            items = inc.timeline[r]
            i = items.index((inc.starts[t], inc.end(t), t))
            queue.extend(items[j][2] for j in (i - 1, i + 1) if 0 <= j < len(items))
    return Neighbourhood("chain", frozenset(_movable(inc, chosen)))


def robots(inc: Incumbent, size: int, rng: random.Random, cheap: Cheapest) -> Neighbourhood:
    """A seed's team and :data:`EXTRA_ROBOTS` robots with room near it; their tasks nearest the seed."""
    seed = _seed(inc, rng)
    team = set(inc.teams[seed])
    s = inc.starts[seed]
    lo, hi = max(0, s - 2 * inc.index.longest), s + 3 * max(1, inc.index.longest)
    roomy = [r for r in inc.roomy(lo, hi, frozenset()) if r not in team]
    others = [r for r in inc.index.robots if r not in team and r not in roomy]
    extra = rng.sample(roomy, min(len(roomy), EXTRA_ROBOTS))
    extra += rng.sample(others, min(len(others), max(0, EXTRA_ROBOTS - len(extra))))
    group = team | set(extra)
    tasks = _movable(inc, _around(inc, seed, size, lambda t: not group.isdisjoint(inc.teams[t])))
    pool = group | {r for t in tasks for r in inc.teams[t]}
    return Neighbourhood("robots", frozenset(tasks), frozenset(pool))


def costly(inc: Incumbent, size: int, rng: random.Random, cheap: Cheapest) -> Neighbourhood:
    """Tasks whose teams cost most above the least any team could, near one another in time
    (a seed drawn by that gap, then the costly tasks nearest it), with the tasks that hold
    their cheapest teams' robots at their times, so the cheap teams can be freed for them."""
    index = inc.index
    movable = [t for _, t in inc.starts_sorted if index.dur[t] > 0]
    gaps = {t: cheap.gap(inc, t) for t in movable}
    costly_tasks = [t for t in movable if gaps[t] > 0]
    if not costly_tasks:
        return window(inc, size, rng, cheap)
    seed = rng.choices(costly_tasks, weights=[gaps[t] for t in costly_tasks])[0]
    near = _around(inc, seed, max(1, size // COSTLY_PER_SEED), lambda t: gaps.get(t, 0) > 0)
    chosen: list[str] = []
    pool: set[str] = set()
    for t in near:
        team = cheap.team(t)
        if team is None:
            continue
        pool.update(team)
        s, e = inc.starts[t], inc.end(t)
        chosen += [t, *(h for r in team for _, _, h in inc.near(r, s, max(e, s + 1)))]
    chosen = list(dict.fromkeys(chosen))[: 2 * size]
    return Neighbourhood("costly", frozenset(_movable(inc, chosen)), frozenset(pool))


Proposer = Callable[[Incumbent, int, random.Random, Cheapest], Neighbourhood]
PROPOSERS: dict[str, Proposer] = {"window": window, "chain": chain, "robots": robots, "costly": costly}


__all__ = ["KINDS", "PROPOSERS", "Cheapest", "Neighbourhood"]
