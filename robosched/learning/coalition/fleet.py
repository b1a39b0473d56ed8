"""DBGM's own event loop for fleets: the same decisions as the core's, without its per-pick offers.

Why: at fleet scale (50-200 robots, 500-2,000 tasks) the coalition event core
(:func:`robosched.heuristics.coalition_list.run`) spends most of a DBGM schedule outside
the policy: it offers every ready task its cheapest teams among the robots free *now*
and searches again after every pick that took one of them, although DBGM decides a
whole matching per decision time. This loop keeps DBGM's decision (the candidates, the
state, the network, the greedy matching) and replaces the offers:

* per requirement (capabilities, payload) the :data:`GLOBAL_K` cheapest teams among all
  robots are searched once (:func:`~robosched.problems.coalition_offers.offer_search`)
  and kept as a teams x robots matrix; at a decision time a task's candidates are those
  of them whose members are all free, the :data:`~robosched.learning.coalition.rollout.FLEET_OFFER_K`
  cheapest first;
* only a requirement none of whose kept teams is free is searched among the free robots
  (bounded like every offer search; a search that finds nothing leaves the task for a
  later decision time, as the core does);
* a decision time matches once, starts every matched pair, and matches again while a
  ready task has a team among the robots left (non-delay, as the core).

It runs where the core's extra cases cannot arise: no robot fails, no task is forced
(adaptation), no waiting (see :func:`applies`); elsewhere the rollout uses the core. Its
schedule goes through the same validation as every heuristic's (``heuristic_result``).
"""

from __future__ import annotations

import heapq
import time
from typing import Any

import numpy as np

from robosched.heuristics.coalition_list import CoalitionOutcome
from robosched.heuristics.common import TIME_LIMIT_MESSAGE
from robosched.learning.coalition.state import Pair, Team
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Assignment, Schedule

#: teams kept per requirement from the first build, among all robots (filtered per decision time)
GLOBAL_K = 128
#: teams kept from one build among the free robots (more than are offered: the rest may
#: still be free at the next decision time)
BUILT_K = 16
#: the most teams kept per requirement (with those later builds among free robots found)
KEPT_MAX = 192


def applies(problem: CoalitionProblem, forced: frozenset[str], wait: bool) -> bool:
    """Whether :func:`fleet_run` may replace the core: fleet size (more robots than
    :data:`~robosched.learning.coalition.rollout.FLEET_ROBOTS`), no failures, nothing
    forced, no waiting."""
    from robosched.learning.coalition.rollout import FLEET_ROBOTS

    return (
        len(problem.robots) > FLEET_ROBOTS and not forced and not wait
        and all(problem.failure_time(r.id) is None for r in problem.robots)
    )


