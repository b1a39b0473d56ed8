"""The coalition problem kind (DBGM: heterogeneous robots, subteams, failures).

Robots have capabilities (names out of ``capabilities``) and a payload capacity. A task
needs a set of capabilities and a payload; it is done by a *team* of 1..``max_team_size``
robots whose combined capabilities cover the need and whose summed payload is enough.
Every member is busy for the task's whole duration. Precedence pairs ``(before, after)``
form a DAG. A failure ``(robot, time)`` makes the robot unavailable from ``time`` on: every
task it does must finish by then. A task's optional ``release`` (default 0: none) is when
it arrives: it may not start before.

Objectives (``objective`` field):

* ``makespan``;
* ``resource_cost``: total excess payload, sum over tasks of (team payload - required);
* ``weighted`` (default): ``makespan + resource_weight * resource_cost``. The paper's
  Eq. (7) divides the excess by the total payload used, a ratio no exact model can prove
  optimal cheaply; we optimise the linear form and *report* the paper's normalised ratio
  and Eq. (7) itself (``paper_*`` metrics, see :mod:`robosched.validate.coalition`).
  ``resource_weight`` (0.1 in the generators) is robosched's own weight, not the paper's
  lambda = 0.1, which weighs its two imitation losses; Eq. (7) has weight 1 on a ratio in
  [0, 1], so it ranks schedules by makespan first, where 0.1 trades one makespan step for
  10 units of excess payload.

Teams (:meth:`CoalitionProblem.feasible_teams`) are enumerated lazily, per requirement,
by a pruned search, for the exact models on instances where they can all be listed;
heuristics, the learned policy and checks ask
:func:`~robosched.problems.coalition_offers.offer_teams` for a few among the robots free
at the time instead. Loading a problem only checks that every task has some team.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from typing import Any, Literal

from robosched.errors import InputError, require
from robosched.problems.coalition_teams import (
    MAX_TEAM_SEARCH_NODES,
    MAX_TEAMS_PER_TASK,
    TeamSearchLimitError,
    _minimal_teams,
)
from robosched.problems.common import check_failures, check_fields, check_id, check_known, check_unique, find_cycle
from robosched.problems.limits import MAX_COUNT, check_count, check_horizon, check_int

KIND = "coalition"
#: The most partial teams (search nodes) the load-time check that a task has some team may
#: visit, about a second of Python: a requirement it cannot decide within them is refused
#: with a message saying so, never searched without end (13 of 26 robots is decided at once;
#: 10 distinct capabilities, each held by robots of distinct payloads, with teams of at most
#: 9 is where the bound bites).
LOAD_TEAM_NODES = 200_000
#: Team existence per robot set (capability masks, payloads, max_team_size) and requirement,
#: shared by the copies of a problem (a failure added, a task's release moved) so that
#: building one does not search again; at most this many robot sets are kept.
_EXISTS_SETS = 8
_EXISTS: dict[tuple, dict[tuple[int, int], bool | None]] = {}
# The fields an instance file may hold (anything else is refused as a likely misspelling).
TOP_FIELDS = (
    "kind", "format_version", "name", "capabilities", "robots", "tasks", "precedence", "max_team_size", "failures",
    "objective", "resource_weight",
)
# The fields one task may hold (``release`` is optional, written only when nonzero).
TASK_FIELDS = ("id", "duration", "capabilities", "payload", "release")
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
    # when the task arrives (it may not start before); 0 is "none", so every existing
    # instance and positional construction means what it did
    release: int = 0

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
        for name in ("capabilities", "robots", "tasks", "precedence"):
            check_count(getattr(self, name), name)
        for i, c in enumerate(self.capabilities):
            check_id(c, f"capabilities[{i}]")
        check_unique(self.capabilities, "capabilities")
        caps = set(self.capabilities)
        for i, r in enumerate(self.robots):
            check_id(r.id, f"robots[{i}].id")
            for c in r.capabilities:
                check_known(c, caps, f"robots[{i}].capabilities", "capability")
            check_int(r.payload, f"robots[{i}].payload", maximum=MAX_COUNT)
        check_unique((r.id for r in self.robots), "robots")
        for i, t in enumerate(self.tasks):
            check_id(t.id, f"tasks[{i}].id")
            check_int(t.duration, f"tasks[{i}].duration")
            check_int(t.payload, f"tasks[{i}].payload", maximum=MAX_COUNT)
            check_int(t.release, f"tasks[{i}].release")
            for c in t.capabilities:
                check_known(c, caps, f"tasks[{i}].capabilities", "capability")
        check_unique((t.id for t in self.tasks), "tasks")
        check_int(self.max_team_size, "max_team_size", minimum=1, maximum=MAX_COUNT)
        ids = {t.id for t in self.tasks}
        for i, (a, b) in enumerate(self.precedence):
            check_known(a, ids, f"precedence[{i}][0]", "task")
            check_known(b, ids, f"precedence[{i}][1]", "task")
            require(a != b, f"precedence[{i}]", "a task cannot precede itself")
        cycle = find_cycle(ids, self.precedence)
        if cycle:
            raise InputError("precedence", "precedence cycle " + " -> ".join(cycle))
        robot_ids = {r.id for r in self.robots}
        check_failures(self.failures, robot_ids)
        require(
            self.objective in ("makespan", "resource_cost", "weighted"),
            "objective",
            f"unknown objective {self.objective!r} (makespan, resource_cost or weighted)",
        )
        _check_resource_weight(self.resource_weight)
        check_horizon(self.horizon())
        for i, t in enumerate(self.tasks):
            if not self._has_team(t.id):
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
    def _robot_position(self) -> dict[str, int]:
        """Each robot's index in ``robots`` (team searches work on positions)."""
        return {r.id: i for i, r in enumerate(self.robots)}

    @cached_property
    def _robot_ids(self) -> tuple[str, ...]:
        return tuple(r.id for r in self.robots)

    @cached_property
    def _robot_payloads(self) -> tuple[int, ...]:
        return tuple(r.payload for r in self.robots)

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

    # ------------------------------------------------------------------ teams
    @cached_property
    def _team_cache(self) -> dict[tuple[int, int], tuple[tuple[str, ...], ...]]:
        """Minimal teams per requirement (capability bitmask, payload), filled on demand:
        tasks with the same requirement share one enumeration."""
        return {}

    @cached_property
    def _cap_bits(self) -> dict[str, int]:
        return {c: 1 << i for i, c in enumerate(self.capabilities)}

    @cached_property
    def _robot_masks(self) -> tuple[int, ...]:
        bits = self._cap_bits
        return tuple(sum(bits[c] for c in r.capabilities) for r in self.robots)

    def _requirement(self, task_id: str) -> tuple[int, int]:
        t = self.task(task_id)
        bits = self._cap_bits
        return sum(bits[c] for c in t.capabilities), t.payload

    def _has_team(self, task_id: str) -> bool:
        """Whether some team of at most ``max_team_size`` covers the task (then a minimal
        one does too); stops at the first, so loading a problem enumerates nothing.
        Bounded (:data:`LOAD_TEAM_NODES`): undecided there, the task is refused with a
        message saying so. Memoised per robot set and requirement (:data:`_EXISTS`)."""
        from robosched.problems.coalition_offers import has_team

        key = self._requirement(task_id)
        if key in self._team_cache:
            return bool(self._team_cache[key])
        robots = (self._robot_masks, self._robot_payloads, self.max_team_size)
        known = _EXISTS.get(robots)
        if known is None:
            if len(_EXISTS) >= _EXISTS_SETS:
                _EXISTS.pop(next(iter(_EXISTS)))
            known = _EXISTS[robots] = {}
        if key not in known:
            known[key] = has_team(self, task_id, self._robot_ids, max_nodes=LOAD_TEAM_NODES)
        if known[key] is None:
            t = self.task(task_id)
            raise InputError(
                f"tasks[{self._task_pos[task_id]}]",
                f"could not decide within {LOAD_TEAM_NODES} search steps whether some team of at most "
                f"{self.max_team_size} of the {len(self.robots)} robots has capabilities {sorted(t.capabilities)} "
                f"and payload {t.payload} for task {task_id!r}: robosched refuses a requirement it cannot search "
                "(lower max_team_size, or give fewer robots distinct payloads and capabilities)",
            )
        return bool(known[key])

    def feasible_teams(self, task_id: str) -> tuple[tuple[str, ...], ...]:
        """Minimal teams (no member can be dropped) of at most ``max_team_size`` that cover
        the task. Non-minimal teams only add cost and busy robots, so models use these.

        Ordered by size, then by the robots' order in ``robots`` (the order of
        ``itertools.combinations``). Computed on first use and cached per requirement
        (capabilities, payload) by a pruned search (see :func:`_minimal_teams`), never by
        listing all ``C(robots, max_team_size)`` teams. Bounded: a requirement with more
        than :data:`MAX_TEAMS_PER_TASK` minimal teams (or a search past
        :data:`MAX_TEAM_SEARCH_NODES`) raises :class:`InputError` naming the task, since
        a model that needs them all could not be built; :meth:`many_teams` asks first,
        and :meth:`teams_among` offers a bounded share of them.
        """
        key = self._requirement(task_id)
        if key in self._team_refusals:
            raise InputError(f"tasks[{self._task_pos[task_id]}]", self._team_refusals[key])
        teams = self._team_cache.get(key)
        if teams is None:
            ids = [r.id for r in self.robots]
            try:
                found = _minimal_teams(
                    self._robot_masks, [r.payload for r in self.robots], self.max_team_size, *key,
                    max_teams=MAX_TEAMS_PER_TASK, max_nodes=MAX_TEAM_SEARCH_NODES,
                )
            except TeamSearchLimitError as e:
                self._team_refusals[key] = self._too_many(task_id, e)
                raise InputError(f"tasks[{self._task_pos[task_id]}]", self._team_refusals[key]) from None
            teams = tuple(tuple(ids[i] for i in team) for team in found)
            self._team_cache[key] = teams
        return teams

    @cached_property
    def _team_refusals(self) -> dict[tuple[int, int], str]:
        return {}

    @cached_property
    def _task_pos(self) -> dict[str, int]:
        return {t.id: i for i, t in enumerate(self.tasks)}

    def _too_many(self, task_id: str, e: TeamSearchLimitError) -> str:
        t = self.task(task_id)
        what = (
            f"more than {MAX_TEAMS_PER_TASK} minimal teams"
            if e.found > MAX_TEAMS_PER_TASK
            else f"a team search past {MAX_TEAM_SEARCH_NODES} steps"
        )
        return (
            f"task {task_id!r} (capabilities {sorted(t.capabilities)}, payload {t.payload}) needs teams of up to "
            f"{min(self.max_team_size, len(self.robots))} of {len(self.robots)} robots: {what}, above robosched's "
            f"limit of {MAX_TEAMS_PER_TASK} per task for the exact models (they need every team); "
            "lower max_team_size or the payload, or use a heuristic (grp, priority, rand)"
        )

    def many_teams(self, task_id: str) -> bool:
        """Whether :meth:`feasible_teams` refuses the task (too many minimal teams)."""
        key = self._requirement(task_id)
        if key in self._team_cache:
            return False
        if key not in self._team_refusals:
            with contextlib.suppress(InputError):  # refused: the refusal is recorded
                self.feasible_teams(task_id)
        return key in self._team_refusals

    def few_teams(self, task_id: str, limit: int) -> bool:
        """Whether the task has at most ``limit`` minimal teams (a search bounded by
        ``limit + 1`` teams, memoised per requirement; teams already listed are counted)."""
        key = self._requirement(task_id)
        if key in self._team_cache:
            return len(self._team_cache[key]) <= limit
        if key in self._team_refusals:
            return False
        memo = self._few_memo.get((key, limit))
        if memo is None:
            found = self.teams_among(task_id, (r.id for r in self.robots), limit + 1)
            memo = self._few_memo[(key, limit)] = len(found) <= limit
        return memo

    @cached_property
    def _few_memo(self) -> dict[tuple[tuple[int, int], int], bool]:
        return {}

    def teams_among(
        self, task_id: str, robots: Iterable[str], limit: int, max_nodes: int | None = None
    ) -> tuple[tuple[str, ...], ...]:
        """Minimal teams covering the task whose members are all in ``robots``: all of
        them if there are at most ``limit``, else the first ``limit`` the search meets
        (it visits robots by decreasing payload), in ``combinations`` order. ``max_nodes``
        (default ``max(10000, 50 * limit)``) bounds the search, which then returns what it
        found (so an empty answer is no proof: :meth:`has_team_among` decides existence).
        A team minimal among some robots is minimal among all: minimality is the team's
        own property."""
        pool = set(robots)
        idx = [i for i, r in enumerate(self.robots) if r.id in pool]
        masks = [self._robot_masks[i] for i in idx]
        payloads = [self.robots[i].payload for i in idx]
        need_mask, need = self._requirement(task_id)
        found = _minimal_teams(
            masks, payloads, self.max_team_size, need_mask, need, first_only=limit == 1, max_teams=limit,
            max_nodes=max(10_000, 50 * limit) if max_nodes is None else max_nodes, truncate=True,
        )
        return tuple(tuple(self.robots[idx[i]].id for i in team) for team in found)

    @cached_property
    def _has_team_memo(self) -> dict[tuple[int, int, int, int], bool | None]:
        """:func:`~robosched.problems.coalition_offers.has_team` answers per (requirement,
        robot bit mask): re-planning asks the same question for many tasks."""
        return {}

    def has_team_among(self, task_id: str, robots: Iterable[str]) -> bool | None:
        """Whether some minimal team covering the task has all its members in ``robots``;
        ``None`` when the search passed :data:`MAX_TEAM_SEARCH_NODES` undecided (never
        read that as "no team": it proves nothing)."""
        pool = set(robots)
        idx = [i for i, r in enumerate(self.robots) if r.id in pool]
        try:
            return bool(_minimal_teams(
                [self._robot_masks[i] for i in idx], [self.robots[i].payload for i in idx], self.max_team_size,
                *self._requirement(task_id), first_only=True, max_nodes=MAX_TEAM_SEARCH_NODES,
            ))
        except TeamSearchLimitError:
            return None

    def team_excess(self, team: tuple[str, ...], task_id: str) -> int:
        return sum(self.robot(r).payload for r in team) - self.task(task_id).payload

    def failure_time(self, robot_id: str) -> int | None:
        times = [f.time for f in self.failures if f.robot == robot_id]
        return min(times) if times else None

    def horizon(self) -> int:
        """A makespan some optimal schedule does not exceed (if any schedule exists): doing
        the tasks one after another in a precedence order, each at max(its release, the
        previous end), ends by the latest release plus all the work."""
        return max((t.release for t in self.tasks), default=0) + sum(t.duration for t in self.tasks)

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": KIND,
            "name": self.name,
            "capabilities": list(self.capabilities),
            "robots": [{"id": r.id, "capabilities": sorted(r.capabilities), "payload": r.payload} for r in self.robots],
            "tasks": [
                {
                    "id": t.id, "duration": t.duration, "capabilities": sorted(t.capabilities), "payload": t.payload,
                    **({"release": t.release} if t.release else {}),
                }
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
            ("tasks", TASK_FIELDS),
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
                _release(get_opt(t, "release", f"tasks[{i}]", 0)),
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


def _check_resource_weight(weight: object) -> None:
    """A finite number in [0, MAX_COUNT] with at most 6 decimal places: the exact models
    scale the weighted objective to integers by the weight's denominator
    (:func:`robosched.analysis.coalition.objective_scale`), so a finer weight
    cannot be solved exactly; refused here, at load, where the message can name the file."""
    number = isinstance(weight, (int, float)) and not isinstance(weight, bool)
    require(number and 0 <= weight <= MAX_COUNT, "resource_weight",  # type: ignore[operator]
            f"must be a number in [0, {MAX_COUNT}], got {weight!r}")
    if Fraction(repr(float(weight))).denominator > 10**6:  # type: ignore[arg-type]
        raise InputError(
            "resource_weight",
            f"{weight!r} needs more than 6 decimal places; the exact models scale it to an integer "
            "(at most 6 decimal places, e.g. 0.000001)",
        )


def _release(value: Any) -> Any:
    """A task's ``release`` as read: ``null`` is "none" (0); anything else is checked on construction."""
    return 0 if value is None else value
