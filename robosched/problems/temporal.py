"""The temporal problem kind (RoboGNN / ScheduleNet).

Robots execute tasks one at a time; a task's duration may depend on the robot. Tasks may
have release times and deadlines (finish <= deadline), wait constraints (``second`` starts
at least ``wait`` after ``first`` finishes) and general simple-temporal-network edges
``X_target - X_source <= bound`` over task start/finish events and the time origin.
Tasks with locations closer than the proximity threshold may not overlap in time (even on
different robots). A robot failure ``(robot, time)`` (optional top-level ``failures``, as in
the coalition kind) stops the robot at ``time`` for good: every task on it must end by
then. Objective: makespan. All times are integers; a duration of 0 is an instantaneous task
(it still needs its robot free at that instant, and obeys its release, deadline, waits and STN edges).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from robosched.errors import InputError, require
from robosched.problems.coalition import RobotFailure
from robosched.problems.common import check_failures, check_fields, check_id, check_known, check_unique, find_cycle
from robosched.problems.limits import MAX_TIME, check_count, check_horizon, check_int
from robosched.problems.proximity import near_pairs

KIND = "temporal"
ORIGIN = "origin"
# The fields an instance file may hold (anything else is refused as a likely misspelling).
TOP_FIELDS = ("kind", "format_version", "name", "robots", "tasks", "waits", "stn_edges", "proximity", "failures")
TASK_FIELDS = ("id", "durations", "deadline", "release", "location")
Point = Literal["start", "finish"]


@dataclass(frozen=True, slots=True)
class Event:
    """A time point of the STN: a task's start or finish, or the origin (time 0)."""

    task: str | None  # None is the origin
    point: Point = "start"

    @staticmethod
    def parse(text: str, field_name: str = "event") -> Event:
        """Parse ``"origin"``, ``"T:start"`` or ``"T:finish"``."""
        if text == ORIGIN:
            return Event(None, "start")
        task, sep, point = str(text).rpartition(":")
        require(
            sep == ":" and task != "" and point in ("start", "finish"),
            field_name,
            f"expected 'origin', 'TASK:start' or 'TASK:finish', got {text!r}",
        )
        return Event(task, point)  # type: ignore[arg-type]

    def __str__(self) -> str:
        return ORIGIN if self.task is None else f"{self.task}:{self.point}"


@dataclass(frozen=True, slots=True)
class TemporalTask:
    """A task: its duration on each robot able to do it, optional release and deadline."""

    id: str
    durations: Mapping[str, int]
    deadline: int | None = None
    release: int | None = None
    location: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "durations", MappingProxyType(dict(self.durations)))
        if self.location is not None:
            object.__setattr__(self, "location", tuple(float(c) for c in self.location))

    @property
    def min_duration(self) -> int:
        return min(self.durations.values())

    @property
    def mean_duration(self) -> float:
        return sum(self.durations.values()) / len(self.durations)


@dataclass(frozen=True, slots=True)
class Wait:
    """``second`` starts at least ``wait`` time units after ``first`` finishes."""

    first: str
    second: str
    wait: int = 0


@dataclass(frozen=True, slots=True)
class STNEdge:
    """General STN constraint ``X_target - X_source <= bound``."""

    source: Event
    target: Event
    bound: int


@dataclass(frozen=True, slots=True)
class Proximity:
    """Two located tasks within ``threshold`` (by ``metric``) may not overlap in time."""

    threshold: float = 1.0
    metric: Literal["manhattan", "euclidean", "chebyshev"] = "manhattan"

    def distance(self, a: tuple[float, ...], b: tuple[float, ...]) -> float:
        d = [abs(x - y) for x, y in zip(a, b, strict=True)]
        if self.metric == "manhattan":
            return sum(d)
        if self.metric == "chebyshev":
            return max(d)
        return math.sqrt(sum(x * x for x in d))