def built_teams(
    caps: np.ndarray, payload: np.ndarray, idx: np.ndarray, need: np.ndarray, w: np.ndarray, size: int,
    keep: int = 0,
) -> list[list[tuple[tuple[int, ...], int]]]:
    """Teams for each of ``G`` requirements (capabilities ``need``, bool ``G x C``;
    payloads ``w``) built around each robot of ``idx`` (positions), every requirement
    and seed at once: each step adds to every unfinished team the robot covering most of
    its missing capabilities, then the one whose payload covers the rest with the least
    excess (the strongest if none does), up to ``size`` robots. Per requirement, the
    (positions, summed payload) of the finished ones, distinct, least payload first
    (``keep > 0``: only that many). Bounded: ``size - 1`` steps over a (G x seeds) x
    robots matrix; a team may not be minimal (the validator asks for a covering team of
    at most ``size`` robots)."""
    n, g = len(idx), len(w)
    if n == 0 or g == 0:
        return [[] for _ in range(g)]
    c, p = caps[idx], payload[idx].astype(np.int64)
    seeds = np.tile(np.arange(n), g)  # seed robot of each row, requirement by requirement
    group = np.repeat(np.arange(g), n)
    need_r, w_r = need[group], np.asarray(w, dtype=np.int64)[group]
    member = np.zeros((g * n, n), dtype=bool)
    member[np.arange(g * n), seeds] = True
    cover = c[seeds].copy()
    load = p[seeds].copy()
    floor = np.iinfo(np.int64).min
    for _ in range(size - 1):
        done = (cover | ~need_r).all(axis=1) & (load >= w_r)
        if done.all():
            break
        missing = (need_r & ~cover).astype(np.int64)
        gain = missing @ c.T.astype(np.int64)  # rows x robots: missing capabilities each covers
        over = p[None, :] - np.maximum(0, w_r - load)[:, None]
        score = gain * 10_000_000 - np.where(over >= 0, over, 1_000_000 - over)
        score[member | done[:, None]] = floor
        pick = score.argmax(axis=1)
        grow = ~done & (score[np.arange(g * n), pick] > floor)
        member[grow, pick[grow]] = True
        cover[grow] |= c[pick[grow]]
        load[grow] += p[pick[grow]]
    out: list[list[tuple[tuple[int, ...], int]]] = [[] for _ in range(g)]
    ok = np.flatnonzero((cover | ~need_r).all(axis=1) & (load >= w_r))
    if len(ok) == 0:
        return out
    sizes = member[ok].sum(axis=1)
    order = np.lexsort((sizes, load[ok], group[ok]))  # per requirement: least payload, then smallest
    ok, sizes = ok[order], sizes[order]
    rows, cols = np.nonzero(member[ok])  # row by row, members in position order
    pad = np.full((len(ok), size), -1, dtype=np.int64)
    pad[rows, np.arange(len(rows)) - np.r_[0, np.cumsum(sizes)[:-1]][rows]] = idx[cols]
    _, first = np.unique(np.column_stack([group[ok], pad]), axis=0, return_index=True)
    first.sort()  # the first (cheapest) row of each distinct team, in the sorted order
    grp = group[ok][first]
    rank = np.arange(len(first)) - np.searchsorted(grp, grp, side="left")
    for i in first[rank < keep] if keep else first:
        out[group[ok[i]]].append((tuple(int(j) for j in pad[i, : sizes[i]]), int(load[ok[i]])))
    return out


class _Offers:
    """Candidate teams per requirement: the kept cheapest teams filtered to the free robots,
    a search among the free robots when none of them is free."""

    def __init__(self, problem: CoalitionProblem, k: int) -> None:
        self.problem, self.k = problem, k
        self.ids = [r.id for r in problem.robots]
        self.pos = {r: i for i, r in enumerate(self.ids)}
        self.kept: dict[Any, tuple[list[Team], np.ndarray]] = {}
        self.searches = 0
        self.masks = [int(m) for m in problem._robot_masks]
        self.payloads = np.asarray(problem._robot_payloads, dtype=np.int64)
        self.size = problem.max_team_size
        self.caps = np.array([[bool(m >> b & 1) for b in range(len(problem.capabilities))] for m in self.masks],
                             dtype=bool).reshape(len(self.masks), len(problem.capabilities))
        self._free_key: bytes | None = None
        self._free_caps = 0
        self._free_top = 0

    def may_cover(self, req: Any, free: np.ndarray) -> bool:
        """A necessary condition for a team among the ``free`` robots: together they have
        every capability, and the ``max_team_size`` strongest carry the payload. Most
        searches among the few robots free at a decision time would find nothing; this
        rules them out at no cost."""
        key = free.tobytes()
        if key != self._free_key:
            idx = np.flatnonzero(free)
            caps = 0
            for i in idx:
                caps |= self.masks[i]
            self._free_key, self._free_caps = key, caps
            self._free_top = int(np.sort(self.payloads[idx])[::-1][: self.size].sum()) if len(idx) else 0
        need_mask, need = req
        return need_mask & ~self._free_caps == 0 and self._free_top >= need

    def build(self, reqs: list[Any], free: np.ndarray | None, keep: int) -> list[tuple[tuple[Team, ...], tuple[int, ...]]]:
        """:func:`built_teams` (the ``keep`` cheapest) for the requirements ``reqs`` among the
        ``free`` robots (``None``: all)."""
        need = np.array([[bool(m >> b & 1) for b in range(self.caps.shape[1])] for m, _ in reqs],
                        dtype=bool).reshape(len(reqs), self.caps.shape[1])
        idx = np.arange(len(self.ids)) if free is None else np.flatnonzero(free)
        found = built_teams(self.caps, self.payloads, idx, need, np.array([w for _, w in reqs]), self.size,
                            keep=keep)
        return [(tuple(tuple(self.ids[j] for j in team) for team, _ in f), tuple(p for _, p in f)) for f in found]

    def round(self, reqs: list[Any], free: np.ndarray) -> dict[Any, list[Team]]:
        """Up to ``k`` teams per requirement of ``reqs`` whose members are all ``free``, the
        least payload first: from the kept teams (built around every robot once, then those
        built among free robots later), else built among the free robots, all such
        requirements at once, and kept (a team built and not chosen is usually still free
        at the next decision time)."""
        new = [q for q in reqs if q not in self.kept]
        for q, (teams, payloads) in zip(new, self.build(new, None, GLOBAL_K) if new else [], strict=True):
            self.kept[q] = _Kept(len(self.ids))
            self.kept[q].add(teams, payloads, self.pos)
        out: dict[Any, list[Team]] = {}
        short = []
        for q in reqs:
            got = self.kept[q]
            ok = got.free(free)
            if len(ok):
                out[q] = [got.teams[i] for i in ok[: self.k]]
            elif self.may_cover(q, free):
                short.append(q)
            else:
                out[q] = []
        self.searches += len(new) + len(short)
        for q, (teams, payloads) in zip(short, self.build(short, free, BUILT_K) if short else [], strict=True):
            self.kept[q].add(teams, payloads, self.pos)
            out[q] = list(teams[: self.k])
        return out


