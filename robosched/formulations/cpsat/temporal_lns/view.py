"""What the neighbourhood search reads of an instance and of its incumbent schedule.

Why two records: the instance's structure (who waits for whom, who may not overlap whom,
which STN edges touch a task) is the same for every neighbourhood and is indexed once,
in :class:`ProblemIndex`; the incumbent changes after every accepted sub-solution, and
:class:`ScheduleView` holds what a neighbourhood is cut from (each robot's sequence, the
tasks by start, the critical chain). Both are sparse: proximity conflicts come from the
locations' cells, never from an all-pairs matrix, so the index stays linear in the tasks
at warehouse sizes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

from robosched.heuristics.temporal_local_search import _near_cells
from robosched.problems.schedule import Assignment, Schedule
from robosched.problems.temporal import TemporalProblem


@dataclass
class ProblemIndex:
    """The instance's constraints by task: waits both ways, proximity neighbours, STN edges."""

    problem: TemporalProblem
    preds: dict[str, list[tuple[str, int]]] = field(default_factory=dict)  # task -> (predecessor, wait)
    succs: dict[str, list[tuple[str, int]]] = field(default_factory=dict)  # task -> (successor, wait)
    near: dict[str, list[str]] = field(default_factory=dict)  # task -> tasks it may not overlap
    edges: dict[str, list[int]] = field(default_factory=dict)  # task -> indices of the STN edges on it
    zero: frozenset[str] = frozenset()  # tasks that may take no time (they stay fixed: see submodel)

    @classmethod
    def of(cls, problem: TemporalProblem) -> ProblemIndex:
        """Index ``problem`` (linear in tasks, waits, edges and proximity pairs)."""
        ids = problem.task_ids
        idx = cls(problem, {t: [] for t in ids}, {t: [] for t in ids}, {t: [] for t in ids}, {t: [] for t in ids})
        for w in problem.waits:
            idx.preds[w.second].append((w.first, int(w.wait)))
            idx.succs[w.first].append((w.second, int(w.wait)))
        for k, e in enumerate(problem.stn_edges):
            for task in {e.source.task, e.target.task} - {None}:
                idx.edges[task].append(k)  # type: ignore[index]
        idx.zero = frozenset(t.id for t in problem.tasks if t.min_duration == 0)
        if problem.proximity is not None:
            cells: dict[tuple[float, ...], list[str]] = {}
            for t in problem.tasks:
                if t.location is not None:
                    cells.setdefault(tuple(t.location), []).append(t.id)
            points = list(cells)
            for c, near in zip(points, _near_cells(problem, points), strict=True):
                others = [u for k in near for u in cells[points[k]]]
                for t in cells[c]:
                    idx.near[t] = [u for u in others if u != t]
        return idx


@dataclass
class ScheduleView:
    """One complete schedule, indexed for cutting neighbourhoods from it."""

    index: ProblemIndex
    schedule: Schedule
    rows: dict[str, Assignment] = field(default_factory=dict)
    by_robot: dict[str, list[str]] = field(default_factory=dict)  # robot -> its tasks by start
    by_start: list[str] = field(default_factory=list)  # every task by (start, end, id)
    makespan: int = 0
    total: int = 0  # the sum of the ends: the tie-break that makes room (see engine)

    @classmethod
    def of(cls, index: ProblemIndex, schedule: Schedule) -> ScheduleView:
        """Index ``schedule`` (complete: every task once, on one robot)."""
        rows = schedule.by_task()
        by_start = sorted(rows, key=lambda t: (rows[t].start, rows[t].end, t))
        by_robot: dict[str, list[str]] = {r: [] for r in index.problem.robots}
        for t in by_start:
            by_robot[rows[t].robots[0]].append(t)
        ends = [a.end for a in rows.values()]
        return cls(index, schedule, rows, by_robot, by_start, max(ends, default=0), sum(ends))

    @property
    def problem(self) -> TemporalProblem:
        return self.index.problem

    @property
    def key(self) -> tuple[int, int]:
        """What the search lowers: the makespan, then the sum of the ends."""
        return (self.makespan, self.total)

    def robot_of(self, task: str) -> str:
        return self.rows[task].robots[0]

    @cached_property
    def on_robot(self) -> dict[str, int]:
        """Each task's place in its robot's sequence."""
        return {t: k for seq in self.by_robot.values() for k, t in enumerate(seq)}

    @cached_property
    def position(self) -> dict[str, int]:
        """Each task's place in :attr:`by_start`."""
        return {t: k for k, t in enumerate(self.by_start)}

    def binder(self, task: str) -> str | None:
        """A task whose end (plus a wait) is exactly ``task``'s start: what holds it where it
        is (its robot's previous task first, then a wait, then a proximity neighbour);
        ``None`` when only its release (or nothing) does."""
        a = self.rows[task]
        seq = self.by_robot[a.robots[0]]
        k = self.on_robot[task]
        if k > 0 and self.rows[seq[k - 1]].end == a.start:
            return seq[k - 1]
        for p, w in self.index.preds[task]:
            if self.rows[p].end + w == a.start:
                return p
        for u in self.index.near[task]:
            if self.rows[u].end == a.start and self.rows[u].start < a.start:
                return u
        return None

    def successors(self, task: str) -> list[tuple[str, int]]:
        """(task, least gap) of every task that must follow ``task`` as the incumbent orders
        them: its robot's next task, its wait-successors, the proximity neighbours that
        start after it ends."""
        a = self.rows[task]
        seq = self.by_robot[a.robots[0]]
        k = self.on_robot[task]
        out = [(seq[k + 1], 0)] if k + 1 < len(seq) else []
        out += self.index.succs[task]
        out += [(u, 0) for u in self.index.near[task] if self.rows[u].start >= a.end and u != task]
        return out

    @cached_property
    def tails(self) -> dict[str, int]:
        """Each task's tail: the longest chain of durations and waits from its start to the
        end through the tasks that must follow it (:meth:`successors`), so that
        ``start + tail`` is the makespan the incumbent's order and robots imply past it."""
        tails: dict[str, int] = {}
        for t in reversed(self.by_start):
            a = self.rows[t]
            tails[t] = (a.end - a.start) + max((gap + tails.get(u, 0) for u, gap in self.successors(t)), default=0)
        return tails

    @cached_property
    def critical(self) -> list[str]:
        """The critical chain: from a task that ends last, back through what binds each start."""
        if not self.by_start:
            return []
        t: str | None = max(self.rows, key=lambda x: (self.rows[x].end, x))
        chain: list[str] = []
        seen: set[str] = set()
        while t is not None and t not in seen:
            chain.append(t)
            seen.add(t)
            t = self.binder(t)
        return chain


__all__ = ["ProblemIndex", "ScheduleView"]
