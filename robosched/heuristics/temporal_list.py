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

Two cores keep the STN, behind one interface (``core=``): the dense all-pairs matrix
(:class:`~robosched.stn.TemporalSTN`), fastest on small instances, and the sparse
incremental one (:class:`~robosched.stn_sparse.SparseSTN`), ``O(affected edges)`` per append;
both give the same times and the same accept/reject, so the same schedules. At scale the
table keeps a window of the most urgent ready tasks (see
:mod:`robosched.heuristics.temporal_window` for both choices and their defaults).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass
from itertools import chain
from typing import TYPE_CHECKING

import numpy as np

from robosched.heuristics.common import TIME_LIMIT_MESSAGE, heuristic_result, past
from robosched.heuristics.temporal_window import (
    Ready,
    Urgency,
    earliest_start,
    most_urgent,
    pick_core,
    pick_window,
)
from robosched.problems import Assignment, Schedule, TemporalProblem
from robosched.problems.common import topological_order
from robosched.problems.temporal import ORIGIN
from robosched.result import Result
from robosched.stn import Edge, STNTimeoutError, TemporalSTN
from robosched.stn_sparse import SparseSTN

if TYPE_CHECKING:
    from robosched.settings import SolveSettings

STN = TemporalSTN | SparseSTN


def problem_stn(problem: TemporalProblem, core: str = "auto", deadline: float | None = None) -> STN:
    """The problem's own STN in the core ``core`` picks for its size (see
    :func:`~robosched.heuristics.temporal_window.pick_core`), to copy into schedulers."""
    cls = SparseSTN if pick_core(len(problem.tasks), core) == "sparse" else TemporalSTN
    return cls.from_problem(problem, deadline=deadline)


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


def lower_bound(problem: TemporalProblem, stn: STN | None = None) -> float | None:
    """A valid makespan lower bound: the STN's earliest finish of any task, or the total
    shortest work spread evenly over the robots (whichever is larger). Cheap by design;
    pass the problem's own ``stn`` (before any append) to skip building it again.
    ``None`` when the temporal constraints alone are inconsistent (nothing to bound)."""
    stn = stn if stn is not None else problem_stn(problem)
    if not stn.is_consistent():
        return None
    latest_finish = max(stn.earliest(f"{t.id}:finish") for t in problem.tasks)
    work = sum(t.min_duration for t in problem.tasks) / len(problem.robots)
    return float(max(latest_finish, math.ceil(work)))


