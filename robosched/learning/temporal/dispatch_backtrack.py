"""Bounded backtracking for the learned dispatcher's rollout after a dead end.

Why: a greedy rollout dead-ends when no ready task fits any robot, almost always because
a task's deadline can no longer be met: the decisions before it filled the robots it
could use (or tasks it may not overlap by proximity) with work that could have waited.
Noise alone rarely fixes that (the same urgent task is late again), so a dead end is
repaired where it arose: the *stuck* task (of the ready tasks, all refused, the one with
the earliest latest finish) is promoted to an earlier decision point, one whose decision
competes with it (a robot that can do it, or a task it may not overlap), and the policy
rolls on from there. The refusal's deadline names the points: per robot that could do the
stuck task, the first decision (on that robot, or of a task it may not overlap) that ends
after the stuck task's latest start; the nearest is tried first, then the next. Past them,
a stuck task that dead-ends again goes back twice as many competing decisions (1, 2, 4, ...).
The same promotion (task and kept decisions) is never tried twice.

Why replay and not an undo log: the rollout commits in place, and an undo would need the
core's STN to roll back committed batches. A backtrack instead copies the problem's own
network and re-appends the kept decisions without scoring them (the STN's work only,
a fraction of a scored decision); a rollout that never dead-ends pays nothing, and its
schedule is the greedy one unchanged.

Bounds: at most ``max_backtracks`` backtracks per call, and at most
:data:`UNDO_ROLLOUTS` times n undone decisions in all (``Search.undone`` counts them; a
point further back than the budget left is moved up to it), so backtracking costs at most
the scoring of that many greedy rollouts, plus the replays; and the deadline, checked by
the core at every step. Why a budget in rollouts: a dead end at scale may need one long
repair (a deadline task passed over since the first hundreds of decisions), a small
instance many short ones.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from robosched.heuristics.temporal_list import STN, Candidate, ListOutcome, TemporalListScheduler

#: decisions all backtracks of a search may undo, in rollouts of the instance (n decisions each)
UNDO_ROLLOUTS = 16
#: backtracks per dead end of the greedy rollout, by default (measured on ScheduleNet small to large)
DEFAULT_BACKTRACKS = 32


@dataclass
class Search:
    """What the backtracking did: backtracks taken and decisions undone in all."""

    backtracks: int = 0
    undone: int = 0
    levels: dict[int, int] = field(default_factory=dict)  # stuck task -> its next try (1, 2, ...)
    tried: set[tuple[int, int]] = field(default_factory=set)  # (stuck task, hash of the kept decisions) tried


Resume = Callable[[TemporalListScheduler, list[tuple[int, int, float]]], tuple[ListOutcome, list[tuple[int, int, float]],
                                                                              TemporalListScheduler]]
"""Rolls the policy on from a scheduler holding a prefix of decisions (task, robot, regret):
(the outcome, every decision of the run, the scheduler as it ended)."""


def stuck_task(sched: TemporalListScheduler) -> int | None:
    """The ready task (all refused at a dead end) with the earliest latest finish, or None."""
    ready = np.flatnonzero(sched.ready)
    if not len(ready):
        return None
    late = sched.stn.latest_of(sched.finish_ev[ready])
    return int(ready[np.lexsort((ready, late))[0]])


def competing(sched: TemporalListScheduler, task: int, decisions: list[tuple[int, int, float]]) -> np.ndarray:
    """Positions (ascending) of the decisions that compete with ``task``: a robot that can
    do it, or a task it may not overlap (proximity)."""
    robots = np.zeros(len(sched.robots), dtype=bool)
    robots[sched.pair_robot[sched.pair_ptr[task]:sched.pair_ptr[task + 1]]] = True
    near = np.zeros(len(sched.task_ids), dtype=bool)
    near[sched.conflict_idx[sched.conflict_ptr[task]:sched.conflict_ptr[task + 1]]] = True
    tasks = np.fromiter((d[0] for d in decisions), dtype=np.int64, count=len(decisions))
    robot = np.fromiter((d[1] for d in decisions), dtype=np.int64, count=len(decisions))
    return np.flatnonzero(robots[robot] | near[tasks])


def blocking_points(sched: TemporalListScheduler, task: int, decisions: list[tuple[int, int, float]]) -> list[int]:
    """The decision points (descending, distinct) where ``task`` could still have met its
    latest finish: per robot that can do it, the first decision on that robot, or of a task
    it may not overlap, that ends after the latest start ``task`` would have there (by the
    dead end's earliest times). The refusal's deadline names these decisions."""
    late = float(sched.stn.latest_of(sched.finish_ev[[task]])[0])
    if not np.isfinite(late) or not decisions:
        return []
    tasks = np.fromiter((d[0] for d in decisions), dtype=np.int64, count=len(decisions))
    robot = np.fromiter((d[1] for d in decisions), dtype=np.int64, count=len(decisions))
    ends = sched.stn.earliest_of(sched.finish_ev[tasks])
    near = np.zeros(len(sched.task_ids), dtype=bool)
    near[sched.conflict_idx[sched.conflict_ptr[task]:sched.conflict_ptr[task + 1]]] = True
    lo, hi = sched.pair_ptr[task], sched.pair_ptr[task + 1]
    points = set()
    for r, dur in zip(sched.pair_robot[lo:hi].tolist(), sched.pair_dur[lo:hi].tolist(), strict=True):
        block = np.flatnonzero(((robot == r) | near[tasks]) & (ends > late - dur))
        if len(block):
            points.add(int(block[0]))
    return sorted(points, reverse=True)


def backtrack_depth(sched: TemporalListScheduler, task: int, decisions: list[tuple[int, int, float]],
                    level: int, budget: int) -> int | None:
    """The decision point to promote ``task`` to at its ``level``-th try (1, 2, ...): the
    :func:`blocking_points` nearest the dead end first; past them (or without a deadline),
    before its ``2**j``-th most recent competing decision; never before its
    wait-predecessors are placed, undoing at most ``budget``; None where no such
    point lies before the dead end."""
    points = blocking_points(sched, task, decisions)
    if level <= len(points):
        depth = points[level - 1]
    else:
        comp = competing(sched, task, decisions)
        if not len(comp):
            return None
        back = 2 ** (level - len(points) - 1)
        depth = int(comp[max(0, len(comp) - back)])
        if points:
            depth = min(depth, points[-1] - back)
    preds = {sched.task_pos[p] for p in sched.preds[sched.task_ids[task]]}
    placed_at = [i for i, d in enumerate(decisions) if d[0] in preds]
    depth = max(depth, max(placed_at, default=-1) + 1, len(decisions) - budget, 0)
    return depth if depth < len(decisions) else None


def replay(base: STN, problem, decisions: list[tuple[int, int, float]], deadline: float | None
           ) -> TemporalListScheduler:
    """A scheduler on a copy of ``base`` with ``decisions`` appended in order (each was
    accepted in this order before, so each is accepted again: same network, same state)."""
    sched = TemporalListScheduler(problem, base=base, deadline=deadline)
    for task, robot, _ in decisions:
        t, r = sched.task_ids[task], sched.robots[robot]
        ok = sched.try_append(Candidate(r, t, int(problem.task(t).durations[r]), 0.0, 0.0, 0.0, 0.0))
        if not ok:  # pragma: no cover - a replay is deterministic
            raise RuntimeError(f"replaying decision {t} -> {r} was refused")
    return sched


def promote(sched: TemporalListScheduler, task: int) -> tuple[int, int, float] | None:
    """Append ``task`` now to the robot that finishes it first and accepts it: the decision, or None."""
    cands = sched.pairs_of(np.array([task], dtype=np.int64))
    for k in np.lexsort((cands.deadline, cands.est_finish)).tolist():
        if sched.try_append(sched.candidate(cands, k)):
            return task, int(cands.robot[k]), 0.0
    return None


def search(problem, base: STN, sched: TemporalListScheduler, decisions: list[tuple[int, int, float]],
           resume: Resume, max_backtracks: int, deadline: float | None
           ) -> tuple[ListOutcome | None, list[tuple[int, int, float]], Search]:
    """Backtrack from the dead end of ``sched`` (after ``decisions``) at most ``max_backtracks``
    times: (the first complete outcome or None, its decisions, what the search did)."""
    info = Search()
    budget = UNDO_ROLLOUTS * len(problem.tasks)
    dead = sched  # the latest dead end: its stuck task and decisions pick the next point
    while info.backtracks < max_backtracks and (deadline is None or time.perf_counter() < deadline):
        task = stuck_task(dead)
        if task is None:
            break
        level = info.levels.get(task, 1)
        depth = backtrack_depth(dead, task, decisions, level, budget - info.undone)
        key = (task, hash(tuple(decisions[:depth or 0])))
        if depth is None or key in info.tried:  # nothing new to try (the same promotion again): give up
            break
        info.tried.add(key)
        info.levels[task] = level + 1
        info.backtracks += 1
        info.undone += len(decisions) - depth
        prefix = decisions[:depth]
        sched = replay(base, problem, prefix, deadline)
        step = promote(sched, task)
        if step is None:  # the stuck task does not fit there either: further back next time
            continue
        out, tried, sched = resume(sched, [*prefix, step])
        if out.timed_out:
            return None, decisions, info
        if out.schedule is not None:
            return out, tried, info
        dead, decisions = sched, tried
    return None, decisions, info
