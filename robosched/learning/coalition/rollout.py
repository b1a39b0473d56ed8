"""The DBGM rollout: the learned policy inside the coalition list-scheduling core.

Times, precedence, team membership and failures come from
:func:`robosched.heuristics.coalition_list.run`, the event core of RAND, GRP and
priority, so every schedule the rollout emits is one that core builds (and passes the
validator). The core asks a policy for one (task, team) option at a time; DBGM decides
per *decision time*: on the first call at an event it scores every offered pair with
the network (its numpy copy :class:`~robosched.learning.coalition.network.FastScorer`,
same numbers, none of PyTorch's per-call overhead), masks them (Eqs. 3-5), matches
robots/subteams to tasks, and then hands the core the matched pairs one per call (best
reward first) while they are still on offer; a pair that is no longer offered triggers
a new matching. The core is non-delay (it starts something whenever a pair is
possible), so the policy never leaves a robot idle next to a task it could start; a
CP-SAT schedule may, which bounds how closely any policy in this core can follow it.

Matching (option ``matching``):

* ``greedy``: Algorithm 2, lines 14-16: take the pair with the highest masked reward,
  drop every pair sharing its task or a robot, repeat;
* ``hungarian``: ``scipy.optimize.linear_sum_assignment`` maximising the summed reward
  over the teams x tasks matrix (masked entries forbidden); subteams that share a robot
  with a better matched pair are dropped afterwards (the assignment itself only knows
  teams and tasks), and the robots left are filled greedily.

Subteams (option ``subteams``): ``needed`` (default, the paper's Algorithm 2) offers a
task's subteams only when no single robot still alive can do it (*individually
uncompletable*: line 5); ``always`` lets every feasible team compete. Either way the
pool is ``problem.feasible_teams`` (minimal covering teams up to ``max_team_size``).

The core's own bookkeeping is not exposed, so the policy mirrors it: the tasks it
picked, their ends, the robots' free times. The current event time is the largest time
at which an offered option became available (see :meth:`DBGMPolicy._now`), which is
exactly the core's ``t``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from robosched.heuristics.coalition_list import CoalitionOutcome, Option, run
from robosched.learning.coalition.network import DBGMNet, FastScorer
from robosched.learning.coalition.state import Static, individually_completable, masked_rewards
from robosched.problems.coalition import CoalitionProblem

MATCHINGS = ("greedy", "hungarian")
SUBTEAMS = ("needed", "always")


def greedy_match(rewards: np.ndarray, pairs: list[tuple[str, tuple[str, ...]]]) -> list[int]:
    """Algorithm 2's traversal: indices of the chosen pairs, best first."""
    order = np.argsort(-rewards, kind="stable")
    used_t: set[str] = set()
    used_r: set[str] = set()
    out = []
    for k in order:
        if not np.isfinite(rewards[k]):
            break
        tid, team = pairs[k]
        if tid in used_t or used_r.intersection(team):
            continue
        out.append(int(k))
        used_t.add(tid)
        used_r.update(team)
    return out


def hungarian_match(rewards: np.ndarray, pairs: list[tuple[str, tuple[str, ...]]]) -> list[int]:
    """Optimal teams x tasks assignment, then overlapping subteams resolved by reward."""
    from scipy.optimize import linear_sum_assignment

    teams = sorted({team for _, team in pairs})
    tasks = sorted({tid for tid, _ in pairs})
    ti = {t: i for i, t in enumerate(teams)}
    ki = {t: i for i, t in enumerate(tasks)}
    finite = rewards[np.isfinite(rewards)]
    if len(finite) == 0:
        return []
    lo = float(finite.min())
    # shift so every allowed entry is >= 1: a bigger matching is always preferred
    # (the paper's matching assigns until no robot or task is left)
    big = float(finite.max() - lo + 1.0) * (len(teams) + len(tasks) + 1)
    cost = np.full((len(teams), len(tasks)), big * 10.0)
    index = np.full((len(teams), len(tasks)), -1, dtype=np.int64)
    for k, (tid, team) in enumerate(pairs):
        if np.isfinite(rewards[k]):
            cost[ti[team], ki[tid]] = -(rewards[k] - lo + 1.0)
            index[ti[team], ki[tid]] = k
    rows, cols = linear_sum_assignment(cost)
    chosen = [int(index[r, c]) for r, c in zip(rows, cols) if index[r, c] >= 0]
    chosen.sort(key=lambda k: -rewards[k])
    used: set[str] = set()
    done: set[str] = set()
    out = []
    for k in chosen:
        team = pairs[k][1]
        if used.intersection(team):
            continue
        used.update(team)
        done.add(pairs[k][0])
        out.append(k)
    # what the overlap cost: fill with the best remaining disjoint pairs (greedy)
    rest = np.array([
        -np.inf if (pairs[k][0] in done or used.intersection(pairs[k][1])) else rewards[k] for k in range(len(pairs))
    ])
    return out + greedy_match(rest, pairs)