class TemporalListScheduler:
    """Appends tasks to robots one at a time, keeping the STN consistent.

    ``allocation`` (task -> robot), when given, restricts every task to that robot
    (Tercio's sequencer); otherwise each task may go to any robot that can do it.
    ``base``: the problem's own STN (:func:`problem_stn`, nothing appended), copied instead
    of computed again (an all-pairs solve: 0.4 s at 1000 tasks); its class is the core then.
    ``deadline`` (a :func:`time.perf_counter` value) bounds that solve: past it,
    :class:`~robosched.stn.STNTimeoutError` (see :func:`timed_out`).
    ``core``: ``"dense"``, ``"sparse"`` or ``"auto"`` (by size); ``window``: the ready tasks
    :meth:`table` offers, ``"auto"`` (by size), ``None`` (all) or a width, ranked by
    ``urgency`` (default :func:`~robosched.heuristics.temporal_window.earliest_start`).
    """

    def __init__(
        self, problem: TemporalProblem, allocation: Mapping[str, str] | None = None, base: STN | None = None,
        deadline: float | None = None, *, core: str = "auto", window: int | str | None = "auto",
        urgency: Urgency | None = None,
    ) -> None:
        self.problem = problem
        self.allocation = dict(allocation or {})
        self.fail = {r: problem.failure_time(r) for r in problem.robots}
        self.stn: STN = base.copy() if base is not None else problem_stn(problem, core, deadline)
        self.window = pick_window(len(problem.tasks), window)
        self.urgency = urgency or earliest_start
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
        sizes, self.pair_robot, self.pair_dur = duration_pairs(problem, self.allocation)
        self.pair_task = np.repeat(np.arange(len(sizes)), sizes)
        self.pair_ptr = np.concatenate(([0], np.cumsum(sizes)))  # task i's pairs: pair_ptr[i]:pair_ptr[i + 1]
        self.min_duration = np.array([min(t.durations.values()) for t in problem.tasks], dtype=float)
        self.last_idx = np.full(len(self.robots), -1, dtype=np.int64)  # each robot's last task (-1: none)
        self.start_ev = np.array([idx[f"{t}:start"] for t in self.task_ids], dtype=np.int64)
        self.finish_ev = np.array([idx[f"{t}:finish"] for t in self.task_ids], dtype=np.int64)
        self.fail_at = np.array([math.inf if self.fail[r] is None else float(self.fail[r]) for r in self.robots])
        self.placed = np.zeros(len(self.task_ids), dtype=bool)
        self.waiting_on = np.array([len(self.preds[t]) for t in self.task_ids], dtype=np.int64)
        self.ready = self.waiting_on == 0  # not placed, every wait-predecessor placed: kept by try_append
        self.any_failure = bool(np.isfinite(self.fail_at).any())
        self.successors: dict[str, list[str]] = {t: [] for t in self.task_ids}
        for w in problem.waits:
            self.successors[w.first].append(w.second)
        # the proximity conflicts as CSR rows (task -> conflicting task indices), for one
        # vectorised max per step
        rows = [sorted(self.task_pos[c] for c in self.conflicts[t]) for t in self.task_ids]
        self.conflict_ptr = np.cumsum([0] + [len(r) for r in rows])
        self.conflict_idx = np.array([c for r in rows for c in r], dtype=np.int64)

    # ------------------------------------------------------------------ candidates
    def table(self, full: bool = False) -> Candidates:
        """Every (robot, task) pair that could be appended now, with estimated times; only
        the window's tasks when a window is set, unless ``full``."""
        ready = np.flatnonzero(self.ready)
        free = self.robot_free()
        if self.window is not None and not full and len(ready) > self.window:
            ready = ready[most_urgent(self.urgency(self.ready_tasks(ready, free)), self.window)]
        return self.pairs_of(ready, free)

    def robot_free(self) -> np.ndarray:
        """Each robot's earliest finish of its last task (0 if idle)."""
        free = np.zeros(len(self.robots))
        busy = np.flatnonzero(self.last_idx >= 0)
        if len(busy):
            free[busy] = self.stn.earliest_of(self.finish_ev[self.last_idx[busy]])
        return free

    def ready_tasks(self, tasks: np.ndarray, free: np.ndarray | None = None) -> Ready:
        """The :class:`~robosched.heuristics.temporal_window.Ready` view of ``tasks``
        (``free``: :meth:`robot_free`, if the caller has it)."""
        stn = self.stn
        free = self.robot_free() if free is None else free
        return Ready(
            tasks, stn.earliest_of(self.start_ev[tasks]), stn.earliest_of(self.finish_ev[tasks]),
            stn.latest_of(self.finish_ev[tasks]), self.min_duration[tasks], float(free.min()) if len(free) else 0.0,
        )

    def _after(self, tasks: np.ndarray) -> np.ndarray:
        """Per task of ``tasks``, the latest earliest finish of a placed task it may not
        overlap (0 if none): the proximity rows of these tasks only."""
        after = np.zeros(len(tasks))
        first = self.conflict_ptr[tasks]
        count = self.conflict_ptr[tasks + 1] - first
        total = int(count.sum())
        if not total:
            return after
        offset = np.cumsum(count) - count
        idx = self.conflict_idx[np.repeat(first - offset, count) + np.arange(total)]
        vals = np.zeros(total)
        done = self.placed[idx]
        vals[done] = self.stn.earliest_of(self.finish_ev[idx[done]])
        rows = np.flatnonzero(count)
        after[rows] = np.maximum(np.maximum.reduceat(vals, offset[rows]), 0.0)
        return after

    def pairs_of(self, tasks: np.ndarray, free: np.ndarray | None = None) -> Candidates:
        """The candidate pairs of ``tasks`` (ascending indices into ``task_ids``); ``free``:
        :meth:`robot_free`, if the caller has it. Task-level times are read once per task."""
        stn = self.stn
        first = self.pair_ptr[tasks]
        count = self.pair_ptr[tasks + 1] - first
        offset = np.cumsum(count) - count
        sel = np.repeat(first - offset, count) + np.arange(int(count.sum()))
        task, robot, dur = self.pair_task[sel], self.pair_robot[sel], self.pair_dur[sel]
        free = self.robot_free() if free is None else free
        start0 = np.repeat(np.maximum(stn.earliest_of(self.start_ev[tasks]), self._after(tasks)), count)
        finish0 = np.repeat(stn.earliest_of(self.finish_ev[tasks]), count)
        late = np.repeat(stn.latest_of(self.finish_ev[tasks]), count)
        robot_free = free[robot]
        est = np.maximum(start0, robot_free)
        finish = np.maximum(finish0, est + dur)
        if not self.any_failure:
            return Candidates(task, robot, dur, est, finish, late, robot_free)
        ok = finish <= self.fail_at[robot]  # a robot that stops before it could end the task is not offered
        if ok.all():
            return Candidates(task, robot, dur, est, finish, late, robot_free)
        return Candidates(task[ok], robot[ok], dur[ok], est[ok], finish[ok], late[ok], robot_free[ok])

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
        self.last_idx[self.robot_pos[c.robot]] = self.task_pos[c.task]
        self.robot_of[c.task] = c.robot
        self.placed[self.task_pos[c.task]] = True
        self.ready[self.task_pos[c.task]] = False
        for s in self.successors[c.task]:
            j = self.task_pos[s]
            self.waiting_on[j] -= 1
            self.ready[j] = self.waiting_on[j] == 0
        return True

    def explain(self, c: Candidate) -> str:
        """Why appending ``c`` is impossible: the constraints on a negative cycle."""
        cons = self._constraints(c)
        labels = [f"append {c.task} to robot {c.robot}: {v} - {u} <= {b}" for u, v, b in cons]
        if isinstance(self.stn, SparseSTN):
            trial = self.stn.copy()
            cycle = [] if trial.add_constraints(cons, labels) else trial.refusal()
            return "; ".join(cycle[:8])
        idx = self.stn.index
        edges = list(self.stn.edges) + [
            Edge(idx[u], idx[v], b, label) for (u, v, b), label in zip(cons, labels, strict=True)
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
            placed, best = self._step(order, self.table(), deadline)
            if placed is None:
                return self._timed_out(steps)
            if not placed and self.window is not None:  # nothing in the window fits: every ready task
                placed, best = self._step(order, self.table(full=True), deadline)
                if placed is None:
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

    def _step(self, order: Order, cands: Candidates, deadline: float | None) -> tuple[bool | None, Candidate | None]:
        """Append the best pair of ``cands`` that fits: (appended, the best-ranked pair);
        ``None`` when ``deadline`` passed between refused tries."""
        best = None
        for tries, k in enumerate(order(cands)):
            c = self.candidate(cands, int(k))
            best = best or c
            if self.try_append(c):
                return True, best
            if tries % 16 == 15 and past(deadline):
                return None, best
        return False, best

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
    urgency: Urgency | None = None,
    core: str = "auto",
    window: int | str | None = "auto",
) -> Result:
    """One list-scheduling run of ``method`` within ``settings``' limit, its candidates
    ranked column by column by what ``ranking()`` returns (built only once the failure
    check has passed), the window (at scale) by ``urgency``; why one function: EDF and the
    priority rules differ only there. ``core`` and ``window``: as for
    :class:`TemporalListScheduler`."""
    t0 = settings.started
    refused = failure_refusal(problem, method, t0)
    if refused is not None:
        return refused
    deadline = settings.deadline()
    rank = ranking()
    try:
        sched = TemporalListScheduler(problem, deadline=deadline, core=core, window=window, urgency=urgency)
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