@dataclass(frozen=True)
class TemporalProblem:
    """A temporal multi-robot scheduling instance; validated on construction."""

    robots: tuple[str, ...]
    tasks: tuple[TemporalTask, ...]
    waits: tuple[Wait, ...] = ()
    stn_edges: tuple[STNEdge, ...] = ()
    proximity: Proximity | None = field(default_factory=Proximity)
    name: str = "temporal"
    # last, so that positional construction (robots, tasks, waits, stn_edges, proximity,
    # name) keeps working; the same RobotFailure as the coalition kind, so that execution
    # code records a failure the same way for both kinds
    failures: tuple[RobotFailure, ...] = ()

    kind = KIND

    def __post_init__(self) -> None:
        for attr in ("robots", "tasks", "waits", "stn_edges", "failures"):
            object.__setattr__(self, attr, tuple(getattr(self, attr)))
        self._validate()

    # ------------------------------------------------------------------ validation
    def _validate(self) -> None:
        require(len(self.robots) > 0, "robots", "an instance needs at least one robot")
        require(len(self.tasks) > 0, "tasks", "an instance needs at least one task")
        for name in ("robots", "tasks", "waits", "stn_edges"):
            check_count(getattr(self, name), name)
        for i, r in enumerate(self.robots):
            check_id(r, f"robots[{i}]")
        check_unique(self.robots, "robots")
        robots = set(self.robots)
        for i, t in enumerate(self.tasks):
            where = f"tasks[{i}]"
            check_id(t.id, f"{where}.id")
            require(len(t.durations) > 0, f"{where}.durations", f"no robot can do task {t.id!r}")
            durations = t.durations.values()
            # each entry checked (and its field named) only where the task's whole row, checked at
            # C speed, may fail: at 10,000 tasks x 200 robots the per-entry loop was most of a load
            if not (robots.issuperset(t.durations) and set(map(type, durations)) == {int}
                    and min(durations) >= 0 and max(durations) <= MAX_TIME):
                for r, d in t.durations.items():
                    check_known(r, robots, f"{where}.durations", "robot")
                    check_int(d, f"{where}.durations.{r}")
            if t.release is not None:
                check_int(t.release, f"{where}.release")
            if t.deadline is not None:
                check_int(t.deadline, f"{where}.deadline")
                earliest = (t.release or 0) + t.min_duration
                if t.deadline < earliest:
                    raise InputError(
                        f"{where}.deadline",
                        f"deadline {t.deadline} of task {t.id!r} is before its shortest possible finish {earliest}",
                    )
        check_unique((t.id for t in self.tasks), "tasks")
        dims = {len(t.location) for t in self.tasks if t.location is not None}
        if len(dims) > 1:  # distances between a 2-D and a 3-D point mean nothing
            i, t = next((i, t) for i, t in enumerate(self.tasks) if t.location is not None and len(t.location) != min(dims))
            raise InputError(
                f"tasks[{i}].location",
                f"task {t.id!r} is located in {len(t.location)} dimensions, others in {min(dims)}: "  # type: ignore[arg-type]
                "every location must have the same number of coordinates",
            )
        for i, t in enumerate(self.tasks):
            if t.location is not None and not all(math.isfinite(c) for c in t.location):
                raise InputError(f"tasks[{i}].location", f"coordinates must be finite numbers, got {list(t.location)}")
        ids = {t.id for t in self.tasks}
        for i, w in enumerate(self.waits):
            check_known(w.first, ids, f"waits[{i}].first", "task")
            check_known(w.second, ids, f"waits[{i}].second", "task")
            require(w.first != w.second, f"waits[{i}]", "a task cannot wait for itself")
            check_int(w.wait, f"waits[{i}].wait")
        cycle = find_cycle(ids, ((w.first, w.second) for w in self.waits))
        if cycle:
            raise InputError("waits", "precedence cycle " + " -> ".join(cycle))
        for i, e in enumerate(self.stn_edges):
            for end in ("source", "target"):
                ev = getattr(e, end)
                if ev.task is not None:
                    check_known(ev.task, ids, f"stn_edges[{i}].{end}", "task")
            check_int(e.bound, f"stn_edges[{i}].bound", minimum=None)
        if self.proximity is not None:
            require(
                self.proximity.metric in ("manhattan", "euclidean", "chebyshev"),
                "proximity.metric",
                f"unknown metric {self.proximity.metric!r}",
            )
            threshold = self.proximity.threshold
            require(
                isinstance(threshold, (int, float)) and not isinstance(threshold, bool) and threshold >= 0,
                "proximity.threshold",
                f"must be a number >= 0, got {threshold!r}",
            )
        check_failures(self.failures, robots)
        check_horizon(self.horizon())

    # ------------------------------------------------------------------ helpers
    @property
    def task_ids(self) -> tuple[str, ...]:
        return tuple(t.id for t in self.tasks)

    def task(self, task_id: str) -> TemporalTask:
        return self._index[task_id]

    @cached_property
    def _index(self) -> dict[str, TemporalTask]:
        return {t.id: t for t in self.tasks}

    def failure_time(self, robot_id: str) -> int | None:
        """When ``robot_id`` stops for good (every task on it must end by then); ``None``: never."""
        return self._failure_index.get(robot_id)

    @cached_property
    def _failure_index(self) -> dict[str, int]:
        return {f.robot: f.time for f in self.failures}

    def can_finish_by_failure(self, task_id: str, robot_id: str) -> bool:
        """Whether ``robot_id`` could end ``task_id`` before it fails, from the task's release
        alone (a necessary condition, which every method uses to drop impossible pairs)."""
        t = self.task(task_id)
        fail = self.failure_time(robot_id)
        return fail is None or (t.release or 0) + t.durations[robot_id] <= fail

    def conflicting_pairs(self) -> list[tuple[str, str]]:
        """Pairs of located tasks that the proximity rule forbids to overlap."""
        if self.proximity is None:
            return []
        located = [t for t in self.tasks if t.location is not None]
        if len(located) < 2:
            return []
        # grid buckets, not all pairs (n^2 memory: gigabytes at 10,000 tasks); the same pairs
        # in the same order, by the float operations of Proximity.distance
        xy = np.array([t.location for t in located], dtype=np.float64)
        a, b = near_pairs(xy, self.proximity.metric, self.proximity.threshold)
        return [(located[i].id, located[j].id) for i, j in zip(a.tolist(), b.tolist(), strict=True)]

    def horizon(self) -> int:
        """A makespan that some optimal schedule does not exceed, if any schedule exists.

        Fix the robots and the order of every disjunctive pair of a feasible schedule; its
        earliest-time solution is feasible too, and along a simple path only durations,
        waits, one release and *negative* STN bounds push an event later, so their sum
        bounds it (the proof of ``analysis.temporal.safe_horizon``). It is also
        at least the latest deadline, so a horizon never cuts a deadline window.
        """
        total = sum(max(t.durations.values()) for t in self.tasks)
        total += sum(max(w.wait, 0) for w in self.waits)
        total += max((t.release or 0) for t in self.tasks)
        total += sum(-e.bound for e in self.stn_edges if e.bound < 0)
        return max(int(total), 1, max((t.deadline or 0) for t in self.tasks))

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        tasks = []
        for t in self.tasks:
            d: dict[str, Any] = {"id": t.id, "durations": dict(t.durations)}
            if t.release is not None:
                d["release"] = t.release
            if t.deadline is not None:
                d["deadline"] = t.deadline
            if t.location is not None:
                d["location"] = list(t.location)
            tasks.append(d)
        out: dict[str, Any] = {
            "kind": KIND,
            "name": self.name,
            "robots": list(self.robots),
            "tasks": tasks,
            "waits": [{"first": w.first, "second": w.second, "wait": w.wait} for w in self.waits],
            "stn_edges": [{"source": str(e.source), "target": str(e.target), "bound": e.bound} for e in self.stn_edges],
            "proximity": None
            if self.proximity is None
            else {"threshold": self.proximity.threshold, "metric": self.proximity.metric},
        }
        if self.failures:  # written only when there are some: files without failures stay as they were
            out["failures"] = [{"robot": f.robot, "time": f.time} for f in self.failures]
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TemporalProblem:
        from robosched.problems.parse import get, get_list, get_opt, get_opt_list

        check_fields(data, TOP_FIELDS)
        robots_raw = get_list(data, "robots")
        robots = tuple(check_id(r, f"robots[{i}]") for i, r in enumerate(robots_raw))
        tasks = []
        for i, t in enumerate(get_list(data, "tasks")):
            where = f"tasks[{i}]"
            check_fields(t, TASK_FIELDS, where)
            durations = get(t, "durations", where)
            if isinstance(durations, (int, float)) and not isinstance(durations, bool):
                durations = dict.fromkeys(robots, durations)  # homogeneous robots
            require(isinstance(durations, dict), f"{where}.durations", "must be an object or a number")
            loc = get_opt(t, "location", where)
            if loc is not None:
                require(
                    isinstance(loc, list) and len(loc) in (2, 3) and all(isinstance(c, (int, float)) for c in loc),
                    f"{where}.location",
                    "must be a list of 2 or 3 numbers",
                )
            tasks.append(
                TemporalTask(
                    id=check_id(get(t, "id", where), f"{where}.id"),
                    durations=durations,
                    deadline=get_opt(t, "deadline", where),
                    release=get_opt(t, "release", where),
                    location=tuple(loc) if loc is not None else None,
                )
            )
        waits = []
        for i, w in enumerate(get_opt_list(data, "waits")):
            where = f"waits[{i}]"
            check_fields(w, ("first", "second", "wait"), where)
            waits.append(Wait(get(w, "first", where), get(w, "second", where), get_opt(w, "wait", where) or 0))
        edges = []
        for i, e in enumerate(get_opt_list(data, "stn_edges")):
            where = f"stn_edges[{i}]"
            check_fields(e, ("source", "target", "bound"), where)
            edges.append(
                STNEdge(
                    Event.parse(get(e, "source", where), f"{where}.source"),
                    Event.parse(get(e, "target", where), f"{where}.target"),
                    get(e, "bound", where),
                )
            )
        prox_raw = data.get("proximity", {})
        prox = None
        if prox_raw is not None:
            require(isinstance(prox_raw, dict), "proximity", "must be an object or null")
            check_fields(prox_raw, ("threshold", "metric"), "proximity")
            prox = Proximity(threshold=prox_raw.get("threshold", 1.0), metric=prox_raw.get("metric", "manhattan"))
        failures = []
        for i, f in enumerate(get_opt_list(data, "failures")):
            where = f"failures[{i}]"
            check_fields(f, ("robot", "time"), where)
            failures.append(RobotFailure(get(f, "robot", where), get(f, "time", where)))
        return cls(
            robots=robots,
            tasks=tuple(tasks),
            waits=tuple(waits),
            stn_edges=tuple(edges),
            proximity=prox,
            name=str(data.get("name", "temporal")),
            failures=tuple(failures),
        )
