"""A serial schedule on offered teams, the objective's own greedy: the search's first move.

Why: without failures the least resource cost is reached by giving every task its cheapest
team, one after another (the bound's ``resource_cost`` part is exactly that), which no
sequence of small neighbourhoods finds from a list schedule that took whichever teams were
free. So the search first re-lists the tasks in the incumbent's order of starts (which
respects precedence), each on the offered team that adds least to the objective so far,
at the earliest time all its members are free for its whole duration (gaps between
earlier work are used); kept only if its key is not worse (:mod:`.engine`).
"""

from __future__ import annotations

import bisect
import itertools
import math
import time

from robosched.formulations.cpsat.coalition_lns.teams import Offers, Team
from robosched.formulations.cpsat.coalition_lns.view import Incumbent

#: for the makespan alone, the offered teams a task tries (the earliest end among them wins)
SERIAL_TEAMS = 16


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


def serial(inc: Incumbent, offers: Offers, deadline: float = math.inf) -> tuple[dict[str, Team], dict[str, int]] | None:
    """Teams and starts of the serial schedule (module docstring), or ``None`` where a task
    has no offered team whose members last until it would end, or where
    :func:`time.perf_counter` passes ``deadline`` first (the search's own limit holds).

    Each task takes, among its offered teams and its current one, the team that adds least
    to the objective as the schedule stands: ``ms`` times how far it pushes the makespan
    so far, plus ``rc`` times its excess (ties: the earlier end, then the offer's order)."""
    index = inc.index
    sc = index.scale
    busy: dict[str, list[tuple[int, int]]] = {r: [] for r in index.robots}
    teams: dict[str, Team] = {}
    starts: dict[str, int] = {}
    last = 0
    for _, t in inc.starts_sorted:
        if time.perf_counter() > deadline:
            return None
        d = index.dur[t]
        ready = max([index.release[t]] + [starts[p] + index.dur[p] for p in index.preds[t]])
        best: tuple[int, int, int, Team] | None = None
        for i, team in enumerate((*offers.of(t), inc.teams[t])):
            if best is not None and (i > SERIAL_TEAMS if sc.rc == 0 else sc.rc * index.excess(t, team) > best[0]):
                break  # offers come by excess: a later one costs more than the best already
            s = _earliest(busy, team, ready, d)
            if not all(index.lasts(r, s + d) for r in team):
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


__all__ = ["SERIAL_TEAMS", "serial"]
