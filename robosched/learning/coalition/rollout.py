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
a new matching.

Waiting (networks trained with ``--wait``; the shipped one is not): the candidates
also hold *reservable* pairs, a ready task and a team with a member still busy
(:meth:`~robosched.learning.coalition.state.Static.reservable`; the team feature
"availability" says for how long). They compete in the same matching; a task matched to
a busy team is not started now but waits for it, and its robots are not given to another
task at this decision time. When the matching hands out no free pair, the policy waits
(returns ``None`` to the core) and the next event re-matches. Without waiting the core is
non-delay: it never leaves a robot idle beside a task it could start, which a CP-SAT
schedule often does (keeping the right robot for a task that will be ready soon): the
expert's own choices replayed without waits fall short of its objective, with waits they
meet it. A *learned* policy does not gain from it: trained the same way, the waiting
policy ends worse than the non-delay one, because a wrong wait idles robots, which the
non-delay core rules out (see docs/studies/dbgm.md).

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
picked, their ends, the robots' free times; the event time comes with the options
(``Option.time``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from robosched.heuristics.coalition_list import CoalitionOutcome, Option, run
from robosched.heuristics.common import TIME_LIMIT_MESSAGE
from robosched.learning.coalition.network import DBGMNet, FastScorer
from robosched.learning.coalition.state import Pair, Static, individually_completable, masked_rewards
from robosched.problems.coalition import CoalitionProblem

MATCHINGS = ("greedy", "hungarian")
SUBTEAMS = ("needed", "always")


def greedy_match(
    rewards: np.ndarray, pairs: list[tuple[str, tuple[str, ...]]], busy: np.ndarray | None = None
) -> list[int]:
    """Algorithm 2's traversal: indices of the chosen pairs, best first.

    ``busy`` (bool per pair: a member is still busy) is the waiting matching: each task
    follows its best pair; if that team is busy, or a better pair took one of its robots,
    the task *waits* for it (no index returned, no robot claimed), so several tasks may
    wait for one robot and a robot no task ranks first stays free. Without ``busy`` a
    task whose pair conflicts moves on to its next pair (non-delay)."""
    order = np.argsort(-rewards, kind="stable")
    used_t: set[str] = set()
    used_r: set[str] = set()
    out = []
    n_tasks = len({tid for tid, _ in pairs}) if busy is None else -1  # non-delay: stop once every task is matched
    for k in order:
        if len(used_t) == n_tasks:
            break
        if not np.isfinite(rewards[k]):
            break
        tid, team = pairs[k]
        if tid in used_t:
            continue
        blocked = used_r.intersection(team)
        if busy is None and blocked:
            continue
        used_t.add(tid)
        if busy is None or not (blocked or busy[k]):
            out.append(int(k))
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


def candidate_pairs(
    static: Static, t: float, offered: list[Pair], subteams: str, wait: bool,
    started: dict[str, float], finish: dict[str, float], free_at: dict[str, float],
) -> list[Pair]:
    """The pairs that compete at decision time ``t``, in the rollout and in training alike:
    the ``offered`` ones under the subteam rule (``needed``: a subteam only for a task no
    single robot still alive can do; all offered pairs if the rule would leave none) and,
    when waiting, the reservable ones under the same rule. Offered pairs come first."""

    alone: dict[str, bool] = {}  # per task, once (a task has as many pairs as teams)

    def can_alone(tid: str) -> bool:
        v = alone.get(tid)
        if v is None:
            v = alone[tid] = individually_completable(static, tid, t)
        return v

    def rule(pairs: list[Pair]) -> list[Pair]:
        if subteams == "always":
            return pairs
        return [p for p in pairs if len(p[1]) == 1 or not can_alone(p[0])]

    pairs = rule(offered) or list(offered)
    if wait:
        pairs += rule(static.reservable(t, started, finish, free_at))
    return pairs


#: robots above which the core offers DBGM only :data:`FLEET_OFFER_K` teams per task
FLEET_ROBOTS = 20
#: teams offered per task at fleet scale, cheapest first: at 50 robots and 500 tasks the
#: 64 of :data:`~robosched.problems.coalition_offers.OFFER_K` make most of a schedule's
#: time (the searches, then scoring and matching some 3,000 pairs per decision), and the
#: network rarely ranks a task's 9th-cheapest team first
FLEET_OFFER_K = 8


def fleet_offer_k(problem: CoalitionProblem) -> int:
    """Teams offered per task: :data:`~robosched.problems.coalition_offers.OFFER_K` (every
    team on the paper's instances, up to 10 robots) up to :data:`FLEET_ROBOTS` robots,
    :data:`FLEET_OFFER_K` above."""
    from robosched.problems.coalition_offers import OFFER_K

    return OFFER_K if len(problem.robots) <= FLEET_ROBOTS else FLEET_OFFER_K


class Shared:
    """What every rollout of one problem with one network shares: the problem's
    :class:`~robosched.learning.coalition.state.Static` (its caches: team features,
    covers, least excess), the network's numpy copy and the task graph's adjacency. A
    sampled search rolls out tens of times; building these once saves most of each."""

    def __init__(self, problem: CoalitionProblem, model: DBGMNet, capabilities: tuple[str, ...] | None = None) -> None:
        self.static = Static(problem, capabilities)
        self.scorer = FastScorer(model)
        self.adj = FastScorer.adjacency(len(self.static.task_ids), self.static.src, self.static.dst)


@dataclass
class RolloutStats:
    decisions: int = 0  # matchings computed
    pairs_scored: int = 0
    seconds: float = 0.0
    times: list[float] = field(default_factory=list)  # the decision time of each matching (DAgger's states)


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
    wait: bool | None = None  # None: as the network was trained (``model.waits``)
    deadline: float | None = None  # a time.perf_counter() value: a decision past it raises TimeoutError
    shared: Shared | None = None  # the per-problem precomputation, reused across rollouts (built if None)
    offer_k: int | None = None  # teams the core offers per task (None: :func:`fleet_offer_k`); the core reads it

    def __post_init__(self) -> None:
        if self.wait is None:
            self.wait = bool(getattr(self.model, "waits", False))
        if self.offer_k is None:
            self.offer_k = fleet_offer_k(self.problem)
        shared = self.shared or Shared(self.problem, self.model, self.capabilities)
        self.static, self.scorer, self.adj = shared.static, shared.scorer, shared.adj
        self.rng = np.random.default_rng(self.seed)
        self._reset()

    def restart(self) -> None:
        """The core begins a pass (see :data:`robosched.heuristics.coalition_list.Policy`)."""
        self._reset()

    def _reset(self) -> None:
        self.t = 0.0
        self.started: dict[str, float] = {}
        self.finish: dict[str, float] = {}
        self.free_at: dict[str, float] = {}
        self.queue: list[Option] = []

    def __call__(self, options: list[Option]) -> Option | None:
        self.t = float(options[0].time)
        forced = [o for o in options if o.task in self.forced] if self.forced else []
        if forced:
            pick = forced[0]
        else:
            # with failures the core may offer only the urgent options: check against the
            # offer itself; without, a matched pair is still on offer while its task is not
            # started and its robots are free (no per-call set of tens of thousands of pairs)
            offered = {(o.task, o.team) for o in options} if self.static.any_failure else None
            while self.queue and not self._on_offer(self.queue[0], offered):
                self.queue = []  # stale matching: compute a new one
            if not self.queue:
                by_pair = {(o.task, o.team): o for o in options}
                self.queue = [by_pair[p] for p in self._match(options) if p in by_pair]
                if not self.queue:  # every match went to a busy team: wait for the next event
                    return None
            pick = self.queue.pop(0)
        self.started[pick.task] = self.t
        self.finish[pick.task] = self.t + pick.duration
        for r in pick.team:
            self.free_at[r] = self.t + pick.duration
        return pick

    def _on_offer(self, o: Option, offered: set[Pair] | None) -> bool:
        if offered is not None:
            return (o.task, o.team) in offered
        return o.task not in self.started and all(self.free_at.get(r, 0.0) <= self.t for r in o.team)

    def candidates(self, options: list[Option]) -> list[Pair]:
        return candidate_pairs(
            self.static, self.t, [(o.task, o.team) for o in options], self.subteams, self.wait,
            self.started, self.finish, self.free_at,
        )

    def _match(self, options: list[Option]) -> list[tuple[str, tuple[str, ...]]]:
        t0 = time.perf_counter()
        pairs = self.candidates(options)
        dec = self.static.decision(self.t, self.started, self.finish, self.free_at, pairs, deadline=self.deadline)
        if self.deadline is not None and time.perf_counter() >= self.deadline:
            raise TimeoutError("the time limit passed before a DBGM decision was scored")
        r = self.scorer(dec, self.adj)
        if self.noise > 0:
            r = r + self.noise * self.rng.gumbel(size=len(r))
        r = masked_rewards(self.static, dec, r, self.t, self.finish)
        if self.matching == "greedy":
            busy = np.array([any(self.free_at.get(m, 0.0) > self.t for m in team) for _, team in pairs]) if self.wait \
                else None
            chosen = greedy_match(r, pairs, busy)
        else:
            chosen = hungarian_match(r, pairs)
        if not chosen and not self.wait:  # cannot happen (offered pairs pass the masks); keep the core going
            chosen = [0]
        self.stats.decisions += 1
        self.stats.times.append(self.t)
        self.stats.pairs_scored += len(pairs)
        self.stats.seconds += time.perf_counter() - t0
        return [pairs[k] for k in chosen]


def rollout(
    problem: CoalitionProblem, model: DBGMNet, *, matching: str = "greedy", subteams: str = "needed",
    capabilities: tuple[str, ...] | None = None, forced: frozenset[str] = frozenset(), noise: float = 0.0,
    seed: int = 0, wait: bool | None = None, deadline: float | None = None, shared: Shared | None = None,
) -> tuple[CoalitionOutcome, RolloutStats]:
    """The DBGM schedule of ``problem`` (through the coalition event core) and its stats;
    ``noise > 0`` samples: Gumbel noise of that scale on the rewards, seeded by ``seed``;
    ``wait``: whether busy teams compete (``None``: as the network was trained);
    ``deadline`` (a :func:`time.perf_counter` value): the core stops there, and so does a
    decision being built or scored (no schedule, the core's time-limit message);
    ``shared``: a :class:`Shared` of this problem and model (rollouts of one search)."""
    policy = DBGMPolicy(problem, model, matching, subteams, capabilities, forced, noise, seed, wait=wait,
                        deadline=deadline, shared=shared)
    from robosched.learning.coalition.fleet import applies, fleet_run

    try:
        if matching == "greedy" and applies(problem, forced, bool(policy.wait)):
            out = fleet_run(policy, deadline=deadline)
        else:
            out = run(problem, policy, name="dbgm", deadline=deadline)
    except TimeoutError:  # inside one decision (1000 tasks: about a second each on two shared cores)
        out = CoalitionOutcome(None, TIME_LIMIT_MESSAGE, timed_out=True)
    return out, policy.stats
