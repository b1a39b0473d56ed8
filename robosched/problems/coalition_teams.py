"""Minimal-team search for coalition tasks: which robot subsets can do a task.

Kept apart from :class:`~robosched.problems.coalition.CoalitionProblem` because it is an
algorithm on bitmasks and payloads, not the problem's data, and the generators call it
on robots that are not yet a problem.
"""

from __future__ import annotations

#: The most minimal teams robosched enumerates for one task requirement (the exact models
#: need every team as a choice; 100,000 teams take ~1.5 s to list and far longer to solve).
MAX_TEAMS_PER_TASK = 100_000
#: The most partial teams one exhaustive team search visits (a search that finds few
#: teams can still visit many dead ends).
MAX_TEAM_SEARCH_NODES = 2_000_000


class TeamSearchLimitError(Exception):
    """A team search passed its bound (``max_teams`` teams or ``max_nodes`` nodes)."""

    def __init__(self, found: int, nodes: int) -> None:
        super().__init__(f"{found} teams, {nodes} nodes")
        self.found, self.nodes = found, nodes


def _minimal_teams(
    masks: tuple[int, ...] | list[int],
    payloads: list[int],
    max_size: int,
    need_mask: int,
    need: int,
    *,
    first_only: bool = False,
    max_teams: int | None = None,
    max_nodes: int | None = None,
    truncate: bool = False,
) -> list[tuple[int, ...]]:
    """Index tuples of the minimal teams of at most ``max_size`` robots covering a need.

    A team covers when its capability bitmasks (``masks``) OR to a superset of ``need_mask``
    and its ``payloads`` sum to at least ``need``; it is minimal when it has one robot or no
    member can be dropped. Covering is monotone (payloads are >= 0), so a team is minimal
    iff no proper subset covers, and a depth-first search over teams in increasing
    position, never extending a covering team, meets every minimal one. Pruned by:

    * dominance: a robot covering alone is in no larger minimal team, and a covering
      partial team is not extended (a superset of a covering team is not minimal);
    * contribution: a robot that brings neither a missing capability nor payload the team
      still lacks cannot be essential, so it is skipped;
    * payload bound: robots are visited by decreasing payload, so once the team's payload
      plus the next free slots' payloads cannot reach ``need``, no later robot can either;
    * capability bound: once the robots left cannot supply a missing capability, stop.

    Returns the tuples sorted by size, then lexicographically (``combinations`` order).
    ``first_only``: stop at the first covering team (a minimal one then exists).
    ``max_teams`` / ``max_nodes``: raise :class:`TeamSearchLimitError` once more teams are
    found, or more partial teams visited (the count of teams can be exponential: 13 of
    26 robots is C(26, 13) = 10,400,600 teams); with ``truncate``, return the first
    ``max_teams`` found instead (those met before the bound, in ``combinations`` order).
    """
    n = len(masks)
    k = min(max_size, n)

    def covers(mask: int, pay: int) -> bool:
        return mask & need_mask == need_mask and pay >= need

    singles = [(i,) for i in range(n) if covers(masks[i], payloads[i])]
    if first_only and singles:
        return singles[:1]
    if max_teams is not None and len(singles) > max_teams:
        if truncate:
            return singles[:max_teams]
        raise TeamSearchLimitError(len(singles), 0)
    if k < 2:
        return singles
    useful = [
        i
        for i in range(n)
        if not covers(masks[i], payloads[i]) and (masks[i] & need_mask or (payloads[i] > 0 and need > 0))
    ]
    cand = sorted(useful, key=lambda i: (-payloads[i], i))
    size = len(cand)
    pay_of = [payloads[i] for i in cand]
    mask_of = [masks[i] & need_mask for i in cand]
    distinct_masks = set(mask_of)
    prefix = [0]
    for p in pay_of:
        prefix.append(prefix[-1] + p)
    suffix = [0] * (size + 1)
    for j in range(size - 1, -1, -1):
        suffix[j] = suffix[j + 1] | mask_of[j]
    found: list[tuple[int, ...]] = []
    members: list[int] = []
    inf = float("inf")
    team_cap = inf if max_teams is None else max_teams - len(singles)
    node_cap = inf if max_nodes is None else max_nodes
    visited = [0]

    def limits(mask: int, pay: int) -> dict[int, float]:
        """For the partial team ``members`` (not covering): per capability mask of a robot j
        that would complete it, the payload j must stay below for the team to be minimal.
        Dropping j leaves ``members`` (not covering); dropping member x leaves the others
        and j, which cover iff their capabilities do and pay - p_x + p_j >= need."""
        rest = []
        for x in members:
            others = 0
            for y in members:
                if y != x:
                    others |= mask_of[y]
            rest.append((others, need - pay + pay_of[x]))
        out: dict[int, float] = {}
        for m in distinct_masks:
            out[m] = min((bound for others, bound in rest if (others | m) & need_mask == need_mask), default=inf)
        return out

    def search(start: int, mask: int, pay: int) -> bool:
        visited[0] += 1
        if visited[0] > node_cap or len(found) > team_cap:
            raise TeamSearchLimitError(len(singles) + len(found), visited[0])
        slots = k - len(members)
        missing = need_mask & ~mask
        limit: dict[int, float] | None = None
        for j in range(start, size):
            if pay + prefix[min(j + slots, size)] - prefix[j] < need or (mask | suffix[j]) & need_mask != need_mask:
                break
            mj, pj = mask_of[j], pay_of[j]
            if not mj & missing and (pay >= need or pj == 0):
                continue
            new_mask, new_pay = mask | mj, pay + pj
            if covers(new_mask, new_pay):
                if first_only:
                    found.append((*members, j))
                    return True
                if limit is None:
                    limit = limits(mask, pay)
                if pj < limit[mj]:
                    found.append((*members, j))
            elif slots > 1:
                members.append(j)
                done = search(j + 1, new_mask, new_pay)
                members.pop()
                if done:
                    return True
        return False

    try:
        search(0, 0, 0)
        if len(found) > team_cap:
            raise TeamSearchLimitError(len(singles) + len(found), visited[0])
    except TeamSearchLimitError:
        if not truncate:
            raise
        if team_cap < inf:
            del found[int(team_cap):]
    if first_only:
        return [tuple(sorted(cand[j] for j in team)) for team in found[:1]]
    # combinations order: by size, then lexicographically by robot position (as integers in
    # base n, which sort like the tuples for a fixed size)
    by_size: dict[int, list[int]] = {}
    for team in found:
        code = 0
        for i in sorted(cand[j] for j in team):
            code = code * n + i
        by_size.setdefault(len(team), []).append(code)
    teams = list(singles)
    for length in sorted(by_size):
        for code in sorted(by_size[length]):
            digits = []
            for _ in range(length):
                code, i = divmod(code, n)
                digits.append(i)
            teams.append(tuple(reversed(digits)))
    return teams