@dataclass
class RolloutStats:
    decisions: int = 0  # matchings computed
    pairs_scored: int = 0
    seconds: float = 0.0


@dataclass
class DBGMPolicy:
    """The core's policy callable (see the module docstring)."""

    problem: CoalitionProblem
    model: DBGMNet
    matching: str = "greedy"
    subteams: str = "needed"
    capabilities: tuple[str, ...] | None = None
    forced: frozenset[str] = frozenset()  # tasks to take first whenever offered (adaptation)
    noise: float = 0.0  # > 0: Gumbel noise of this scale on the rewards (sampled rollouts)
    seed: int = 0
    stats: RolloutStats = field(default_factory=RolloutStats)

    def __post_init__(self) -> None:
        self.static = Static(self.problem, self.capabilities)
        self.scorer = FastScorer(self.model)
        self.adj = FastScorer.adjacency(len(self.static.task_ids), self.static.src, self.static.dst)
        self.rng = np.random.default_rng(self.seed)
        self._reset()

    def _reset(self) -> None:
        self.t = 0.0
        self.started: dict[str, float] = {}
        self.finish: dict[str, float] = {}
        self.free_at: dict[str, float] = {}
        self.queue: list[tuple[str, tuple[str, ...]]] = []

    def _now(self, options: list[Option]) -> float:
        """The core's event time: the latest moment an offered option became possible."""
        latest = self.t
        for o in options:
            for r in o.team:
                latest = max(latest, self.free_at.get(r, 0.0))
            for p in self.static.preds[o.task]:
                latest = max(latest, self.finish[p])
        return latest

    def __call__(self, options: list[Option]) -> Option:
        if any(o.task in self.started for o in options):  # the core's second pass began
            self._reset()
        self.t = self._now(options)
        by_pair = {(o.task, o.team): o for o in options}
        forced = [o for o in options if o.task in self.forced]
        if forced:
            pick = forced[0]
        else:
            while self.queue and self.queue[0] not in by_pair:
                self.queue = []  # stale matching: compute a new one
            if not self.queue:
                self.queue = self._match(options)
            pick = by_pair[self.queue.pop(0)]
        self.started[pick.task] = self.t
        self.finish[pick.task] = self.t + pick.duration
        for r in pick.team:
            self.free_at[r] = self.t + pick.duration
        return pick

    def candidates(self, options: list[Option]) -> list[Option]:
        if self.subteams == "always":
            return options
        keep = [
            o for o in options if len(o.team) == 1 or not individually_completable(self.static, o.task, self.t)
        ]
        return keep or options

    def _match(self, options: list[Option]) -> list[tuple[str, tuple[str, ...]]]:
        t0 = time.perf_counter()
        opts = self.candidates(options)
        pairs = [(o.task, o.team) for o in opts]
        dec = self.static.decision(self.t, self.started, self.finish, self.free_at, pairs)
        r = self.scorer(dec, self.adj)
        if self.noise > 0:
            r = r + self.noise * self.rng.gumbel(size=len(r))
        r = masked_rewards(self.static, dec, r, self.t, self.finish)
        chosen = greedy_match(r, pairs) if self.matching == "greedy" else hungarian_match(r, pairs)
        if not chosen:  # cannot happen (offered pairs pass the masks); keep the core going
            chosen = [0]
        self.stats.decisions += 1
        self.stats.pairs_scored += len(pairs)
        self.stats.seconds += time.perf_counter() - t0
        return [pairs[k] for k in chosen]


def rollout(
    problem: CoalitionProblem, model: DBGMNet, *, matching: str = "greedy", subteams: str = "needed",
    capabilities: tuple[str, ...] | None = None, forced: frozenset[str] = frozenset(), noise: float = 0.0,
    seed: int = 0,
) -> tuple[CoalitionOutcome, RolloutStats]:
    """The DBGM schedule of ``problem`` (through the coalition event core) and its stats;
    ``noise > 0`` samples: Gumbel noise of that scale on the rewards, seeded by ``seed``."""
    policy = DBGMPolicy(problem, model, matching, subteams, capabilities, forced, noise, seed)
    out = run(problem, policy, name="dbgm")
    return out, policy.stats
