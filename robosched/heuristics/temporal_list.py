"""The one list-scheduling core shared by the temporal heuristics (EDF, priority, Tercio).

Why one core: EDF, the priority rules and Tercio's sequencer differ only in *which*
(robot, task) pair they append next; keeping times consistent is the same job for all of
them, and doing it once keeps them honest. The core keeps a :class:`TemporalSTN` of the
partial schedule. Appending task ``t`` to robot ``r`` adds, all or nothing:

* ``t``'s duration on ``r`` (finish - start == d);
* ``r``'s previous task finishes before ``t`` starts;
* every already-scheduled task that the proximity rule forbids to overlap with ``t``
  finishes before ``t`` starts;
* when ``r`` fails at ``T``, ``t`` finishes by ``T`` (a pair that cannot is not offered).

A choice that would make the STN inconsistent is never taken; the next-ranked one is tried
instead. When no pair can be appended the run fails with the reason (the constraints on a
negative cycle of the best-ranked attempt). Only tasks whose wait-predecessors are already
scheduled are candidates, so the append order follows the precedence graph. The final
times are the STN's earliest consistent times, integral because every bound is.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from robosched.problems import Assignment, Schedule, TemporalProblem
from robosched.problems.common import topological_order
from robosched.problems.temporal import ORIGIN
from robosched.stn import Edge, TemporalSTN


@dataclass(frozen=True, slots=True)
class Candidate:
    """Appending ``task`` to ``robot``, with the STN's estimate of its times."""

    robot: str
    task: str
    duration: int
    est_start: float  # earliest start given the robot's last task and proximity
    est_finish: float
    deadline: float  # latest finish the STN allows (inf if none)
    robot_free: float  # earliest finish of the robot's last task (0 if idle)


Order = Callable[[list[Candidate]], list[Candidate]]
"""Ranks one step's candidates, best first (a rule may look at all of them)."""


def by_key(key: Callable[[Candidate], tuple]) -> Order:
    """An :data:`Order` that sorts by ``key`` (smallest first)."""
    return lambda cands: sorted(cands, key=key)


@dataclass(frozen=True, slots=True)
class ListOutcome:
    schedule: Schedule | None
    message: str = ""
    steps: int = 0


def lower_bound(problem: TemporalProblem) -> float | None:
    """A valid makespan lower bound: the STN's earliest finish of any task, or the total
    shortest work spread evenly over the robots (whichever is larger). Cheap by design.
    ``None`` when the temporal constraints alone are inconsistent (nothing to bound)."""
    stn = TemporalSTN.from_problem(problem)
    if not stn.is_consistent():
        return None
    latest_finish = max(stn.earliest(f"{t.id}:finish") for t in problem.tasks)
    work = sum(t.min_duration for t in problem.tasks) / len(problem.robots)
    return float(max(latest_finish, math.ceil(work)))


