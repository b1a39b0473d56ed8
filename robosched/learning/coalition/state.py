"""DBGM state at a decision time: task-graph features, team features, masks (Eqs. 3-5).

A decision time ``t`` is an event of the coalition list-scheduling core
(:mod:`robosched.heuristics.coalition_list`): some robots are free, some tasks ready.
The state is

* the **task graph**: one node per task, edges along precedence (both directions, the
  GAT's attention reads a task's predecessors and successors) plus self-loops; node
  features: status ``[schedulable, assigned, incomplete]`` (the paper's ``s^t``),
  required capabilities (``K_MAX`` slots, the paper's one-hot ``c^t``), payload, duration
  the critical tail (the task's duration plus its longest chain of successors,
  which tells a list policy what delays the makespan) and the share of robots that can
  do it alone (how scarce its robots are);
* the **candidates**: every (team, task) pair the core offers at ``t``, a team being a
  single robot or a subteam from ``problem.feasible_teams``; team features: union of
  the members' capabilities, summed payload, size, availability (time until all members
  are free, 0 for offered teams), time until the first member fails (capped) and the
  share of the waiting tasks the team could do (how much else wants it), then the
  instance's objective (:func:`~robosched.learning.coalition.objectives.objective_features`:
  one-hot and cost share, the same for every team, so the Q-network weighs excess payload
  against time as the instance asks);
* two pair features, the excess payload ``(team payload - task payload) / scale`` and
  its *regret*, the excess above the least any team of the task has (among every robot,
  :meth:`Static.least_excess`): 0 for the task's cheapest team, which is what a cost
  objective wants each task to get (the excess alone does not say whether a better team
  exists).

A task not yet released (``release > t``) is neither schedulable nor offered: it has not
arrived. Without releases (all 0) this changes nothing.

Masks: the dependency mask ``M^d`` (released by ``t`` and all predecessors finished by
``t``, Eq. 4; the release part is robosched's, the paper has no arrivals) and the
capability/payload mask ``M^c`` (union of capabilities covers the need, summed payload
enough, Eq. 5) are computed from the problem, and :func:`masked_rewards` sets every
masked entry to ``-inf`` (the product of Eq. 3 with rewards that may be negative).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from robosched.learning.coalition.objectives import OBJECTIVE_FEATURES, objective_features
from robosched.problems.coalition import CoalitionProblem

K_MAX = 4  # capability slots; a problem's capability i goes to slot i % K_MAX
PAYLOAD_SCALE = 20.0  # the paper's payloads are U(2, 20)
TIME_SCALE = 10.0  # generated durations are U{1..10}
FAIL_CAP = 5.0  # time to failure, in TIME_SCALE units, is capped here
TASK_FEATURES = 3 + K_MAX + 4
TEAM_FEATURES = K_MAX + 5 + OBJECTIVE_FEATURES
PAIR_FEATURES = 2
DEADLINE_EVERY = 4096  # candidate pairs between two deadline checks of :meth:`Static.decision`
Team = tuple[str, ...]
Pair = tuple[str, Team]  # (task, team)


@dataclass
class Decision:
    """One decision time's tensors (numpy) and the candidates they describe."""

    x: np.ndarray  # (N, TASK_FEATURES)
    src: np.ndarray  # (E,) edges src -> dst, self-loops included
    dst: np.ndarray
    team_x: np.ndarray  # (P, TEAM_FEATURES)
    task_of: np.ndarray  # (P,) node index of each candidate's task
    excess: np.ndarray  # (P, PAIR_FEATURES): excess payload and its regret, scaled
    pairs: list[Pair]


