"""Schedules: what every method returns and every validator checks.

One type serves all kinds. ``assignments`` hold (task, robots, start, end) rows: temporal
tasks have one robot, coalition tasks a team. Transport schedules fill ``operations``
(job, operation index, machine, processing start, processing end) and ``moves`` (robot,
job, from, to, pick-up time, drop-off time). Times are integers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from robosched.errors import InputError
from robosched.problems.parse import get, get_list, get_opt


@dataclass(frozen=True, slots=True)
class Assignment:
    task: str
    robots: tuple[str, ...]
    start: int
    end: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "robots", tuple(self.robots))


@dataclass(frozen=True, slots=True)
class OperationRun:
    job: str
    operation: int
    machine: str
    start: int
    end: int


@dataclass(frozen=True, slots=True)
class Move:
    robot: str
    job: str
    origin: str
    destination: str
    start: int
    end: int


@dataclass(frozen=True, slots=True)
class Schedule:
    assignments: tuple[Assignment, ...] = ()
    operations: tuple[OperationRun, ...] = ()
    moves: tuple[Move, ...] = ()
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for attr in ("assignments", "operations", "moves"):
            object.__setattr__(self, attr, tuple(getattr(self, attr)))

    def by_task(self) -> dict[str, Assignment]:
        return {a.task: a for a in self.assignments}

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "assignments": [
                {"task": a.task, "robots": list(a.robots), "start": a.start, "end": a.end} for a in self.assignments
            ]
        }
        if self.operations:
            d["operations"] = [
                {"job": o.job, "operation": o.operation, "machine": o.machine, "start": o.start, "end": o.end}
                for o in self.operations
            ]
        if self.moves:
            d["moves"] = [
                {
                    "robot": m.robot,
                    "job": m.job,
                    "from": m.origin,
                    "to": m.destination,
                    "start": m.start,
                    "end": m.end,
                }
                for m in self.moves
            ]
        if self.metadata:
            d["metadata"] = dict(self.metadata)
        return d

    @classmethod
    def from_dict(cls, data: Mapping[str, Any], where: str = "schedule") -> Schedule:
        def time(row: Any, key: str, w: str) -> int:
            v = get(row, key, w)
            if isinstance(v, float) and v.is_integer():
                v = int(v)
            if not isinstance(v, int) or isinstance(v, bool):
                raise InputError(f"{w}.{key}", f"must be an integer time, got {v!r}")
            return v

        assignments = []
        for i, a in enumerate(get_opt(data, "assignments", where, []) or []):
            w = f"{where}.assignments[{i}]"
            robots = get(a, "robots", w)
            if isinstance(robots, str):
                robots = [robots]
            if not isinstance(robots, list):
                raise InputError(f"{w}.robots", "must be a list of robot ids")
            assignments.append(
                Assignment(str(get(a, "task", w)), tuple(map(str, robots)), time(a, "start", w), time(a, "end", w))
            )
        operations = []
        for i, o in enumerate(get_opt(data, "operations", where, []) or []):
            w = f"{where}.operations[{i}]"
            operations.append(
                OperationRun(
                    str(get(o, "job", w)),
                    time(o, "operation", w),
                    str(get(o, "machine", w)),
                    time(o, "start", w),
                    time(o, "end", w),
                )
            )
        moves = []
        for i, m in enumerate(get_opt(data, "moves", where, []) or []):
            w = f"{where}.moves[{i}]"
            moves.append(
                Move(
                    str(get(m, "robot", w)),
                    str(get(m, "job", w)),
                    str(get(m, "from", w)),
                    str(get(m, "to", w)),
                    time(m, "start", w),
                    time(m, "end", w),
                )
            )
        meta = get_opt(data, "metadata", where, {}) or {}
        return cls(tuple(assignments), tuple(operations), tuple(moves), dict(meta))

    def __len__(self) -> int:
        return len(self.assignments) + len(self.operations) + len(self.moves)


__all__ = ["Assignment", "Move", "OperationRun", "Schedule", "get_list"]
