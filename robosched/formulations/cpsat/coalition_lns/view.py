"""The instance and the incumbent as the coalition neighbourhood search reads them.

Why a view of its own: every round asks the same questions of a schedule of a thousand
tasks (which tasks a robot holds around a time, what ends last, which robots have room in
a span), and answering them from sorted per-robot timelines costs a bisection, not a scan.
The incumbent is plain data (team and start per task); its key is the problem's own
objective as an integer (``ms * makespan + rc * resource_cost``, see
:func:`robosched.analysis.coalition.objective_scale`), then the sum of ends.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

from robosched.analysis.coalition import ObjectiveScale, failure_times, objective_scale
from robosched.heuristics.coalition_list import critical_tail
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Assignment, Schedule

Team = tuple[str, ...]


@dataclass(frozen=True)
class CoalitionIndex:
    """What never changes during a search: durations, releases, precedence both ways,
    failure times, payloads, the objective's integer scale and each task's longest tail."""

    problem: CoalitionProblem
    dur: dict[str, int]
    release: dict[str, int]
    preds: dict[str, tuple[str, ...]]
    succs: dict[str, tuple[str, ...]]
    fail: dict[str, int]
    payload: dict[str, int]
    scale: ObjectiveScale
    tail: dict[str, int]
    robots: tuple[str, ...]
    longest: int

    @classmethod
    def of(cls, problem: CoalitionProblem) -> CoalitionIndex:
        preds: dict[str, list[str]] = {t.id: [] for t in problem.tasks}
        succs: dict[str, list[str]] = {t.id: [] for t in problem.tasks}
        for a, b in problem.precedence:
            preds[b].append(a)
            succs[a].append(b)
        return cls(
            problem, {t.id: t.duration for t in problem.tasks}, {t.id: t.release for t in problem.tasks},
            {t: tuple(v) for t, v in preds.items()}, {t: tuple(v) for t, v in succs.items()}, failure_times(problem),
            {r.id: r.payload for r in problem.robots}, objective_scale(problem), critical_tail(problem),
            tuple(r.id for r in problem.robots), max((t.duration for t in problem.tasks), default=0),
        )

    def excess(self, task: str, team: Team) -> int:
        return sum(self.payload[r] for r in team) - self.problem.task(task).payload

    def lasts(self, robot: str, until: int) -> bool:
        """Whether ``robot`` works until ``until`` (no failure before)."""
        f = self.fail.get(robot)
        return f is None or until <= f


@dataclass
class Incumbent:
    """A complete schedule as teams and starts, with its per-robot timelines.

    ``timeline[r]`` holds ``(start, end, task)`` of robot ``r``'s tasks sorted by start."""

    index: CoalitionIndex
    teams: dict[str, Team]
    starts: dict[str, int]
    timeline: dict[str, list[tuple[int, int, str]]] = field(default_factory=dict)
    starts_sorted: list[tuple[int, str]] = field(default_factory=list)
    makespan: int = 0
    resource_cost: int = 0
    #: the objective as an integer, ``scale.ms * makespan + scale.rc * resource_cost``
    main: int = 0
    #: (objective as an integer, sum of ends): lower is better
    key: tuple[int, int] = (0, 0)

    @classmethod
    def of(cls, index: CoalitionIndex, teams: dict[str, Team], starts: dict[str, int]) -> Incumbent:
        inc = cls(index, dict(teams), dict(starts))
        inc._refresh()
        return inc

    @classmethod
    def from_schedule(cls, index: CoalitionIndex, schedule: Schedule) -> Incumbent:
        return cls.of(index, {a.task: tuple(dict.fromkeys(a.robots)) for a in schedule.assignments},
                      {a.task: a.start for a in schedule.assignments})

    def _refresh(self) -> None:
        dur = self.index.dur
        self.timeline = {r: [] for r in self.index.robots}
        for t, team in self.teams.items():
            s = self.starts[t]
            for r in team:
                self.timeline[r].append((s, s + dur[t], t))
        for items in self.timeline.values():
            items.sort()
        self.starts_sorted = sorted((s, t) for t, s in self.starts.items())
        ends = [s + dur[t] for t, s in self.starts.items()]
        self.makespan = max(ends, default=0)
        self.resource_cost = sum(self.index.excess(t, team) for t, team in self.teams.items())
        sc = self.index.scale
        self.main = sc.ms * self.makespan + sc.rc * self.resource_cost
        self.key = (self.main, sum(ends))

    # ------------------------------------------------------------------ values
    def end(self, task: str) -> int:
        return self.starts[task] + self.index.dur[task]

    @property
    def objective(self) -> float:
        return self.main / self.index.scale.divisor

    def schedule(self, **metadata: object) -> Schedule:
        dur = self.index.dur
        rows = [Assignment(t, self.teams[t], s, s + dur[t]) for s, t in self.starts_sorted]
        return Schedule(assignments=tuple(rows), metadata=dict(metadata))

    # ------------------------------------------------------------------ queries
    def near(self, robot: str, lo: int, hi: int) -> list[tuple[int, int, str]]:
        """``robot``'s tasks whose interval meets ``[lo, hi)`` (or that take no time inside it)."""
        items = self.timeline[robot]
        # a task starting at or after hi cannot meet [lo, hi); those before are checked by end
        stop = bisect.bisect_left(items, (hi, -math.inf, ""))
        out = []
        longest = self._longest
        for j in range(stop - 1, -1, -1):
            s, e, _ = items[j]
            if s < lo and s + longest <= lo:
                break  # every earlier task ends by lo
            if e > lo or (s == e and s >= lo):
                out.append(items[j])
        out.reverse()
        return out

    @property
    def _longest(self) -> int:
        return self.index.longest

    def busy_in(self, robot: str, lo: int, hi: int, without: frozenset[str] = frozenset()) -> int:
        """Time ``robot`` spends on tasks outside ``without`` inside ``[lo, hi)``."""
        return sum(max(0, min(e, hi) - max(s, lo)) for s, e, t in self.near(robot, lo, hi) if t not in without)

    def roomy(self, lo: int, hi: int, without: frozenset[str], min_room: int = 1) -> list[str]:
        """The robots with at least ``min_room`` time free in ``[lo, hi)`` once ``without`` is taken out,
        lasting until at least ``lo + min_room``."""
        span = hi - lo
        return [r for r in self.index.robots
                if self.index.lasts(r, lo + min_room) and span - self.busy_in(r, lo, hi, without) >= min_room]

    def span_of(self, tasks: frozenset[str]) -> tuple[int, int]:
        return min(self.starts[t] for t in tasks), max(self.end(t) for t in tasks)


__all__ = ["CoalitionIndex", "Incumbent", "Team"]