class TemporalListScheduler:
    """Appends tasks to robots one at a time, keeping the STN consistent.

    ``allocation`` (task -> robot), when given, restricts every task to that robot
    (Tercio's sequencer); otherwise each task may go to any robot that can do it.
    """

    def __init__(self, problem: TemporalProblem, allocation: Mapping[str, str] | None = None) -> None:
        self.problem = problem
        self.allocation = dict(allocation or {})
        self.fail = {r: problem.failure_time(r) for r in problem.robots}
        self.stn = TemporalSTN.from_problem(problem)
        self.last: dict[str, str | None] = dict.fromkeys(problem.robots)
        self.robot_of: dict[str, str] = {}
        self.preds: dict[str, set[str]] = {t: set() for t in problem.task_ids}
        for w in problem.waits:
            self.preds[w.second].add(w.first)
        self.conflicts: dict[str, set[str]] = {t: set() for t in problem.task_ids}
        for a, b in problem.conflicting_pairs():
            self.conflicts[a].add(b)
            self.conflicts[b].add(a)

    # ------------------------------------------------------------------ candidates
    def _earliest(self, d: np.ndarray, event: str) -> float:
        return 0.0 - float(d[self.stn.index[event], 0])

    def candidates(self) -> list[Candidate]:
        """Every (robot, task) pair that could be appended now, with estimated times."""
        d = self.stn.distances
        out: list[Candidate] = []
        free = {r: (self._earliest(d, f"{t}:finish") if t is not None else 0.0) for r, t in self.last.items()}
        for task in self.problem.tasks:
            tid = task.id
            if tid in self.robot_of or not self.preds[tid] <= self.robot_of.keys():
                continue
            start0 = self._earliest(d, f"{tid}:start")
            finish0 = self._earliest(d, f"{tid}:finish")
            deadline = float(d[0, self.stn.index[f"{tid}:finish"]])
            after_conflicts = max(
                (self._earliest(d, f"{c}:finish") for c in self.conflicts[tid] if c in self.robot_of), default=0.0
            )
            robots = [self.allocation[tid]] if tid in self.allocation else list(task.durations)
            for r in robots:
                dur = task.durations[r]
                est = max(start0, free[r], after_conflicts)
                finish = max(finish0, est + dur)
                fail = self.fail[r]
                if fail is not None and finish > fail:  # r stops before it could end the task
                    continue
                out.append(Candidate(r, tid, dur, est, finish, deadline, free[r]))
        return out

    def _constraints(self, c: Candidate) -> list[tuple[str, str, float]]:
        s, f = f"{c.task}:start", f"{c.task}:finish"
        cons: list[tuple[str, str, float]] = [(s, f, c.duration), (f, s, -c.duration)]
        before = [c2 for c2 in self.conflicts[c.task] if c2 in self.robot_of]
        prev = self.last[c.robot]
        if prev is not None and prev not in before:
            before.append(prev)
        cons += [(s, f"{b}:finish", 0) for b in before]  # X_b.finish - X_t.start <= 0
        fail = self.fail[c.robot]
        if fail is not None:
            cons.append((ORIGIN, f, fail))  # X_t.finish - X_origin <= failure time
        return cons

    def try_append(self, c: Candidate) -> bool:
        """Append ``c`` if the STN stays consistent (all constraints or none)."""
        if not self.stn.add_constraints(self._constraints(c)):
            return False
        self.last[c.robot] = c.task
        self.robot_of[c.task] = c.robot
        return True

    def explain(self, c: Candidate) -> str:
        """Why appending ``c`` is impossible: the constraints on a negative cycle."""
        idx = self.stn.index
        edges = list(self.stn.edges) + [
            Edge(idx[u], idx[v], b, f"append {c.task} to robot {c.robot}: {v} - {u} <= {b}")
            for u, v, b in self._constraints(c)
        ]
        cycle = TemporalSTN(self.stn.events, edges).negative_cycle() or []
        return "; ".join(cycle[:8])

    # ------------------------------------------------------------------ driver
    def run(self, order: Order) -> ListOutcome:
        """Append the best pair ``order`` ranks first that fits, until every task is placed."""
        if not self.stn.is_consistent():
            cycle = self.stn.negative_cycle() or []
            return ListOutcome(None, "the temporal constraints alone are inconsistent: " + "; ".join(cycle))
        n = len(self.problem.tasks)
        steps = 0
        while len(self.robot_of) < n:
            cands = order(self.candidates())
            if not any(self.try_append(c) for c in cands):
                left = [t for t in self.problem.task_ids if t not in self.robot_of]
                why = (
                    self.explain(cands[0])
                    if cands
                    else "no task has all its predecessors scheduled and a robot that does not fail before it ends"
                )
                return ListOutcome(
                    None,
                    f"stuck after {len(self.robot_of)} of {n} tasks: no remaining task "
                    f"({', '.join(left[:10])}{'...' if len(left) > 10 else ''}) can be appended to any robot "
                    f"consistently (best attempt fails on: {why})",
                    steps,
                )
            steps += 1
        return ListOutcome(self.schedule(), steps=steps)

    def schedule(self) -> Schedule:
        times = self.stn.earliest_times()
        rows = [
            Assignment(t, (self.robot_of[t],), round(times[f"{t}:start"]), round(times[f"{t}:finish"]))
            for t in self.problem.task_ids
        ]
        rows.sort(key=lambda a: (a.start, a.task))
        return Schedule(assignments=tuple(rows))


def robot_mean_durations(problem: TemporalProblem) -> dict[str, float]:
    """Mean duration of the tasks each robot can do (EDF's robot order)."""
    out: dict[str, float] = {}
    for r in problem.robots:
        ds = [t.durations[r] for t in problem.tasks if r in t.durations]
        out[r] = sum(ds) / len(ds) if ds else math.inf
    return out


def tail_work(problem: TemporalProblem) -> dict[str, float]:
    """Most work remaining: a task's mean duration plus the longest chain of its
    wait-successors' mean durations and waits (the critical tail)."""
    succ: dict[str, list[tuple[str, int]]] = {t: [] for t in problem.task_ids}
    for w in problem.waits:
        succ[w.first].append((w.second, w.wait))
    order = topological_order(list(problem.task_ids), ((w.first, w.second) for w in problem.waits))
    tail: dict[str, float] = {}
    for t in reversed(order):  # successors first; waits are acyclic (validated)
        tail[t] = problem.task(t).mean_duration + max((w + tail[s] for s, w in succ[t]), default=0.0)
    return tail