class _Kept:
    """One requirement's kept teams: their robots as a teams x robots matrix and payloads,
    at most :data:`KEPT_MAX` (the searches' first, then the latest found)."""

    def __init__(self, n_robots: int) -> None:
        self.teams: list[Team] = []
        self.member = np.zeros((0, n_robots), dtype=bool)
        self.payload = np.zeros(0, dtype=np.int64)
        self.seen: set[Team] = set()
        self.first = 0

    def add(self, teams: tuple[Team, ...], payloads: tuple[int, ...], pos: dict[str, int]) -> None:
        new = [(t, p) for t, p in zip(teams, payloads, strict=True) if t not in self.seen]
        if not new:
            return
        rows = np.zeros((len(new), self.member.shape[1]), dtype=bool)
        for i, (team, _) in enumerate(new):
            rows[i, [pos[r] for r in team]] = True
            self.seen.add(team)
        if not self.teams:
            self.first = len(new)
        self.teams += [t for t, _ in new]
        self.member = np.concatenate([self.member, rows])
        self.payload = np.concatenate([self.payload, np.array([p for _, p in new], dtype=np.int64)])
        over = len(self.teams) - KEPT_MAX
        if over > 0:  # drop the oldest found ones, keep the cheapest among all robots
            keep = np.r_[np.arange(self.first), np.arange(self.first + over, len(self.teams))]
            self.seen.difference_update(self.teams[i] for i in range(self.first, self.first + over))
            self.teams = [self.teams[i] for i in keep]
            self.member, self.payload = self.member[keep], self.payload[keep]

    def free(self, free: np.ndarray) -> np.ndarray:
        """Indices of the teams all of whose robots are ``free``, the least payload first."""
        ok = np.flatnonzero(~(self.member & ~free).any(axis=1))
        return ok[np.argsort(self.payload[ok], kind="stable")]


