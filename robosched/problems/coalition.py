"""The coalition problem kind (DBGM: heterogeneous robots, subteams, failures).

Robots have capabilities (names out of ``capabilities``) and a payload capacity. A task
needs a set of capabilities and a payload; it is done by a *team* of 1..``max_team_size``
robots whose combined capabilities cover the need and whose summed payload is enough.
Every member is busy for the task's whole duration. Precedence pairs ``(before, after)``
form a DAG. A failure ``(robot, time)`` makes the robot unavailable from ``time`` on: every
task it does must finish by then.

Objectives (``objective`` field):

* ``makespan``;
* ``resource_cost``: total excess payload, sum over tasks of (team payload - required);
* ``weighted`` (default): ``makespan + resource_weight * resource_cost``. The paper's
  Eq. (7) divides the excess by the total payload used, a ratio no exact model can prove
  optimal cheaply; we optimise the linear form and *report* the paper's normalised ratio
  (see :mod:`robosched.validate.coalition`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from itertools import combinations
from typing import Any, Literal

from robosched.errors import InputError, require
from robosched.problems.common import check_fields, check_id, check_int, check_known, check_unique, find_cycle

KIND = "coalition"
# The fields an instance file may hold (anything else is refused as a likely misspelling).
TOP_FIELDS = (
    "kind", "format_version", "name", "capabilities", "robots", "tasks", "precedence", "max_team_size", "failures",
    "objective", "resource_weight",
)
Objective = Literal["makespan", "resource_cost", "weighted"]


@dataclass(frozen=True, slots=True)
class CoalitionRobot:
    id: str
    capabilities: frozenset[str]
    payload: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "capabilities", frozenset(self.capabilities))


@dataclass(frozen=True, slots=True)
class CoalitionTask:
    id: str
    duration: int
    capabilities: frozenset[str]
    payload: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "capabilities", frozenset(self.capabilities))


@dataclass(frozen=True, slots=True)
class RobotFailure:
    """``robot`` is unavailable from ``time`` on."""

    robot: str
    time: int


@dataclass(frozen=True)
class CoalitionProblem:
    """A heterogeneous coalition-scheduling instance; validated on construction."""

    capabilities: tuple[str, ...]
    robots: tuple[CoalitionRobot, ...]
    tasks: tuple[CoalitionTask, ...]
    precedence: tuple[tuple[str, str], ...] = ()
    max_team_size: int = 2
    failures: tuple[RobotFailure, ...] = ()
    objective: Objective = "weighted"
    resource_weight: float = 0.1
    name: str = "coalition"

    kind = KIND

    def __post_init__(self) -> None:
        for attr in ("capabilities", "robots", "tasks", "failures"):
            object.__setattr__(self, attr, tuple(getattr(self, attr)))
        object.__setattr__(self, "precedence", tuple(tuple(p) for p in self.precedence))
        self._validate()

    def _validate(self) -> None:
        require(len(self.robots) > 0, "robots", "an instance needs at least one robot")
        require(len(self.tasks) > 0, "tasks", "an instance needs at least one task")
        for i, c in enumerate(self.capabilities):
            check_id(c, f"capabilities[{i}]")
        check_unique(self.capabilities, "capabilities")
        caps = set(self.capabilities)
        for i, r in enumerate(self.robots):
            check_id(r.id, f"robots[{i}].id")
            for c in r.capabilities:
                check_known(c, caps, f"robots[{i}].capabilities", "capability")
            check_int(r.payload, f"robots[{i}].payload")
        check_unique((r.id for r in self.robots), "robots")
        for i, t in enumerate(self.tasks):
            check_id(t.id, f"tasks[{i}].id")
            check_int(t.duration, f"tasks[{i}].duration")
            check_int(t.payload, f"tasks[{i}].payload")
            for c in t.capabilities:
                check_known(c, caps, f"tasks[{i}].capabilities", "capability")
        check_unique((t.id for t in self.tasks), "tasks")
        check_int(self.max_team_size, "max_team_size", minimum=1)
        ids = {t.id for t in self.tasks}
        for i, (a, b) in enumerate(self.precedence):
            check_known(a, ids, f"precedence[{i}][0]", "task")
            check_known(b, ids, f"precedence[{i}][1]", "task")
            require(a != b, f"precedence[{i}]", "a task cannot precede itself")
        cycle = find_cycle(ids, self.precedence)
        if cycle:
            raise InputError("precedence", "precedence cycle " + " -> ".join(cycle))
        robot_ids = {r.id for r in self.robots}
        for i, f in enumerate(self.failures):
            check_known(f.robot, robot_ids, f"failures[{i}].robot", "robot")
            check_int(f.time, f"failures[{i}].time")
        require(
            self.objective in ("makespan", "resource_cost", "weighted"),
            "objective",
            f"unknown objective {self.objective!r} (makespan, resource_cost or weighted)",
        )
        require(
            isinstance(self.resource_weight, (int, float)) and self.resource_weight >= 0,
            "resource_weight",
            "must be a number >= 0",
        )
        for i, t in enumerate(self.tasks):
            if not self.feasible_teams(t.id):
                raise InputError(
                    f"tasks[{i}]",
                    f"no robot or subteam of at most {self.max_team_size} robots has "
                    f"capabilities {sorted(t.capabilities)} and payload {t.payload} for task {t.id!r}",
                )

    # ------------------------------------------------------------------ helpers
    @cached_property
    def _robot_index(self) -> dict[str, CoalitionRobot]:
        return {r.id: r for r in self.robots}

    @cached_property
    def _task_index(self) -> dict[str, CoalitionTask]:
        return {t.id: t for t in self.tasks}

    def robot(self, robot_id: str) -> CoalitionRobot:
        return self._robot_index[robot_id]

    def task(self, task_id: str) -> CoalitionTask:
        return self._task_index[task_id]

    def team_covers(self, team: tuple[str, ...], task_id: str) -> bool:
        """Whether ``team`` has the capabilities and payload that ``task_id`` needs."""
        t = self.task(task_id)
        members = [self.robot(r) for r in team]
        caps = frozenset().union(*(m.capabilities for m in members))
        return t.capabilities <= caps and sum(m.payload for m in members) >= t.payload

    @cached_property
    def _teams(self) -> dict[str, tuple[tuple[str, ...], ...]]:
        ids = [r.id for r in self.robots]
        out: dict[str, list[tuple[str, ...]]] = {t.id: [] for t in self.tasks}
        for k in range(1, min(self.max_team_size, len(ids)) + 1):
            for team in combinations(ids, k):
                for t in self.tasks:
                    if self.team_covers(team, t.id) and not any(
                        self.team_covers(tuple(m for m in team if m != x), t.id) for x in team if k > 1
                    ):
                        out[t.id].append(team)
        return {k: tuple(v) for k, v in out.items()}

    def feasible_teams(self, task_id: str) -> tuple[tuple[str, ...], ...]:
        """Minimal teams (no member can be dropped) of at most ``max_team_size`` that cover
        the task. Non-minimal teams only add cost and busy robots, so models use these."""
        return self._teams[task_id]

    def team_excess(self, team: tuple[str, ...], task_id: str) -> int:
        return sum(self.robot(r).payload for r in team) - self.task(task_id).payload

    def failure_time(self, robot_id: str) -> int | None:
        times = [f.time for f in self.failures if f.robot == robot_id]
        return min(times) if times else None

    def horizon(self) -> int:
        return sum(t.duration for t in self.tasks)

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": KIND,
            "name": self.name,
            "capabilities": list(self.capabilities),
            "robots": [{"id": r.id, "capabilities": sorted(r.capabilities), "payload": r.payload} for r in self.robots],
            "tasks": [
                {"id": t.id, "duration": t.duration, "capabilities": sorted(t.capabilities), "payload": t.payload}
                for t in self.tasks
            ],
            "precedence": [list(p) for p in self.precedence],
            "max_team_size": self.max_team_size,
            "failures": [{"robot": f.robot, "time": f.time} for f in self.failures],
            "objective": self.objective,
            "resource_weight": self.resource_weight,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CoalitionProblem:
        from robosched.problems.parse import get, get_list, get_opt, get_opt_list

        def names(value: Any, field: str) -> list[str]:
            require(
                isinstance(value, list) and all(isinstance(v, str) for v in value),
                field,
                "must be a list of capability names",
            )
            return value

        check_fields(data, TOP_FIELDS)
        for field_name, fields in (
            ("robots", ("id", "capabilities", "payload")),
            ("tasks", ("id", "duration", "capabilities", "payload")),
            ("failures", ("robot", "time")),
        ):
            raw = get_opt(data, field_name)
            for i, item in enumerate(raw if isinstance(raw, list) else []):
                check_fields(item, fields, f"{field_name}[{i}]")
        robots = [
            CoalitionRobot(
                get(r, "id", f"robots[{i}]"),
                names(get(r, "capabilities", f"robots[{i}]"), f"robots[{i}].capabilities"),
                get(r, "payload", f"robots[{i}]"),
            )
            for i, r in enumerate(get_list(data, "robots"))
        ]
        tasks = [
            CoalitionTask(
                get(t, "id", f"tasks[{i}]"),
                get(t, "duration", f"tasks[{i}]"),
                names(get_opt(t, "capabilities", f"tasks[{i}]", []), f"tasks[{i}].capabilities"),
                get_opt(t, "payload", f"tasks[{i}]", 0),
            )
            for i, t in enumerate(get_list(data, "tasks"))
        ]
        precedence = []
        for i, p in enumerate(get_opt_list(data, "precedence")):
            require(isinstance(p, list) and len(p) == 2, f"precedence[{i}]", "must be a pair [before, after]")
            precedence.append((p[0], p[1]))
        failures = [
            RobotFailure(get(f, "robot", f"failures[{i}]"), get(f, "time", f"failures[{i}]"))
            for i, f in enumerate(get_opt_list(data, "failures"))
        ]
        return cls(
            capabilities=tuple(get_list(data, "capabilities")),
            robots=tuple(robots),
            tasks=tuple(tasks),
            precedence=tuple(precedence),
            max_team_size=get_opt(data, "max_team_size", "", 2),
            failures=tuple(failures),
            objective=get_opt(data, "objective", "", "weighted"),
            resource_weight=get_opt(data, "resource_weight", "", 0.1),
            name=str(data.get("name", "coalition")),
        )
