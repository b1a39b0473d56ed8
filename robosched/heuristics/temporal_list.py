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
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from robosched.heuristics.common import TIME_LIMIT_MESSAGE, heuristic_result, past
from robosched.problems import Assignment, Schedule, TemporalProblem
from robosched.problems.common import topological_order
from robosched.problems.temporal import ORIGIN
from robosched.result import Result
from robosched.stn import Edge, STNTimeoutError, TemporalSTN

if TYPE_CHECKING:
    from robosched.settings import SolveSettings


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


@dataclass(frozen=True, slots=True)
class Candidates:
    """One step's candidate pairs as parallel arrays, one entry per (robot, task) pair.

    Why arrays: at 1000 tasks and 50 robots a step has ~40,000 pairs; building a
    :class:`Candidate` for each and sorting them in Python took most of a second per step.
    ``task`` and ``robot`` index ``problem.task_ids`` and ``problem.robots``.
    """

    task: np.ndarray
    robot: np.ndarray
    duration: np.ndarray
    est_start: np.ndarray
    est_finish: np.ndarray
    deadline: np.ndarray
    robot_free: np.ndarray

    def __len__(self) -> int:
        return len(self.task)


Order = Callable[[Candidates], Iterable[int]]
"""Ranks one step's candidates: their indices, best first (a rule may look at all of them)."""


def by_columns(keys: Callable[[Candidates], list[np.ndarray]]) -> Order:
    """An :data:`Order` by the arrays ``keys`` gives, most significant first (smallest
    first; ties keep the pairs' order: tasks in instance order, robots in the order of the
    task's durations).

    Lazy: the first index comes from one pass per key over the pairs still tied (most
    steps take it, its append fits); the full sort runs only when it does not."""

    def order(cands: Candidates) -> Iterator[int]:
        if not len(cands):
            return
        cols = keys(cands)
        tied = np.arange(len(cands))
        for col in cols:
            vals = np.asarray(col)[tied]
            tied = tied[vals == vals.min()]
            if len(tied) == 1:
                break
        first = int(tied[0])
        yield first
        for k in np.lexsort(tuple(reversed(cols))):
            if k != first:
                yield int(k)

    return order


@dataclass(frozen=True, slots=True)
class ListOutcome:
    schedule: Schedule | None
    message: str = ""
    steps: int = 0
    timed_out: bool = False  # the deadline came before a complete schedule


def lower_bound(problem: TemporalProblem, stn: TemporalSTN | None = None) -> float | None:
    """A valid makespan lower bound: the STN's earliest finish of any task, or the total
    shortest work spread evenly over the robots (whichever is larger). Cheap by design;
    pass the problem's own ``stn`` (before any append) to skip building it again.
    ``None`` when the temporal constraints alone are inconsistent (nothing to bound)."""
    stn = stn if stn is not None else TemporalSTN.from_problem(problem)
    if not stn.is_consistent():
        return None
    latest_finish = max(stn.earliest(f"{t.id}:finish") for t in problem.tasks)
    work = sum(t.min_duration for t in problem.tasks) / len(problem.robots)
    return float(max(latest_finish, math.ceil(work)))