class Static:
    """Per-problem precomputation: indices, constant features, the task graph."""

    def __init__(self, problem: CoalitionProblem, capabilities: Sequence[str] | None = None) -> None:
        from robosched.heuristics.coalition_list import critical_tail

        self.problem = problem
        caps = list(capabilities if capabilities is not None else problem.capabilities)
        self.cap_slot = {c: i % K_MAX for i, c in enumerate(caps)}
        self.task_ids = [t.id for t in problem.tasks]
        self.index = {t: i for i, t in enumerate(self.task_ids)}
        n = len(self.task_ids)
        self.preds: dict[str, list[str]] = {t: [] for t in self.task_ids}
        for a, b in problem.precedence:
            self.preds[b].append(a)
        tail = critical_tail(problem)
        base = np.zeros((n, TASK_FEATURES), dtype=np.float32)
        for i, t in enumerate(problem.tasks):
            base[i, 3:3 + K_MAX] = self.cap_vector(t.capabilities)
            base[i, 3 + K_MAX] = t.payload / PAYLOAD_SCALE
            base[i, 4 + K_MAX] = t.duration / TIME_SCALE
            base[i, 5 + K_MAX] = tail[t.id] / (TIME_SCALE * 3)
        self.base = base
        self.payload = {r.id: r.payload for r in problem.robots}
        self.robot_caps = {r.id: r.capabilities for r in problem.robots}
        self.need = {t.id: (t.capabilities, t.payload) for t in problem.tasks}
        self._singles: dict[str, list[str]] = {}
        for i, t in enumerate(problem.tasks):
            base[i, 6 + K_MAX] = len(self.singles(t.id)) / len(problem.robots)
        src = [self.index[a] for a, _ in problem.precedence]
        dst = [self.index[b] for _, b in problem.precedence]
        loops = list(range(n))
        self.src = np.asarray(src + dst + loops, dtype=np.int64)
        self.dst = np.asarray(dst + src + loops, dtype=np.int64)
        fail = {r.id: problem.failure_time(r.id) for r in problem.robots}
        self.fail = {r: math.inf if v is None else float(v) for r, v in fail.items()}
        self.any_failure = any(math.isfinite(v) for v in self.fail.values())
        self.duration = {t.id: t.duration for t in problem.tasks}
        self.release = {t.id: t.release for t in problem.tasks}
        self.objective = objective_features(problem)
        self._least: dict[tuple[frozenset[str], int], int] = {}
        self._least_arr: np.ndarray | None = None
        self._team_base: dict[Team, np.ndarray] = {}
        self._covers: dict[Team, np.ndarray] = {}
        self._task_teams: dict[str, Sequence[Team] | None] = {}  # None: too many, offered lazily
        # capabilities as bits, so that a team's cover of every task is one array test
        # (1000 tasks: 1,200 new teams took 0.5 s of the first decision one task at a time)
        bits = {c: 1 << i for i, c in enumerate(sorted({c for t in problem.tasks for c in t.capabilities}))}
        self._cap_bit = bits
        self._need_bits = None if len(bits) > 62 else np.array(
            [sum(bits[c] for c in t.capabilities) for t in problem.tasks], dtype=np.int64)
        self._need_w = np.array([t.payload for t in problem.tasks], dtype=np.float64)

    def _covers_all(self, team: Team) -> np.ndarray:
        """Over every task (bit masks, see ``__init__``): ``team`` covers its need and payload."""
        caps = sum(self._cap_bit.get(c, 0) for c in set().union(*(self.robot_caps[r] for r in team)))
        load = sum(self.payload[r] for r in team)
        assert self._need_bits is not None
        return ((self._need_bits & ~np.int64(caps)) == 0) & (load >= self._need_w)

    def singles(self, tid: str) -> list[str]:
        """The robots that can do ``tid`` alone (cached: the subteam rule asks per pair).
        Read from the robots, not from ``feasible_teams``: that would enumerate every
        minimal subteam (about 200,000 a task at 100 robots and teams of 4)."""
        v = self._singles.get(tid)
        if v is None:
            need, w = self.need[tid]
            v = self._singles[tid] = [r.id for r in self.problem.robots if need <= r.capabilities and r.payload >= w]
        return v

    def least_excess(self, tid: str) -> int:
        """The least excess payload of any team for ``tid`` among all robots (cached per
        requirement; a bounded search, see :func:`~robosched.problems.coalition_offers.offer_search`:
        0 when it found none)."""
        need, w = self.need[tid]
        key = (need, w)
        v = self._least.get(key)
        if v is None:
            from robosched.problems.coalition_offers import offer_search

            offer = offer_search(self.problem, tid, self.payload, k=1, around=False)
            v = self._least[key] = (offer.payloads[0] - w) if offer.payloads else 0
        return v

    def cap_vector(self, caps: Iterable[str]) -> np.ndarray:
        v = np.zeros(K_MAX, dtype=np.float32)
        for c in caps:
            slot = self.cap_slot.get(c)
            if slot is not None:
                v[slot] = 1.0
        return v

    def team_base(self, team: Team) -> np.ndarray:
        v = self._team_base.get(team)
        if v is None:
            v = np.zeros(TEAM_FEATURES, dtype=np.float32)
            v[:K_MAX] = self.cap_vector(set().union(*(self.robot_caps[r] for r in team)))
            v[K_MAX] = sum(self.payload[r] for r in team) / PAYLOAD_SCALE
            v[K_MAX + 1] = len(team)
            v[K_MAX + 5:] = self.objective
            self._team_base[team] = v
        return v

    def least_array(self) -> np.ndarray:
        """:meth:`least_excess` of every task, in task order (computed once)."""
        if self._least_arr is None:
            self._least_arr = np.array([self.least_excess(tid) for tid in self.task_ids], dtype=np.float64)
        return self._least_arr

    def covers(self, team: Team) -> np.ndarray:
        """Over the tasks: whether ``team`` has their capabilities and payload."""
        v = self._covers.get(team)
        if v is None:
            v = self._covers[team] = self.capability_mask([team], self.task_ids)[0].astype(np.float32)
        return v

    # ------------------------------------------------------------------ masks (Eqs. 4-5)
    def dependency_mask(self, t: float, finish: dict[str, float]) -> np.ndarray:
        """``M^d``: 1 where the task has been released by ``t`` and every predecessor of it
        has finished by ``t``."""
        return np.array(
            [
                self.release[tid] <= t and all(p in finish and finish[p] <= t for p in self.preds[tid])
                for tid in self.task_ids
            ],
            dtype=bool,
        )

    def capability_mask(self, teams: Sequence[Team], tasks: Sequence[str]) -> np.ndarray:
        """``M^c`` (teams x tasks): the team's capabilities cover the need and its payload suffices."""
        if self._need_bits is not None and tasks is self.task_ids:  # every task: as bit masks, vectorised
            return np.array([self._covers_all(team) for team in teams], dtype=bool).reshape(len(teams), len(tasks))
        out = np.zeros((len(teams), len(tasks)), dtype=bool)
        for i, team in enumerate(teams):
            caps = set().union(*(self.robot_caps[r] for r in team))
            load = sum(self.payload[r] for r in team)
            for j, tid in enumerate(tasks):
                need, w = self.need[tid]
                out[i, j] = need <= caps and load >= w
        return out

    # ------------------------------------------------------------------ state
    def decision(
        self, t: float, started: dict[str, float], finish: dict[str, float], free_at: dict[str, float],
        pairs: list[Pair], deadline: float | None = None,
    ) -> Decision:
        """The state at ``t`` (tasks ``started`` at their start, ``finish`` times) for ``pairs``.
        ``deadline`` (a :func:`time.perf_counter` value): raise :class:`TimeoutError` once it
        has passed (checked every :data:`DEADLINE_EVERY` pairs: 1000 tasks offer about
        140,000 pairs at the first decision)."""
        x = self.base.copy()
        for i, tid in enumerate(self.task_ids):
            is_started = tid in started and started[tid] < t + 1e-9 and tid in finish
            done = is_started and finish[tid] <= t
            x[i, 1] = float(is_started)
            x[i, 2] = float(not done)
            x[i, 0] = float(
                not is_started
                and self.release[tid] <= t
                and all(p in finish and finish[p] <= t for p in self.preds[tid])
            )
        return self.with_pairs(x, t, free_at, pairs, deadline)

    def with_pairs(
        self, x: np.ndarray, t: float, free_at: dict[str, float], pairs: list[Pair], deadline: float | None = None,
        all_free: bool = False,
    ) -> Decision:
        """The :class:`Decision` of task features ``x`` (as :meth:`decision` builds them) and
        ``pairs``: the team and pair features, once per distinct team and then gathered.
        ``all_free``: every team is free at ``t`` (availability 0), which spares a loop
        over the teams, as does a problem without failures (time to failure capped)."""
        waiting = x[:, 2] * (1.0 - x[:, 1])
        n_waiting = max(1.0, float(waiting.sum()))
        # per distinct team once (a team has a pair per task it may do), then gathered
        slot: dict[Team, int] = {}
        team_of = np.empty(len(pairs), dtype=np.int64)
        task_of = np.empty(len(pairs), dtype=np.int64)
        for k, (tid, team) in enumerate(pairs):
            if k % DEADLINE_EVERY == DEADLINE_EVERY - 1 and deadline is not None and time.perf_counter() >= deadline:
                raise TimeoutError("the time limit passed while a DBGM decision was built")
            j = slot.get(team)
            if j is None:
                j = slot[team] = len(slot)
            team_of[k] = j
            task_of[k] = self.index[tid]
        teams = list(slot)
        rows = np.array([self.team_base(team) for team in teams], dtype=np.float32).reshape(len(teams), TEAM_FEATURES)
        rows[:, K_MAX + 2] = 0.0 if all_free else \
            [max(0.0, max(free_at.get(r, 0.0) for r in team) - t) / TIME_SCALE for team in teams]
        rows[:, K_MAX + 3] = FAIL_CAP if not self.any_failure else \
            [min(FAIL_CAP, (min(self.fail[r] for r in team) - t) / TIME_SCALE) for team in teams]
        if teams:
            rows[:, K_MAX + 4] = np.array([self.covers(team) for team in teams]) @ waiting / n_waiting
        team_x = rows[team_of]
        over = np.array([sum(self.payload[r] for r in team) for team in teams], dtype=np.float64)[team_of]
        over -= self._need_w[task_of]
        excess = (np.stack([over, over - self.least_array()[task_of]], axis=1) / PAYLOAD_SCALE).astype(np.float32)
        return Decision(x, self.src, self.dst, team_x, task_of, excess, list(pairs))

    def offered(self, t: float, started: dict[str, float], finish: dict[str, float], free_at: dict[str, float]) -> list[Pair]:
        """The pairs the list-scheduling core would offer at ``t``: the task not started,
        released, its predecessors finished (``M^d``), a feasible team (``M^c``) all of whose members
        are free, none failing before the task would end."""
        return self._ready_pairs(t, started, finish, free_at, busy=False)

    def reservable(self, t: float, started: dict[str, float], finish: dict[str, float], free_at: dict[str, float]) -> list[Pair]:
        """The pairs a waiting policy may *reserve* at ``t``: a ready task (not started,
        released, predecessors finished) and a feasible team with a member still busy, none of whose
        members fails before the task would end if it started when the last one is free."""
        return self._ready_pairs(t, started, finish, free_at, busy=True)

    def _ready_pairs(
        self, t: float, started: dict[str, float], finish: dict[str, float], free_at: dict[str, float], busy: bool
    ) -> list[Pair]:
        """(ready task, team) pairs whose team is all free at ``t`` (``busy=False``) or has
        a member still busy (``busy=True``), starting when the team is free (or at ``t``)
        and ending before any member fails."""
        ready = self.dependency_mask(t, finish)
        out: list[Pair] = []
        for i, tid in enumerate(self.task_ids):
            if tid in started or not ready[i]:
                continue
            d = self.duration[tid]
            for team in self._teams(tid, t, free_at, busy):
                start = max(t, max(free_at.get(r, 0.0) for r in team))
                if (start > t) == busy and all(self.fail[r] >= start + d for r in team):
                    out.append((tid, team))
        return out


    def _teams(self, tid: str, t: float, free_at: dict[str, float], busy: bool) -> Sequence[Team]:
        """The task's minimal teams, or for a task with too many (see
        :func:`~robosched.heuristics.coalition_list.task_teams`) a bounded share: up to
        ``OFFERED_TEAMS`` among the robots free at ``t`` (all robots for ``busy``)."""
        from robosched.heuristics.coalition_list import OFFERED_TEAMS, task_teams

        if tid not in self._task_teams:
            self._task_teams[tid] = task_teams(self.problem, tid)
        teams = self._task_teams[tid]
        if teams is not None:
            return teams
        robots = [r.id for r in self.problem.robots]
        pool = robots if busy else [r for r in robots if free_at.get(r, 0.0) <= t]
        return self.problem.teams_among(tid, pool, OFFERED_TEAMS)


def masked_rewards(static: Static, decision: Decision, rewards: np.ndarray, t: float, finish: dict[str, float]) -> np.ndarray:
    """Eq. 3 on the candidate list: ``-inf`` where ``M^d`` or ``M^c`` is 0."""
    dep = static.dependency_mask(t, finish)
    out = np.asarray(rewards, dtype=np.float64).copy()
    for k, (tid, team) in enumerate(decision.pairs):
        j = static.index[tid]
        if not dep[j] or not static.covers(team)[j]:
            out[k] = -np.inf
    return out


def individually_completable(static: Static, tid: str, t: float) -> bool:
    """Some single robot that does not fail before the task would end can do it alone."""
    d = static.duration[tid]
    return any(static.fail[r] >= t + d for r in static.singles(tid))
