"""Candidate teams for one coalition task among the robots free now, offered on demand.

Why not the list of every minimal team: a task needing 3-4 of 100-200 robots has up to
hundreds of thousands of them (13 of 26 robots: C(26, 13) = 10,400,600), and a heuristic
only ever starts the cheap ones. :func:`offer_teams` instead searches, for one (task, free
robots) pair, for

* the ``k`` cheapest minimal covering teams among the free robots (excess payload, then
  size, then the robots' order in the instance), by branch and bound; when the free robots
  hold at most ``k`` minimal teams, that is all of them;
* and, with ``around``, a team built around each free robot no cheap team uses: the
  cheapest minimal team containing it, so every free robot that can take part in the task
  appears in some offer (a learned policy or a restricted exact model may want any robot).

The search runs on *classes* of robots: free robots that bring the task the same needed
capabilities and the same payload are interchangeable, so it chooses how many robots of
each class a team takes (a few dozen classes where there are hundreds of robots), and
only then which ones (the earliest in the instance's order first). Pruned by: payload
reach (classes by decreasing payload: once the free slots cannot lift the team to the
need, no later class can), capability reach, dominance (a covering team is never extended:
its supersets are not minimal; a robot that adds neither a missing capability nor needed
payload is skipped) and the cost cut (a partial team whose cheapest completion costs more
than the current ``k``-th team is dropped).

Every search is bounded: each one (the ``k``-cheapest search, and each search around one
class of robots) visits at most ``max_nodes`` partial teams (:data:`OFFER_NODES`). Past
that it returns what it found, valid minimal teams that may not be the cheapest, and
:attr:`Offer.complete` is false: an empty incomplete offer proves nothing.

:func:`has_team` decides whether a team exists among some robots (stopping at the first);
:func:`team_covers` and :func:`is_minimal_team` check one given team (never a list).
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from itertools import combinations, islice

from robosched.problems.coalition import CoalitionProblem

#: Teams offered by cost for one (task, free robots) pair: more than any task of the
#: bundled and DBGM Table I/II instances has (10 robots, teams of 2: at most 55), so
#: there the offer is every minimal team among the free robots.
OFFER_K = 64
#: The most partial teams (search nodes) one offer search visits: about 50 ms of Python.
#: The k-cheapest search and each search around one class of robots have this bound each.
OFFER_NODES = 20_000

_INF = 1 << 62
Cost = tuple[int, int]  # (excess payload, size)


@dataclass(frozen=True, slots=True)
class Offer:
    """Teams offered for one task among some free robots.

    ``teams`` (robot ids in the instance's robot order) and their summed ``payloads``: the
    cheapest first (excess, size, robot order), then with ``around`` the teams built
    around robots none of those uses. ``complete``: no search stopped at its node bound,
    so the first ``min(k, len)`` teams are the cheapest there are among the free robots,
    fewer than ``k`` of them means every minimal team among them, and none means no team.
    """

    teams: tuple[tuple[str, ...], ...]
    payloads: tuple[int, ...]
    complete: bool


class _Stop(Exception):
    """A search passed its node bound."""


class _Found(Exception):
    """An existence search met a minimal team."""


@dataclass(slots=True)
class _Class:
    mask: int  # the needed capabilities its robots bring
    pay: int
    members: list[int]  # robot positions, ascending


def offer_teams(
    problem: CoalitionProblem,
    task_id: str,
    free: Iterable[str],
    *,
    k: int = OFFER_K,
    max_nodes: int = OFFER_NODES,
    around: bool = True,
) -> tuple[tuple[str, ...], ...]:
    """Up to ``k`` cheapest minimal teams for ``task_id`` among ``free``, plus teams around the others.

    Parameters
    ----------
    problem
        The coalition instance (its ``max_team_size`` bounds a team).
    task_id
        The task to cover.
    free
        The robot ids a team may use (the robots free now, for a heuristic).
    k
        How many teams to offer by cost (excess payload, then size, then robot order).
    max_nodes
        The node bound of each search (see the module docstring).
    around
        Also offer, for every free robot none of the ``k`` teams uses, the cheapest minimal
        team containing it (where one exists).

    Returns
    -------
    tuple of tuple of str
        Minimal covering teams, each in the instance's robot order; see :class:`Offer`
        (:func:`offer_search` also says whether the searches ran to their end).
    """
    return offer_search(problem, task_id, free, k=k, max_nodes=max_nodes, around=around).teams


def offer_search(
    problem: CoalitionProblem,
    task_id: str,
    free: Iterable[str],
    *,
    k: int = OFFER_K,
    max_nodes: int = OFFER_NODES,
    around: bool = True,
) -> Offer:
    """:func:`offer_teams` with the teams' payloads and whether every search was complete."""
    pos = problem._robot_position
    positions = sorted({pos[r] for r in free if r in pos})  # an unknown id is in no team
    need_mask, need = problem._requirement(task_id)
    found, complete = search_positions(
        problem._robot_masks, problem._robot_payloads, positions, need_mask, need, problem.max_team_size,
        k=k, max_nodes=max_nodes, around=around,
    )
    ids = problem._robot_ids
    return Offer(tuple(tuple(ids[i] for i in team) for team, _ in found), tuple(p for _, p in found), complete)


def search_positions(
    masks: tuple[int, ...] | list[int],
    payloads: tuple[int, ...] | list[int],
    positions: list[int],
    need_mask: int,
    need: int,
    max_size: int,
    *,
    k: int = OFFER_K,
    max_nodes: int = OFFER_NODES,
    around: bool = True,
) -> tuple[list[tuple[tuple[int, ...], int]], bool]:
    """The offer on robot positions: ([(team positions ascending, team payload)], complete).

    ``masks``/``payloads`` are indexed by position; ``positions`` (ascending) are the free
    robots. See :func:`offer_teams`."""
    singles, classes = _classes(masks, payloads, positions, need_mask, need)
    size = max(1, min(max_size, len(positions))) if positions else 0
    search = _Search(singles, classes, need_mask, need, size, max_nodes)
    found: dict[Cost, list[tuple[tuple[int, int], ...]]] = {}
    for j, c in enumerate(singles):  # single robots: cost (excess, 1), never combined
        found.setdefault((c.pay - need, 1), []).append(((-1 - j, 1),))
    complete = search.cheapest(found, k) if search.size >= 2 else True
    every = singles + classes  # index -1 - j is singles[j]

    def cls(i: int) -> _Class:
        return every[-1 - i] if i < 0 else classes[i]

    out = _expand(found, k, cls)
    if not around:
        return out, complete
    used = {r for team, _ in out for r in team}
    extra: list[tuple[tuple[int, ...], int]] = []
    for c in singles:
        extra += [((r,), c.pay) for r in c.members if r not in used]
    for ci, c in enumerate(classes):
        left = [r for r in c.members if r not in used]
        if not left:
            continue
        best, done = search.around(ci)
        complete = complete and done
        if best is not None:
            extra += [_around_team(best, ci, r, classes) for r in left]
    seen = {team for team, _ in out}
    extra = sorted({t: p for t, p in extra if t not in seen}.items(), key=lambda x: (x[1], len(x[0]), x[0]))
    return out + extra, complete


def _classes(
    masks: tuple[int, ...] | list[int], payloads: tuple[int, ...] | list[int], positions: list[int],
    need_mask: int, need: int,
) -> tuple[list[_Class], list[_Class]]:
    """(single-robot classes, combinable classes) of the free robots by (needed capabilities, payload).

    A robot covering alone is in no larger minimal team (its singleton is a proper covering
    subset); one bringing no needed capability and no needed payload is in none."""
    singles: dict[tuple[int, int], _Class] = {}
    groups: dict[tuple[int, int], _Class] = {}
    for i in positions:
        m, p = masks[i] & need_mask, payloads[i]
        if m == need_mask and p >= need:
            singles.setdefault((m, p), _Class(m, p, [])).members.append(i)
        elif m or (p > 0 and need > 0):
            groups.setdefault((m, p), _Class(m, p, [])).members.append(i)
    order = sorted(groups.values(), key=lambda c: (-c.pay, c.members[0]))
    return sorted(singles.values(), key=lambda c: (c.pay, c.members[0])), order


class _Search:
    """Branch and bound over how many robots of each class a team takes (classes by decreasing payload)."""

    def __init__(
        self, singles: list[_Class], classes: list[_Class], need_mask: int, need: int, size: int, max_nodes: int
    ) -> None:
        self.singles = singles
        self.classes, self.need_mask, self.need, self.size, self.max_nodes = classes, need_mask, need, size, max_nodes
        n = len(classes)
        self.count = [len(c.members) for c in classes]
        self.lighter = [-c.pay for c in classes]  # ascending: bisect finds the first class at most so heavy
        self.suffix = [0] * (n + 1)
        for j in range(n - 1, -1, -1):
            self.suffix[j] = self.suffix[j + 1] | classes[j].mask
        # fill[j][s]: the most payload s robots of classes j.. bring (classes by decreasing payload)
        self.fill: list[list[int]] = [[0] * (size + 1) for _ in range(n + 1)]
        for j in range(n - 1, -1, -1):
            pay, count, rest, row = classes[j].pay, self.count[j], self.fill[j + 1], self.fill[j]
            for s in range(1, size + 1):
                own = min(count, s)
                row[s] = pay * own + rest[s - own]
        self.nodes = 0
        self.first = False  # stop at the first minimal team (an existence check)

    # ---------------------------------------------------------------- searches
    def any_team(self) -> bool | None:
        """Whether some combination of classes covers (None: the node bound came first)."""
        self.found, self.tally, self.k, self.nodes = {}, {}, 1, 0
        self.cut, self.first = (_INF, _INF), True
        try:
            self._dfs(0, [], 0, 0, 0)
        except _Found:
            return True
        except _Stop:
            return None
        finally:
            self.first = False
        return False

    def cheapest(self, found: dict[Cost, list[tuple[tuple[int, int], ...]]], k: int) -> bool:
        """Add the class combinations of the ``k`` cheapest concrete teams to ``found``; False if cut short."""
        self.found, self.k, self.nodes = found, k, 0
        self.tally = {cost: sum(self._teams(combo) for combo in combos) for cost, combos in found.items()}
        self.cut = self._cut()
        try:
            self._dfs(0, [], 0, 0, 0)
        except _Stop:
            return False
        return True

    def around(self, ci: int) -> tuple[tuple[tuple[int, int], ...] | None, bool]:
        """The cheapest class combination with a robot of class ``ci`` (minimal), and whether the search ended."""
        self.found, self.tally, self.k, self.nodes = {}, {}, 1, 0
        self.cut = (_INF, _INF)
        c = self.classes[ci]
        self.count[ci] -= 1
        try:
            self._dfs(0, [(ci, 1)], c.mask, c.pay, 1)
            done = True
        except _Stop:
            done = False
        finally:
            self.count[ci] += 1
        if not self.found:
            return None, done
        return self.found[min(self.found)][0], done

    def _cut(self) -> Cost:
        """The cost of the ``k``-th cheapest concrete team found so far; drops costlier combinations."""
        total, cut = 0, (_INF, _INF)
        for cost in sorted(self.found):
            if total >= self.k:
                del self.found[cost], self.tally[cost]
                continue
            total += self.tally[cost]
            if total >= self.k:
                cut = cost
        return cut

    def _teams(self, combo: tuple[tuple[int, int], ...]) -> int:
        """How many concrete teams a class combination stands for (singles: one robot each)."""
        out = 1
        for ci, m in combo:  # at least one each: around a robot, its class holds one fewer
            out *= len(self.singles[-1 - ci].members) if ci < 0 else max(1, math.comb(self.count[ci], m))
        return out

    def _dfs(self, start: int, chosen: list[tuple[int, int]], mask: int, pay: int, size: int) -> None:
        self.nodes += 1
        if self.nodes > self.max_nodes:
            raise _Stop
        need, need_mask, classes = self.need, self.need_mask, self.classes
        slots = self.size - size
        missing = need_mask & ~mask
        if self.cut[0] < _INF:  # a robot heavier than need + cut excess - pay costs more than the cut
            start = max(start, bisect_left(self.lighter, pay - need - self.cut[0]))
        for j in range(start, len(classes)):
            if pay + self.fill[j][slots] < need or (mask | self.suffix[j]) & need_mask != need_mask:
                break
            c = classes[j]
            if not c.mask & missing and (pay >= need or c.pay == 0):
                continue  # brings nothing the team lacks: never essential
            new_mask = mask | c.mask
            for m in range(1, min(self.count[j], slots) + 1):
                if m > 1 and (pay + (m - 1) * c.pay >= need or c.pay == 0):
                    break  # one more of the same class only adds payload the team has
                new_pay = pay + m * c.pay
                covering = new_mask & need_mask == need_mask and new_pay >= need
                lower = (max(0, new_pay - need), size + m + (0 if covering else 1))
                if lower > self.cut:
                    break  # more robots of this class only cost more
                chosen.append((j, m))
                if covering:
                    if self.first:
                        raise _Found
                    if self._minimal(chosen, new_pay):
                        combo = tuple(chosen)
                        self.found.setdefault(lower, []).append(combo)
                        self.tally[lower] = self.tally.get(lower, 0) + self._teams(combo)
                        self.cut = self._cut()
                    chosen.pop()
                    break  # more of this class is not minimal
                if size + m < self.size:
                    self._dfs(j + 1, chosen, new_mask, new_pay, size + m)
                chosen.pop()

    def _minimal(self, chosen: list[tuple[int, int]], pay: int) -> bool:
        """Whether no member can be dropped (one robot of each class, the others staying)."""
        classes, need, need_mask = self.classes, self.need, self.need_mask
        for i, (j, _) in enumerate(chosen):
            if pay - classes[j].pay < need:
                continue
            rest = 0
            for i2, (j2, m2) in enumerate(chosen):
                if i2 != i or m2 > 1:
                    rest |= classes[j2].mask
            if rest & need_mask == need_mask:
                return False
        return True


def _expand(
    found: dict[Cost, list[tuple[tuple[int, int], ...]]], k: int, cls
) -> list[tuple[tuple[int, ...], int]]:
    """The ``k`` cheapest concrete teams of the class combinations: by cost, then robot
    order (within the last cost kept, among up to ``k`` teams of each combination, each
    class's earliest robots first)."""
    out: list[tuple[tuple[int, ...], int]] = []
    for cost in sorted(found):
        want = k - len(out)
        if want <= 0:
            break
        group = []
        for combo in found[cost]:
            parts = sorted((cls(ci) for ci, _ in combo), key=lambda c: c.members[0])
            mult = {id(cls(ci)): m for ci, m in combo}
            pay = sum(cls(ci).pay * m for ci, m in combo)
            if want == 1:  # the combination's first team: each class's earliest robots
                group.append((tuple(sorted(r for c in parts for r in c.members[: mult[id(c)]])), pay))
                continue
            for pick in islice(_product([(c.members, mult[id(c)]) for c in parts]), want):
                group.append((tuple(sorted(pick)), pay))
        group.sort()
        out += group[:want]
    return out


def _product(parts: list[tuple[list[int], int]]) -> Iterator[tuple[int, ...]]:
    """The teams taking ``m`` of each ``members`` (``itertools.product`` of the
    combinations, but lazy: 13 of 26 robots are 10,400,600 combinations, never listed)."""
    if not parts:
        yield ()
        return
    (members, m), rest = parts[0], parts[1:]
    for head in combinations(members, m):
        for tail in _product(rest):
            yield head + tail


def _around_team(
    combo: tuple[tuple[int, int], ...], ci: int, robot: int, classes: list[_Class]
) -> tuple[tuple[int, ...], int]:
    """The team of class combination ``combo`` (from :meth:`_Search.around`: its first entry is
    ``(ci, 1)``) holding ``robot`` of class ``ci``, the others the earliest of their classes."""
    team = [robot]
    for j, m in combo[1:]:  # combo[0] is the robot's own (ci, 1)
        members = [r for r in classes[j].members if r != robot] if j == ci else classes[j].members
        team += members[:m]
    return tuple(sorted(team)), sum(classes[j].pay * m for j, m in combo)


def has_team(
    problem: CoalitionProblem, task_id: str, robots: Iterable[str], *, max_nodes: int = OFFER_NODES
) -> bool | None:
    """Whether some team of at most ``max_team_size`` of ``robots`` covers ``task_id`` (then a
    minimal one does); ``None`` when the search passed ``max_nodes`` undecided (no proof
    either way). Stops at the first team: visiting classes by decreasing payload, the
    first branch usually is one."""
    pos = problem._robot_position
    positions = sorted({pos[r] for r in robots if r in pos})
    need_mask, need = problem._requirement(task_id)
    bits = 0
    for i in positions:
        bits |= 1 << i
    memo = problem._has_team_memo
    key = (need_mask, need, bits, max_nodes)
    if key not in memo:
        if len(memo) > 100_000:
            memo.clear()
        memo[key] = _has_team(problem, positions, need_mask, need, max_nodes)
    return memo[key]


def _has_team(problem: CoalitionProblem, positions: list[int], need_mask: int, need: int, max_nodes: int) -> bool | None:
    singles, classes = _classes(problem._robot_masks, problem._robot_payloads, positions, need_mask, need)
    if singles:
        return True
    size = min(problem.max_team_size, len(positions))
    if size < 2:
        return False
    return _Search(singles, classes, need_mask, need, size, max_nodes).any_team()


def team_covers(problem: CoalitionProblem, task_id: str, team: Iterable[str]) -> bool:
    """Whether ``team`` may do ``task_id``: known, distinct robots, at most ``max_team_size`` of
    them, with the task's capabilities and payload together. Reads the team, lists nothing."""
    members = list(team)
    index = problem._robot_position
    if not members or len(set(members)) != len(members) or len(members) > problem.max_team_size:
        return False
    if any(r not in index for r in members):
        return False
    return problem.team_covers(tuple(members), task_id)


def is_minimal_team(problem: CoalitionProblem, task_id: str, team: Iterable[str]) -> bool:
    """Whether ``team`` covers ``task_id`` (:func:`team_covers`) and no member can be dropped."""
    members = tuple(team)
    if not team_covers(problem, task_id, members):
        return False
    return len(members) == 1 or not any(
        problem.team_covers(members[:i] + members[i + 1:], task_id) for i in range(len(members))
    )