class TemporalListScheduler:
    """Appends tasks to robots one at a time, keeping the STN consistent.

    ``allocation`` (task -> robot), when given, restricts every task to that robot
    (Tercio's sequencer); otherwise each task may go to any robot that can do it.
    ``base``: the problem's own STN (:meth:`TemporalSTN.from_problem`, nothing appended),
    copied instead of computed again (an all-pairs solve: 0.4 s at 1000 tasks).
    ``deadline`` (a :func:`time.perf_counter` value) bounds that solve: past it,
    :class:`~robosched.stn.STNTimeoutError` (see :func:`timed_out`).
    """

    def __init__(
        self, problem: TemporalProblem, allocation: Mapping[str, str] | None = None, base: TemporalSTN | None = None,
        deadline: float | None = None,
    ) -> None:
        self.problem = problem
        self.allocation = dict(allocation or {})
        self.fail = {r: problem.failure_time(r) for r in problem.robots}
        self.stn = base.copy() if base is not None else TemporalSTN.from_problem(problem, deadline=deadline)
        self.last: dict[str, str | None] = dict.fromkeys(problem.robots)
        self.robot_of: dict[str, str] = {}
        self.preds: dict[str, set[str]] = {t: set() for t in problem.task_ids}
        for w in problem.waits:
            self.preds[w.second].add(w.first)
        self.conflicts: dict[str, set[str]] = {t: set() for t in problem.task_ids}
        for a, b in problem.conflicting_pairs():
            self.conflicts[a].add(b)
            self.conflicts[b].add(a)
        self._index_arrays()

    def _index_arrays(self) -> None:
        """The static pair and event arrays :meth:`table` reads each step."""
        problem, idx = self.problem, self.stn.index
        self.task_ids = list(problem.task_ids)
        self.robots = list(problem.robots)
        self.task_pos = {t: i for i, t in enumerate(self.task_ids)}
        self.robot_pos = {r: i for i, r in enumerate(self.robots)}
        pairs = [
            (i, self.robot_pos[r], task.durations[r])
            for i, task in enumerate(problem.tasks)
            for r in ([self.allocation[task.id]] if task.id in self.allocation else task.durations)
        ]
        arr = np.array(pairs, dtype=np.int64).reshape(-1, 3)
        self.pair_task, self.pair_robot, self.pair_dur = arr[:, 0], arr[:, 1], arr[:, 2].astype(float)
        self.start_ev = np.array([idx[f"{t}:start"] for t in self.task_ids], dtype=np.int64)
        self.finish_ev = np.array([idx[f"{t}:finish"] for t in self.task_ids], dtype=np.int64)
        self.fail_at = np.array([math.inf if self.fail[r] is None else float(self.fail[r]) for r in self.robots])
        self.placed = np.zeros(len(self.task_ids), dtype=bool)
        self.waiting_on = np.array([len(self.preds[t]) for t in self.task_ids], dtype=np.int64)
        self.successors: dict[str, list[str]] = {t: [] for t in self.task_ids}
        for w in problem.waits:
            self.successors[w.first].append(w.second)
        # the proximity conflicts as CSR rows (task -> conflicting task indices), for one
        # vectorised max per step
        rows = [sorted(self.task_pos[c] for c in self.conflicts[t]) for t in self.task_ids]
        self.conflict_ptr = np.cumsum([0] + [len(r) for r in rows])
        self.conflict_idx = np.array([c for r in rows for c in r], dtype=np.int64)
        self.has_conflicts = np.diff(self.conflict_ptr) > 0

    # ------------------------------------------------------------------ candidates
    def table(self) -> Candidates:
        """Every (robot, task) pair that could be appended now, with estimated times."""
        d = self.stn.distances
        earliest_finish = -d[self.finish_ev, 0]
        free = np.zeros(len(self.robots))
        for r, t in self.last.items():
            if t is not None:
                free[self.robot_pos[r]] = earliest_finish[self.task_pos[t]]
        ready = ~self.placed & (self.waiting_on == 0)
        after = np.zeros(len(self.task_ids))  # the latest earliest finish of a placed conflicting task
        if len(self.conflict_idx):
            vals = np.where(self.placed[self.conflict_idx], earliest_finish[self.conflict_idx], 0.0)
            rows = np.flatnonzero(self.has_conflicts)
            after[rows] = np.maximum(np.maximum.reduceat(vals, self.conflict_ptr[rows]), 0.0)
        sel = np.flatnonzero(ready[self.pair_task])
        task, robot, dur = self.pair_task[sel], self.pair_robot[sel], self.pair_dur[sel]
        start0 = -d[self.start_ev[task], 0]
        finish0 = earliest_finish[task]
        est = np.maximum(np.maximum(start0, free[robot]), after[task])
        finish = np.maximum(finish0, est + dur)
        ok = finish <= self.fail_at[robot]  # a robot that stops before it could end the task is not offered
        task, robot = task[ok], robot[ok]
        return Candidates(
            task, robot, dur[ok], est[ok], finish[ok], d[0, self.finish_ev[task]], free[robot]
        )

    def candidate(self, cands: Candidates, k: int) -> Candidate:
        """Pair ``k`` of ``cands`` as a :class:`Candidate`."""
        return Candidate(
            self.robots[int(cands.robot[k])], self.task_ids[int(cands.task[k])], int(cands.duration[k]),
            float(cands.est_start[k]), float(cands.est_finish[k]), float(cands.deadline[k]),
            float(cands.robot_free[k]),
        )

    def candidates(self) -> list[Candidate]:
        """:meth:`table` as a list of :class:`Candidate` (for inspection and tests)."""
        cands = self.table()
        return [self.candidate(cands, k) for k in range(len(cands))]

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
        self.placed[self.task_pos[c.task]] = True
        for s in self.successors[c.task]:
            self.waiting_on[self.task_pos[s]] -= 1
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
    def run(self, order: Order, deadline: float | None = None) -> ListOutcome:
        """Append the best pair ``order`` ranks first that fits, until every task is placed.

        ``deadline`` (a :func:`time.perf_counter` value) is checked before each step and
        between refused tries; past it the run stops with ``timed_out`` and no schedule
        (a partial list schedule is not a schedule)."""
        if not self.stn.is_consistent():
            cycle = self.stn.negative_cycle() or []
            return ListOutcome(None, "the temporal constraints alone are inconsistent: " + "; ".join(cycle))
        n = len(self.problem.tasks)
        steps = 0
        while len(self.robot_of) < n:
            if past(deadline):
                return self._timed_out(steps)
            cands = self.table()
            placed, best = False, None
            for tries, k in enumerate(order(cands)):
                c = self.candidate(cands, int(k))
                best = best or c
                if self.try_append(c):
                    placed = True
                    break
                if tries % 16 == 15 and past(deadline):
                    return self._timed_out(steps)
            if not placed:
                left = [t for t in self.problem.task_ids if t not in self.robot_of]
                why = (
                    self.explain(best)
                    if best is not None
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

    def _timed_out(self, steps: int) -> ListOutcome:
        n = len(self.problem.tasks)
        return ListOutcome(
            None, f"{TIME_LIMIT_MESSAGE} ({len(self.robot_of)} of {n} tasks placed)", steps, timed_out=True
        )

    def schedule(self) -> Schedule:
        times = self.stn.earliest_times()
        rows = [
            Assignment(t, (self.robot_of[t],), round(times[f"{t}:start"]), round(times[f"{t}:finish"]))
            for t in self.problem.task_ids
        ]
        rows.sort(key=lambda a: (a.start, a.task))
        return Schedule(assignments=tuple(rows))


def timed_out(problem: TemporalProblem, method: str, started: float, bound: float | None = None) -> Result:
    """``unknown`` with :data:`TIME_LIMIT_MESSAGE`: the limit passed before a schedule
    (for instance while the STN's distances were still being computed)."""
    return heuristic_result(problem, method, None, started, message=TIME_LIMIT_MESSAGE, bound=bound)


def failure_refusal(problem: TemporalProblem, method: str, started: float) -> Result | None:
    """``infeasible`` with the proof where robot failures leave some task no robot, else
    None: the check every temporal heuristic makes before it searches."""
    from robosched.analysis.temporal import failure_infeasibility
    from robosched.heuristics.common import infeasible_result

    proof = failure_infeasibility(problem)
    return None if proof is None else infeasible_result(problem, method, started, proof)


def run_ranked(
    problem: TemporalProblem,
    settings: SolveSettings,
    method: str,
    ranking: Callable[[], Callable[[Candidates], list[np.ndarray]]],
    metrics: Mapping[str, object] | None = None,
) -> Result:
    """One list-scheduling run of ``method`` within ``settings``' limit, its candidates
    ranked column by column by what ``ranking()`` returns (built only once the failure
    check has passed); why one function: EDF and the priority rules differ only there."""
    t0 = settings.started
    refused = failure_refusal(problem, method, t0)
    if refused is not None:
        return refused
    deadline = settings.deadline()
    rank = ranking()
    try:
        sched = TemporalListScheduler(problem, deadline=deadline)
    except STNTimeoutError:
        return timed_out(problem, method, t0)
    bound = lower_bound(problem, sched.stn)
    out = sched.run(by_columns(rank), deadline)
    extra = {} if metrics is None else {"metrics": dict(metrics)}
    return heuristic_result(problem, method, out.schedule, t0, message=out.message, bound=bound, **extra)


def robot_name_ranks(problem: TemporalProblem) -> np.ndarray:
    """Each robot's (by index) rank in name order: the list heuristics' last tie-break, so
    the instance's robot order never decides."""
    by_name = sorted(problem.robots)
    return np.array([by_name.index(r) for r in problem.robots])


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