def duration_pairs(
    problem: TemporalProblem, allocation: Mapping[str, str] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every (task, robot) pair as flat arrays, task by task in instance order, each task's
    robots in the order of its durations (only its robot in ``allocation``, if it has one):
    (pairs per task, robot index, duration). Built by iterators, not a Python loop per
    pair: 2 million pairs at 10,000 tasks x 200 robots."""
    pos = {r: i for i, r in enumerate(problem.robots)}
    alloc = allocation or {}
    robots_of = [(alloc[t.id],) if t.id in alloc else t.durations for t in problem.tasks]
    names = list(chain.from_iterable(robots_of))
    robot = np.fromiter(map(pos.__getitem__, names), dtype=np.int64, count=len(names))
    dur = np.fromiter(
        chain.from_iterable(
            (t.durations[alloc[t.id]],) if t.id in alloc else t.durations.values() for t in problem.tasks
        ),
        dtype=float, count=len(names),
    )
    sizes = np.fromiter(map(len, robots_of), dtype=np.int64, count=len(robots_of))
    return sizes, robot, dur


def robot_mean_durations(problem: TemporalProblem) -> dict[str, float]:
    """Mean duration of the tasks each robot can do (EDF's robot order); integral sums, so
    the same means as a sum per robot."""
    _, robot, dur = duration_pairs(problem)
    total = np.bincount(robot, weights=dur, minlength=len(problem.robots))
    count = np.bincount(robot, minlength=len(problem.robots))
    return {r: float(total[i] / count[i]) if count[i] else math.inf for i, r in enumerate(problem.robots)}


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
