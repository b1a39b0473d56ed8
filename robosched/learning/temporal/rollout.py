"""Rollout of a Q network: append the best valid (task, robot) pair, backtracking on dead ends.

Why greedy over *valid* pairs only: the paper's policy is ``argmax_u Q(s, u)``; masking
with the exact STN test of :class:`~robosched.learning.temporal.state.ScheduleState` means a pair
that would make the STN inconsistent is never taken, so the final earliest-time schedule
always satisfies every constraint. The mask is exact for one step, not for the whole
future: the greedy rollout can still reach a dead end (tasks left, no valid pair), and
on the harder instances it often does (see docs/studies/temporal-gnn.md).

Why a bounded backtracking search and not more training: a dead end says *which* tasks
were starved (ready, but no consistent place on any robot even without the lookahead;
failing those, the tasks the lookahead found doomed by the most pairs), so it is cheap
to repair. On a dead end the search goes back to the most recent decision point whose
untried pairs include a starved task and takes the policy's best such pair there (by Q
value): the starved task gets placed earlier. When no such point is kept, it goes back
to the most recent decision point and takes the next-best pair (chronological
backtracking). Plain chronological backtracking was measured too: it mostly re-orders
the last few decisions and repaired few of the dead ends the directed jump repairs. Every
choice stays the policy's ranking among the valid pairs, and the Q values of a decision
point are computed once and reused. The search is bounded by ``max_backtracks`` and the
time limit; ``max_backtracks=0`` is the plain greedy rollout.

Why decision points hold no state: the live state commits in place, and a full snapshot
(its STN's distance matrix included) is taken only every :data:`SNAPSHOT_EVERY` decision
points. A backtrack restores the nearest snapshot at or before its decision point and
re-commits the pairs in between, which are the live path's (every kept decision point is
an ancestor of the live state). A copy of the matrix per decision was a fifth of a
500-task rollout that never backtracks (8 MB each); the re-commits cost a few
milliseconds per backtrack. At most :data:`KEPT_DECISIONS` decision points are kept, so
memory stays bounded on large instances.

All candidate pairs of a step are scored in one forward pass (:class:`~robosched.learning.temporal.network.FastScorer`,
compiled kernels, equal to the training forward to float32 rounding); torch runs on one thread.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
import torch

from robosched.heuristics.common import TIME_LIMIT_MESSAGE
from robosched.learning.temporal.network import FastScorer, RoboGNN, collate
from robosched.learning.temporal.state import ScheduleState, StateGraph
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem

#: default budget of dead-end recoveries: the repaired dead ends of the benchmark's
#: instances needed at most 17; a 100-task, 5-robot rollout that spends all of it costs
#: about 1.5x the greedy one (benchmarks/temporal_gnn.py times both)
DEFAULT_BACKTRACKS = 20
#: decision points kept for backtracking (the oldest are dropped first)
KEPT_DECISIONS = 64
#: a full snapshot of the state at most every this many decision points (see the module doc)
SNAPSHOT_EVERY = 8


@dataclass(frozen=True)
class RolloutOutcome:
    """The schedule (``None`` on failure), why it failed, and what the search did."""

    schedule: Schedule | None
    makespan: float | None
    steps: int  # tasks scheduled in the final (or deepest failed) partial schedule
    seconds: float
    message: str = ""
    inconsistent: bool = False  # the problem's own STN has no solution
    backtracks: int = 0  # dead ends recovered from (0 for a greedy success)
    commits: int = 0  # (task, robot) pairs appended in all, re-done ones included
    #: the appended (task index, robot index) pairs of the final (or deepest failed)
    #: partial schedule, in order: the states a DAgger round asks the expert about
    order: tuple[tuple[int, int], ...] = ()
    timed_out: bool = False  # stopped by the time limit (with or without a dead end before)


@dataclass
class _Decision:
    """A decision point: how many pairs the live path had committed before it, and its
    untried valid pairs, best Q first."""

    depth: int
    untried: np.ndarray  # (K, 2) rows (task index, robot index)


class _Snapshots:
    """Full states on the live path, by depth (ascending), for backtracking."""

    def __init__(self) -> None:
        self.states: dict[int, ScheduleState] = {}

    def take(self, state: ScheduleState) -> None:
        """Keep ``state`` (before a decision) unless a snapshot lies within
        :data:`SNAPSHOT_EVERY` pairs before it."""
        depth = len(state.order)
        if not self.states or depth - next(reversed(self.states)) >= SNAPSHOT_EVERY:
            self.states[depth] = state.copy(deep=True)

    def restore(self, path: list[tuple[int, int]], depth: int) -> ScheduleState:
        """The live path's state after its first ``depth`` pairs: the nearest snapshot at
        or before it, copied, with the pairs in between re-committed. Snapshots past
        ``depth`` (on the abandoned branch) are dropped."""
        base = max(d for d in self.states if d <= depth)
        for d in [d for d in self.states if d > depth]:
            del self.states[d]
        state = self.states[base].copy(deep=True)
        for task, robot in path[base:depth]:
            state.commit(task, robot, in_place=True)
        return state

    def drop_before(self, depth: int) -> None:
        """Forget the snapshots no decision point at ``depth`` or later needs."""
        keep = max(d for d in self.states if d <= depth)
        for d in [d for d in self.states if d < keep]:
            del self.states[d]


def _starved(state: ScheduleState) -> set[int]:
    """The dead end's cause: unscheduled tasks that are ready (no unscheduled task must
    start before them) yet have no consistent append on any robot, lookahead aside (tasks
    that merely wait for an unscheduled predecessor are not blamed); failing those, the
    tasks the lookahead found doomed by the most pairs. Call right after ``valid_mask``."""
    doomed = state.doomed_tasks  # from the dead end's own valid_mask; the raw one resets it
    lookahead = state.lookahead
    state.lookahead = False
    try:
        raw = state.valid_mask()
    finally:
        state.lookahead = lookahead
    ui = np.flatnonzero(state.robot_of < 0)
    if not len(ui):
        return set()
    s = state.s_idx[ui]
    ready = ~(state.stn.distances[np.ix_(s, s)] < 0).any(axis=1)
    starved = {int(t) for t in ui[ready & ~raw[ui].any(axis=1)]}
    # no task is out of places yet, but the lookahead saw every pair doom some: blame those
    return starved or {int(t) for t in doomed}


def _backtrack_point(stack: list[_Decision], starved: set[int]) -> tuple[int, int] | None:
    """(decision index, untried index) to resume from, or ``None`` when nothing is left."""
    if starved:
        wanted = np.fromiter(starved, dtype=np.int64)
        for k in range(len(stack) - 1, -1, -1):
            hit = np.flatnonzero(np.isin(stack[k].untried[:, 0], wanted))
            if len(hit):
                return k, int(hit[0])
    for k in range(len(stack) - 1, -1, -1):
        if len(stack[k].untried):
            return k, 0
    return None


def _dead_end_message(state: ScheduleState) -> str:
    left = [state.task_ids[i] for i in np.flatnonzero(state.robot_of < 0)]
    shown = ", ".join(left[:8]) + (" ..." if len(left) > 8 else "")
    return (
        f"gnn rollout reached a dead end after {len(state.order)} of {state.n_tasks} tasks: "
        f"no (task, robot) pair keeps the STN consistent for {shown}"
    )


def _scorer(model: RoboGNN) -> Callable[[StateGraph], torch.Tensor]:
    """The fast inference path for a plain :class:`RoboGNN` (the Q values of
    ``model(collate([g]))`` to float32 rounding); any other network (a test double, a subclass with its own
    forward) is called as it is."""
    if isinstance(model, RoboGNN) and type(model).forward is RoboGNN.forward:
        return FastScorer(model)
    return lambda g: model(collate([g]))


def rollout(
    problem: TemporalProblem,
    model: RoboGNN,
    *,
    threads: int = 1,
    max_backtracks: int = DEFAULT_BACKTRACKS,
    time_limit: float | None = None,
    method: str = "gnn",
    refresh: int = 1,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
) -> RolloutOutcome:
    """Build a schedule for ``problem`` with ``model``'s policy, recovering from up to
    ``max_backtracks`` dead ends (0: greedy) within ``time_limit`` seconds (None: no limit).

    ``refresh``: score the state (graph and forward pass) every ``refresh`` decisions and
    rank the valid pairs of the decisions in between by the last scores (1: every decision,
    the policy itself). Why: the forward pass is most of a step's time, and one commit
    changes the scores of far-away pairs little (see docs/studies/temporal-rollout-speed.md
    and docs/studies/temporal-scale.md). Pairs that
    became valid since the last scoring, or a backtrack, force a fresh scoring.

    ``noise > 0`` samples instead of ranking greedily: the pairs are ranked by
    ``Q + noise * Gumbel`` (drawn from ``rng``), i.e. the first pick is a draw from
    ``softmax(Q / noise)`` and the backtracking order a draw without replacement (the
    Gumbel top-k trick). Several sampled rollouts, the best kept, are ``gnn -O samples=N``."""
    t0 = time.perf_counter()
    if noise > 0 and rng is None:
        rng = np.random.default_rng(0)

    def perturbed(q: np.ndarray) -> np.ndarray:
        return q + noise * rng.gumbel(size=q.shape) if noise > 0 and rng is not None else q

    deadline = None if time_limit is None else t0 + float(time_limit)
    n_tasks = len(problem.tasks)

    def out_of_time(placed: int, where: str = "") -> RolloutOutcome:
        # the limit, not the instance, ended the rollout: no dead end is claimed
        detail = f"gnn rollout: {placed} of {n_tasks} tasks placed" + (f", {where}" if where else "")
        return RolloutOutcome(
            None, None, placed, time.perf_counter() - t0, f"{TIME_LIMIT_MESSAGE} ({detail})",
            backtracks=backtracks, commits=commits, order=tuple(state.order) if state is not None else (),
            timed_out=True,
        )

    state: ScheduleState | None = None
    backtracks = commits = 0
    try:
        state = ScheduleState(problem, deadline=deadline)
    except TimeoutError:  # the STN's distances or the state's arrays (13 s at 5000 tasks)
        return out_of_time(0, "while its state was built")
    if not state.consistent:
        cycle = state.stn.negative_cycle() or []
        return RolloutOutcome(
            None, None, 0, time.perf_counter() - t0,
            "the temporal constraints alone are inconsistent: " + "; ".join(cycle), inconsistent=True,
        )
    stack: list[_Decision] = []
    snapshots = _Snapshots()
    dropped = False  # whether old decision points were let go (KEPT_DECISIONS)
    scores: np.ndarray | None = None  # (tasks, robots) Q of the last scoring; nan: not scored
    since = 0  # decisions since that scoring
    deepest: ScheduleState | None = None  # the dead end that got furthest, for the message
    previous = torch.get_num_threads()
    torch.set_num_threads(max(1, threads))
    was_training = model.training
    model.eval()

    def failure(reason: str) -> RolloutOutcome:
        assert deepest is not None
        msg = _dead_end_message(deepest) + (f"; {reason}" if reason else "")
        return RolloutOutcome(
            None, None, len(deepest.order), time.perf_counter() - t0, msg, backtracks=backtracks, commits=commits,
            order=tuple(deepest.order),
        )

    step_s = 0.0  # the last decision's time: one that cannot end by the deadline is not begun
    try:
        with torch.inference_mode():
            scorer = _scorer(model)
            while not state.done:
                step_t = time.perf_counter()
                if deadline is not None and step_t + step_s > deadline:
                    if deepest is None:  # it ran out of time, not into a dead end
                        return out_of_time(len(state.order))
                    return replace(out_of_time(len(deepest.order), "backtracking from a dead end"),
                                   order=tuple(deepest.order))
                mask = state.valid_mask()
                if not mask.any():
                    if deepest is None or len(state.order) > len(deepest.order):
                        deepest = state
                    if max_backtracks <= 0:
                        return failure("")
                    if backtracks >= max_backtracks:
                        return failure(f"no valid completion within max_backtracks={max_backtracks}")
                    point = _backtrack_point(stack, _starved(state))
                    if point is None:
                        return failure(
                            f"backtracking tried every valid pair of the last {KEPT_DECISIONS} decision points"
                            if dropped else "backtracking tried every valid pair: no completion"
                        )
                    k, i = point
                    del stack[k + 1:]
                    decision = stack[k]
                    task, robot = (int(v) for v in decision.untried[i])
                    decision.untried = np.delete(decision.untried, i, axis=0)
                    state = snapshots.restore(state.order, decision.depth)
                    if not len(decision.untried):
                        del stack[k]
                    state.commit(task, robot, in_place=True)
                    backtracks += 1
                    commits += 1
                    scores = None
                    continue
                pairs = np.argwhere(mask)
                stale = None
                if scores is not None and since < refresh:
                    stale = scores[pairs[:, 0], pairs[:, 1]]
                    if np.isnan(stale).any():
                        stale = None
                if len(pairs) == 1:
                    ranked = pairs
                elif stale is not None:
                    since += 1
                    stale = perturbed(stale)
                    order = np.argsort(-stale, kind="stable") if max_backtracks > 0 else [int(np.argmax(stale))]
                    ranked = pairs[order]
                else:
                    g = state.graph(mask)
                    q = scorer(g).numpy()
                    if refresh > 1:
                        scores = np.full(mask.shape, np.nan)
                        scores[g.pairs[:, 0], g.pairs[:, 1]] = q
                        since = 1
                    q = perturbed(q)
                    order = np.argsort(-q, kind="stable") if max_backtracks > 0 else [int(np.argmax(q))]
                    ranked = g.pairs[order]
                if max_backtracks > 0 and len(ranked) > 1:
                    snapshots.take(state)
                    stack.append(_Decision(len(state.order), ranked[1:]))
                    if len(stack) > KEPT_DECISIONS:
                        del stack[0]
                        snapshots.drop_before(stack[0].depth)
                        dropped = True
                # no snapshot shares the live state's STN: it is updated in place
                state.commit(int(ranked[0, 0]), int(ranked[0, 1]), in_place=True)
                commits += 1
                step_s = time.perf_counter() - step_t
    finally:
        torch.set_num_threads(previous)
        model.train(was_training)
    seconds = time.perf_counter() - t0
    schedule = state.schedule(method=method)
    return RolloutOutcome(
        schedule, state.makespan(), len(state.order), seconds, backtracks=backtracks, commits=commits,
        order=tuple(state.order),
    )


def greedy_rollout(problem: TemporalProblem, model: RoboGNN, *, threads: int = 1) -> RolloutOutcome:
    """The plain greedy policy (no backtracking): what training validates and the baseline."""
    return rollout(problem, model, threads=threads, max_backtracks=0)


def _compile_kernels() -> None:
    """Run every kernel of the rollout once, on a small generated instance, when this
    module is imported.

    Why at import: numba compiles a kernel on its first call (about 10 s for all of them
    after an install, then a 0.3 s load from its disk cache). Methods import their module
    before their clock starts (as torch and ortools are imported), so a first rollout
    under ``--time-limit 5`` would otherwise spend its limit compiling. The calls go
    through the rollout's own code path, so the compiled argument types are the ones a
    rollout uses; the random network is built with torch's generator state restored."""
    from robosched.generators import generate

    problem = generate("temporal", "small-r2", 1, seed=0)[0]
    with torch.random.fork_rng(devices=[]), torch.inference_mode():
        scorer = FastScorer(RoboGNN().eval())
        for in_place in (False, True):
            state = ScheduleState(problem)
            for _ in range(2):
                mask = state.valid_mask()
                if not mask.any():
                    break
                scorer(state.graph(mask))
                t, j = (int(v) for v in np.argwhere(mask)[0])
                state.commit(t, j, in_place=in_place)


_compile_kernels()
