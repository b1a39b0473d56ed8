"""Serial schedules on offered teams, the objective's own greedy: the search's first move.

Why: without failures the least resource cost is reached by giving every task its cheapest
team, one after another (the bound's ``resource_cost`` part is exactly that), which no
sequence of small neighbourhoods finds from a list schedule that took whichever teams were
free. So the search first re-lists the tasks in the incumbent's order of starts (which
respects precedence), each on the offered team that adds least to the objective so far,
at the earliest time all its members are free for its whole duration (gaps between
earlier work are used), then improves that order by forward-backward passes
(:func:`improve_serial`); the best is kept only if its key is not worse (:mod:`.engine`).
"""

from __future__ import annotations

import bisect
import heapq
import itertools
import math
import time

from robosched.formulations.cpsat.coalition_lns.teams import Offers, Team
from robosched.formulations.cpsat.coalition_lns.view import Incumbent

#: for the makespan alone, the offered teams a task tries (the earliest end among them wins): all
#: of them, as a cut to the cheapest few leaves the same robots' work waiting
SERIAL_TEAMS = 10**9
#: forward-backward rounds after the first serial pass, at most (:func:`improve_serial`)
FB_ROUNDS = 8


def _free_from(items: list[tuple[int, int]], at: int, d: int) -> int:
    """The earliest time from ``at`` at which a robot whose work is ``items`` (sorted by start,
    never overlapping, so sorted by end too) is free for ``d``; a task that takes no time
    only has to avoid the inside of an interval."""
    t = at
    for s, e in itertools.islice(items, max(0, bisect.bisect_right(items, (t, math.inf)) - 1), None):
        if d > 0:
            if s >= t + d:
                break
            if e > t:
                t = e
        else:
            if s >= t:
                break
            if t < e:
                t = e
    return t


def _earliest(busy: dict[str, list[tuple[int, int]]], team: Team, at: int, d: int) -> int:
    """The earliest time from ``at`` at which every member of ``team`` is free for ``d``
    (each member pushes the time to its own earliest, until none moves it)."""
    t = at
    while True:
        before = t
        for r in team:
            t = _free_from(busy[r], t, d)
        if t == before:
            return t


def precedence_order(preds: dict[str, tuple[str, ...]], succs: dict[str, tuple[str, ...]],
                     key: dict[str, float]) -> list[str]:
    """Every task, by ``key`` where precedence allows (Kahn's order, the least key first):
    a task comes after all its predecessors even where a tie in time says otherwise (a
    predecessor that takes no time may start with its successor)."""
    waiting = {t: len(p) for t, p in preds.items()}
    heap = [(key[t], t) for t, n in waiting.items() if n == 0]
    heapq.heapify(heap)
    out: list[str] = []
    while heap:
        _, t = heapq.heappop(heap)
        out.append(t)
        for s in succs[t]:
            waiting[s] -= 1
            if waiting[s] == 0:
                heapq.heappush(heap, (key[s], s))
    return out


def _pass(inc: Incumbent, offers: Offers, order: list[str], deadline: float, backward: bool
          ) -> tuple[dict[str, Team], dict[str, int]] | None:
    """One serial pass over ``order`` (see :func:`serial`); ``backward``: the mirrored
    instance (successors as predecessors, no releases nor failures), whose times are
    distances back from the end, for :func:`improve_serial`'s orders only."""
    index = inc.index
    sc = index.scale
    preds = index.succs if backward else index.preds
    busy: dict[str, list[tuple[int, int]]] = {r: [] for r in index.robots}
    teams: dict[str, Team] = {}
    starts: dict[str, int] = {}
    last = 0
    for t in order:
        if time.perf_counter() > deadline:
            return None
        d = index.dur[t]
        ready = max([0 if backward else index.release[t]] + [starts[p] + index.dur[p] for p in preds[t]])
        best: tuple[int, int, int, Team] | None = None
        for i, team in enumerate((*offers.of(t), inc.teams[t])):
            if best is not None and (i > SERIAL_TEAMS if sc.rc == 0 else sc.rc * index.excess(t, team) > best[0]):
                break  # offers come by excess: a later one costs more than the best already
            s = _earliest(busy, team, ready, d)
            if not backward and not all(index.lasts(r, s + d) for r in team):
                continue
            cost = sc.ms * max(0, s + d - last) + sc.rc * index.excess(t, team)
            if best is None or (cost, s) < best[:2]:
                best = (cost, s, i, team)
        if best is None:
            return None
        _, s, _, team = best
        teams[t], starts[t] = team, s
        last = max(last, s + d)
        for r in team:
            bisect.insort(busy[r], (s, s + d))
    return teams, starts


def serial(inc: Incumbent, offers: Offers, deadline: float = math.inf, order: list[str] | None = None
           ) -> tuple[dict[str, Team], dict[str, int]] | None:
    """Teams and starts of the serial schedule (module docstring) in ``order`` (default: the
    incumbent's starts, precedence first), or ``None`` where a task has no offered team
    whose members last until it would end, or where :func:`time.perf_counter` passes
    ``deadline`` first (the search's own limit holds).

    Each task takes, among its offered teams and its current one, the team that adds least
    to the objective as the schedule stands: ``ms`` times how far it pushes the makespan
    so far, plus ``rc`` times its excess (ties: the earlier start, then the offer's order)."""
    if order is None:
        order = precedence_order(inc.index.preds, inc.index.succs, {t: float(s) for t, s in inc.starts.items()})
    return _pass(inc, offers, order, deadline, backward=False)


def improve_serial(inc: Incumbent, offers: Offers, deadline: float = math.inf, rounds: int = FB_ROUNDS,
                   first: tuple[dict[str, Team], dict[str, int]] | None = None
                   ) -> tuple[dict[str, Team], dict[str, int]] | None:
    """The best serial schedule of forward-backward passes, or ``None`` where the first fails
    (``first``: that first pass, already made by :func:`serial`, so a caller can keep it at once).

    Why: a serial pass in one order leaves each task where its predecessors in the list
    pushed it. A backward pass (the mirrored instance, in the order of the last forward
    pass's ends, latest first) packs the tasks against the end instead, and a forward pass
    in the order of the backward starts packs them against the start again, the double
    justification of project scheduling; each round's forward schedule is a candidate, and
    the rounds stop when one does not lower the objective, after ``rounds``, or at ``deadline``."""
    index = inc.index
    best = serial(inc, offers, deadline) if first is None else first
    if best is None:
        return None
    best_main = Incumbent.of(index, *best).main
    current = best
    for _ in range(rounds):
        ends = {t: float(current[1][t] + index.dur[t]) for t in current[1]}
        mirrored = _pass(inc, offers, precedence_order(index.succs, index.preds, {t: -e for t, e in ends.items()}), deadline,
                         backward=True)
        if mirrored is None:
            break
        back_starts = {t: -float(s + index.dur[t]) for t, s in mirrored[1].items()}
        forward = serial(inc, offers, deadline, precedence_order(index.preds, index.succs, back_starts))
        if forward is None:
            break
        main = Incumbent.of(index, *forward).main
        if main >= best_main:
            break
        best, best_main, current = forward, main, forward
    return best


__all__ = ["FB_ROUNDS", "SERIAL_TEAMS", "improve_serial", "precedence_order", "serial"]