def fleet_run(policy: Any, deadline: float | None = None) -> CoalitionOutcome:
    """The schedule of ``policy`` (a :class:`~robosched.learning.coalition.rollout.DBGMPolicy`:
    its problem, shared state, scorer, noise, subteam rule, stats) by this module's loop."""
    from robosched.analysis.coalition import explain_infeasible
    from robosched.learning.coalition.rollout import candidate_pairs, greedy_match

    problem: CoalitionProblem = policy.problem
    reason = explain_infeasible(problem)
    if reason is not None:
        return CoalitionOutcome(None, reason, infeasible=True)
    static = policy.static
    offers = _Offers(problem, int(policy.offer_k))
    tasks = static.task_ids
    n, nr = len(tasks), len(offers.ids)
    req = {t.id: problem._requirement(t.id) for t in problem.tasks}
    duration = {t.id: t.duration for t in problem.tasks}
    succ: dict[str, list[str]] = {t: [] for t in tasks}
    waiting_preds = {t: len(static.preds[t]) for t in tasks}
    for a, b in problem.precedence:
        succ[a].append(b)
    release = static.release
    free_at = np.zeros(nr)
    free_at_id: dict[str, float] = {}
    started: dict[str, float] = {}
    finish: dict[str, float] = {}
    x = static.base.copy()
    x[:, 2] = 1.0  # not done (column 1: started, column 0: ready and not started; see Static.decision)
    ends: list[tuple[float, str]] = []  # (end, task) of started tasks not yet finished
    arrivals = sorted((release[t], t) for t in tasks if waiting_preds[t] == 0)
    ready: set[str] = set()
    rows: list[Assignment] = []
    t = 0.0
    while len(started) < n:
        if deadline is not None and time.perf_counter() >= deadline:
            return CoalitionOutcome(None, TIME_LIMIT_MESSAGE, timed_out=True)
        # tasks finishing by t free their successors; released ones become ready
        while ends and ends[0][0] <= t:
            _, done = heapq.heappop(ends)
            x[static.index[done], 2] = 0.0
            for s in succ[done]:
                waiting_preds[s] -= 1
                if waiting_preds[s] == 0:
                    if release[s] <= t:
                        ready.add(s)
                    else:
                        heapq.heappush(arrivals, (release[s], s))
        while arrivals and arrivals[0][0] <= t:
            ready.add(heapq.heappop(arrivals)[1])
        x[:, 0] = 0.0
        x[[static.index[tid] for tid in ready], 0] = 1.0
        matched_any = True
        while ready and matched_any:
            matched_any = False
            free = free_at <= t + 1e-9
            if not free.any():
                break
            order = sorted(ready, key=static.index.__getitem__)
            per_req = offers.round(list(dict.fromkeys(req[tid] for tid in order)), free)
            offered: list[Pair] = [(tid, team) for tid in order for team in per_req[req[tid]]]
            if not offered:
                break
            pairs = candidate_pairs(static, t, offered, policy.subteams, False, started, finish, free_at_id)
            t0 = time.perf_counter()
            dec = static.with_pairs(x, t, free_at_id, pairs, deadline=deadline, all_free=True)
            r = policy.scorer(dec, policy.adj)
            if policy.noise > 0:
                r = r + policy.noise * policy.rng.gumbel(size=len(r))
            chosen = greedy_match(r, pairs) or [int(np.argmax(r))]
            policy.stats.decisions += 1
            policy.stats.times.append(t)
            policy.stats.pairs_scored += len(pairs)
            policy.stats.seconds += time.perf_counter() - t0
            for k in chosen:
                tid, team = pairs[k]
                end = t + duration[tid]
                rows.append(Assignment(tid, team, int(t), int(end)))
                started[tid] = t
                finish[tid] = end
                ready.discard(tid)
                i = static.index[tid]
                x[i, 0], x[i, 1] = 0.0, 1.0
                for r_id in team:
                    free_at[offers.pos[r_id]] = end
                    free_at_id[r_id] = end
                heapq.heappush(ends, (end, tid))
                matched_any = True
            if any(duration[pairs[k][0]] == 0 for k in chosen):
                break  # a zero-duration task ends at t: its successors may be ready now
        if len(started) == n:
            break
        if ends and ends[0][0] <= t:
            continue  # a zero-duration task ended at t: read readiness at t again
        future = [v[0][0] for v in (ends, arrivals) if v]
        busy = free_at[free_at > t + 1e-9]
        if len(busy):
            future.append(float(busy.min()))
        if not future:
            left = [tid for tid in tasks if tid not in started]
            return CoalitionOutcome(None, f"no event left at time {t:g} but tasks {left[:10]} are not scheduled")
        t = min(future)
    return CoalitionOutcome(Schedule(assignments=tuple(rows)))
