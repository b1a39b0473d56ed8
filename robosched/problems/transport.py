"""The transport problem kind (job shop served by transport robots; IFAC DQN paper,
Bilge & Ulusoy AGV benchmark).

Stations are machines (capacity 1, a set-up time after each job arrives), buffers (a
capacity) and trays (unlimited: start and end trays, or the L/U station). A job is a
sequence of operations, each with its eligible machines and a processing time; it starts
at its ``start`` station and, when ``return_to_end`` is set, must be carried to its ``end``
station after its last operation.

Robots carry one job at a time. A *move* takes a job from station ``a`` to ``b`` and lasts
at least ``loaded[a][b]``; a robot drives empty from where it dropped its last job to the
next pick-up (``empty[x][a]``), starting at its ``start`` station. A robot drives by the
quickest route, loaded or empty: the times are those of the matrices' metric closures
(:meth:`TransportProblem.loaded_time`, :meth:`TransportProblem.empty_time`), the entries
themselves where the matrices keep the triangle inequality. Why: a robot may pass other
stations, and one rule read the same way by the validator, the dispatcher and the exact
models leaves no schedule one of them allows and another cuts. Jobs may rest at buffers
between operations.

* ``blocking``: a job occupies its machine from its arrival until a robot picks it up;
  otherwise (non-blocking) the machine is busy only for set-up + processing and jobs wait
  in unlimited machine-side buffers.
* ``zones``: sets of stations; moves of *different* robots that pick up or drop off in the
  same zone may not overlap in time (e.g. the paper's shared tray).
* ``move_conflicts``: pairs of moves (a->b, c->d) that two robots may not make at once
  (e.g. the two outer stations reached from opposite sides).
* ``failures``: robot R stops at time T for good. A failing arm finishes the
  move in hand (it sets its job down where it was going: a controlled stop, so the job
  is never lost in mid-air) and starts no move at or after T.
* ``breakdowns``: machine M is down over ``[start, end)`` (a breakdown and its
  repair); no processing, nor the set-up of a new stay, may overlap that window. A job
  may wait on (blocking: hold) a broken machine; it just cannot be worked on there.

A classic job shop is a transport instance without robots: operations then follow each
other directly and nothing is carried. Objective: makespan, the end of the last operation
(or of the last delivery to an end station when ``return_to_end``). Integer times.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Literal

from robosched.errors import InputError, require
from robosched.problems.common import (
    check_failures,
    check_fields,
    check_id,
    check_known,
    check_unique,
    first_clear_start,
)
from robosched.problems.limits import MAX_COUNT, check_count, check_horizon, check_int

KIND = "transport"
# The fields an instance file may hold (anything else is refused as a likely misspelling).
TOP_FIELDS = (
    "kind", "format_version", "name", "stations", "jobs", "robots", "loaded", "empty", "blocking", "return_to_end",
    "zones", "move_conflicts", "failures", "breakdowns",
)
StationKind = Literal["machine", "buffer", "tray"]


@dataclass(frozen=True, slots=True)
class Station:
    id: str
    kind: StationKind = "machine"
    capacity: int | None = None  # machines: 1; trays: None (unlimited); buffers: given
    setup: int = 0  # set-up time on a machine after a job arrives

    @property
    def effective_capacity(self) -> int | None:
        if self.kind == "machine":
            return 1
        return self.capacity


@dataclass(frozen=True, slots=True)
class Operation:
    machines: tuple[str, ...]
    processing: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "machines", tuple(self.machines))


@dataclass(frozen=True, slots=True)
class Job:
    id: str
    operations: tuple[Operation, ...]
    start: str | None = None  # station where the job waits at time 0
    end: str | None = None  # station it must reach when return_to_end

    def __post_init__(self) -> None:
        object.__setattr__(self, "operations", tuple(self.operations))


@dataclass(frozen=True, slots=True)
class TransportRobot:
    id: str
    start: str


@dataclass(frozen=True, slots=True)
class Zone:
    id: str
    stations: frozenset[str]

    def __post_init__(self) -> None:
        object.__setattr__(self, "stations", frozenset(self.stations))


@dataclass(frozen=True, slots=True)
class MoveConflict:
    first: tuple[str, str]
    second: tuple[str, str]


@dataclass(frozen=True, slots=True)
class RobotFailure:
    """Robot ``robot`` starts no move at or after ``time`` (see the module docstring)."""

    robot: str
    time: int


@dataclass(frozen=True, slots=True)
class Breakdown:
    """Machine ``machine`` cannot process over ``[start, end)``: down, then repaired."""

    machine: str
    start: int
    end: int


@dataclass(frozen=True)
class TransportProblem:
    """A job shop with transport robots; validated on construction."""

    stations: tuple[Station, ...]
    jobs: tuple[Job, ...]
    robots: tuple[TransportRobot, ...] = ()
    loaded: tuple[tuple[int, ...], ...] = ()  # loaded[i][j], stations' order
    empty: tuple[tuple[int, ...], ...] = ()
    blocking: bool = False
    return_to_end: bool = False
    zones: tuple[Zone, ...] = ()
    move_conflicts: tuple[MoveConflict, ...] = ()
    name: str = "transport"
    # after ``name``, so that positional construction without them still works
    failures: tuple[RobotFailure, ...] = ()
    breakdowns: tuple[Breakdown, ...] = ()

    kind = KIND

    def __post_init__(self) -> None:
        for attr in ("stations", "jobs", "robots", "zones", "move_conflicts", "failures", "breakdowns"):
            object.__setattr__(self, attr, tuple(getattr(self, attr)))
        for attr in ("loaded", "empty"):
            object.__setattr__(self, attr, tuple(tuple(row) for row in getattr(self, attr)))
        self._validate()

    def _validate(self) -> None:
        require(len(self.stations) > 0, "stations", "an instance needs at least one station")
        require(len(self.jobs) > 0, "jobs", "an instance needs at least one job")
        for name in ("stations", "jobs", "robots", "zones", "move_conflicts", "breakdowns"):
            check_count(getattr(self, name), name)
        for j, job in enumerate(self.jobs):
            check_count(job.operations, f"jobs[{j}].operations")
        for i, s in enumerate(self.stations):
            check_id(s.id, f"stations[{i}].id")
            require(s.kind in ("machine", "buffer", "tray"), f"stations[{i}].kind", f"unknown kind {s.kind!r}")
            check_int(s.setup, f"stations[{i}].setup")
            if s.capacity is not None:
                check_int(s.capacity, f"stations[{i}].capacity", minimum=1, maximum=MAX_COUNT)
            if s.kind == "buffer":
                require(s.capacity is not None, f"stations[{i}].capacity", "a buffer needs a capacity")
        check_unique((s.id for s in self.stations), "stations")
        by_id = self._station_index
        machines = {s.id for s in self.stations if s.kind == "machine"}
        for j, job in enumerate(self.jobs):
            where = f"jobs[{j}]"
            check_id(job.id, f"{where}.id")
            require(len(job.operations) > 0, f"{where}.operations", f"job {job.id!r} has no operations")
            for o, op in enumerate(job.operations):
                ow = f"{where}.operations[{o}]"
                require(len(op.machines) > 0, f"{ow}.machines", "an operation needs an eligible machine")
                for m in op.machines:
                    check_known(m, by_id, f"{ow}.machines", "station")
                    require(m in machines, f"{ow}.machines", f"station {m!r} is not a machine")
                check_unique(op.machines, f"{ow}.machines")  # the exact models index choices by machine
                check_int(op.processing, f"{ow}.processing")
            for end in ("start", "end"):
                sid = getattr(job, end)
                if sid is not None:
                    check_known(sid, by_id, f"{where}.{end}", "station")
                    # a job enters and leaves the cell through a tray or a buffer; a machine
                    # there would be occupied outside any operation, which no model defines
                    require(
                        sid not in machines,
                        f"{where}.{end}",
                        f"station {sid!r} is a machine; a job's {end} station must be a tray or a buffer",
                    )
            if self.robots:
                require(job.start is not None, f"{where}.start", "jobs need a start station when robots carry them")
            if self.robots and self.return_to_end:
                require(job.end is not None, f"{where}.end", "jobs need an end station when return_to_end")
        check_unique((j.id for j in self.jobs), "jobs")
        for i, r in enumerate(self.robots):
            check_id(r.id, f"robots[{i}].id")
            check_known(r.start, by_id, f"robots[{i}].start", "station")
        check_unique((r.id for r in self.robots), "robots")
        n = len(self.stations)
        if self.robots:
            for name in ("loaded", "empty"):
                mat = getattr(self, name)
                require(len(mat) == n, name, f"must be a {n}x{n} matrix in the order of stations")
                for a, row in enumerate(mat):
                    require(len(row) == n, f"{name}[{a}]", f"must have {n} entries")
                    for b, v in enumerate(row):
                        check_int(v, f"{name}[{a}][{b}]")
        for i, z in enumerate(self.zones):
            check_id(z.id, f"zones[{i}].id")
            for s in z.stations:
                check_known(s, by_id, f"zones[{i}].stations", "station")
        check_unique((z.id for z in self.zones), "zones")
        for i, c in enumerate(self.move_conflicts):
            for part in ("first", "second"):
                mv = getattr(c, part)
                require(len(mv) == 2, f"move_conflicts[{i}].{part}", "must be a pair [from, to]")
                for s in mv:
                    check_known(s, by_id, f"move_conflicts[{i}].{part}", "station")
        robot_ids = {r.id for r in self.robots}
        check_failures(self.failures, robot_ids, once_each=False)
        require(len({f.robot for f in self.failures}) == len(self.failures), "failures", "a robot can fail only once")
        for i, b in enumerate(self.breakdowns):
            check_known(b.machine, by_id, f"breakdowns[{i}].machine", "station")
            require(b.machine in machines, f"breakdowns[{i}].machine", f"station {b.machine!r} is not a machine")
            check_int(b.start, f"breakdowns[{i}].start")
            check_int(b.end, f"breakdowns[{i}].end")
            require(b.end > b.start, f"breakdowns[{i}].end", f"must be after its start {b.start}")
        check_horizon(self.horizon())

    # ------------------------------------------------------------------ helpers
    @cached_property
    def _station_index(self) -> dict[str, Station]:
        return {s.id: s for s in self.stations}

    @cached_property
    def _position(self) -> dict[str, int]:
        return {s.id: i for i, s in enumerate(self.stations)}

    def station(self, station_id: str) -> Station:
        return self._station_index[station_id]

    def job(self, job_id: str) -> Job:
        return self._job_index[job_id]

    @cached_property
    def _job_index(self) -> dict[str, Job]:
        return {j.id: j for j in self.jobs}

    def loaded_time(self, a: str, b: str) -> int:
        """The least time a robot carrying a job takes from ``a`` to ``b``: the quickest
        route over the ``loaded`` matrix (it may drive through other stations without
        setting the job down), so ``loaded[a][b]`` where the matrix keeps the triangle
        inequality."""
        return self._closures[0][self._position[a]][self._position[b]]

    def empty_time(self, a: str, b: str) -> int:
        """The least time an empty robot takes from ``a`` to ``b``: the quickest route over
        the ``empty`` matrix (a robot drives empty through other stations when that is
        quicker), so ``empty[a][b]`` where the matrix keeps the triangle inequality."""
        return self._closures[1][self._position[a]][self._position[b]]

    def chain_time(self, a: str, b: str) -> int:
        """A lower bound on the time from a robot's drop-off at ``a`` to a later pick-up of
        its at ``b`` with other moves in between (each between two different stations, as
        in the exact models): the quickest route over the least of the loaded and empty
        times (between ``a`` and itself: a round trip through another station).

        Why: the exact models' pairwise rows separate two moves of one robot that need not
        be consecutive; the direct empty drive would cut routes through moves whose
        loaded time is below the empty one (see
        :func:`~robosched.formulations.cpsat.transport.robots.robot_pairs`)."""
        return self._closures[2][self._position[a]][self._position[b]]

    @cached_property
    def _closures(self) -> tuple[tuple[tuple[int, ...], ...], ...]:
        """The quickest-route matrices (loaded, empty, least of both) of :meth:`loaded_time`,
        :meth:`empty_time` and :meth:`chain_time`."""
        if not self.loaded:
            return (), (), ()
        loaded, empty = quickest_routes(self.loaded), quickest_routes(self.empty)
        least = quickest_routes(tuple(tuple(map(min, a, b)) for a, b in zip(loaded, empty)), stay=False)
        return loaded, empty, least

    def failure_time(self, robot_id: str) -> int | None:
        """When ``robot_id`` fails (no move starts then or later), or None."""
        return next((f.time for f in self.failures if f.robot == robot_id), None)

    def downtimes(self, machine: str) -> list[tuple[int, int]]:
        """``machine``'s breakdown windows ``[start, end)``, in time order."""
        return sorted((b.start, b.end) for b in self.breakdowns if b.machine == machine)

    def earliest_processing(self, machine: str, ready: int, setup: int, processing: int) -> int:
        """The earliest processing start >= ``ready`` whose set-up (``setup`` before it) and
        processing overlap none of ``machine``'s breakdowns."""
        return first_clear_start(self.downtimes(machine), ready, setup, processing)

    @property
    def has_transport(self) -> bool:
        return len(self.robots) > 0

    @property
    def machines(self) -> tuple[Station, ...]:
        return tuple(s for s in self.stations if s.kind == "machine")

    @property
    def buffers(self) -> tuple[Station, ...]:
        return tuple(s for s in self.stations if s.kind == "buffer")

    def horizon(self) -> int:
        """A safe upper bound on the makespan of a sequential (one job at a time) plan."""
        total = 0
        # the matrices count (and are checked) only with robots: without, they may hold anything
        longest_loaded = max((max(r, default=0) for r in self.loaded), default=0) if self.robots else 0
        longest_empty = max((max(r, default=0) for r in self.empty), default=0) if self.robots else 0
        for job in self.jobs:
            for op in job.operations:
                setup = max(self.station(m).setup for m in op.machines)
                total += op.processing + setup
                if self.robots:
                    total += longest_loaded + longest_empty
            if self.robots:
                total += longest_loaded + longest_empty
        # a sequential plan waits out every breakdown at most once: start it after the last
        return total + max((b.end for b in self.breakdowns), default=0)

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict[str, Any]:
        def station(s: Station) -> dict[str, Any]:
            d: dict[str, Any] = {"id": s.id, "kind": s.kind}
            if s.capacity is not None:
                d["capacity"] = s.capacity
            if s.setup:
                d["setup"] = s.setup
            return d

        def job(j: Job) -> dict[str, Any]:
            d: dict[str, Any] = {
                "id": j.id,
                "operations": [{"machines": list(o.machines), "processing": o.processing} for o in j.operations],
            }
            if j.start is not None:
                d["start"] = j.start
            if j.end is not None:
                d["end"] = j.end
            return d

        return {
            "kind": KIND,
            "name": self.name,
            "stations": [station(s) for s in self.stations],
            "jobs": [job(j) for j in self.jobs],
            "robots": [{"id": r.id, "start": r.start} for r in self.robots],
            "loaded": [list(r) for r in self.loaded],
            "empty": [list(r) for r in self.empty],
            "blocking": self.blocking,
            "return_to_end": self.return_to_end,
            "zones": [{"id": z.id, "stations": sorted(z.stations)} for z in self.zones],
            "move_conflicts": [[list(c.first), list(c.second)] for c in self.move_conflicts],
            **({"failures": [{"robot": f.robot, "time": f.time} for f in self.failures]} if self.failures else {}),
            **({"breakdowns": [{"machine": b.machine, "start": b.start, "end": b.end} for b in self.breakdowns]}
               if self.breakdowns else {}),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TransportProblem:
        from robosched.problems.parse import get, get_list, get_opt, get_opt_list

        check_fields(data, TOP_FIELDS)
        for field_name, fields in (
            ("stations", ("id", "kind", "capacity", "setup")),
            ("robots", ("id", "start")),
            ("zones", ("id", "stations")),
            ("failures", ("robot", "time")),
            ("breakdowns", ("machine", "start", "end")),
        ):
            raw = get_opt(data, field_name)
            for i, item in enumerate(raw if isinstance(raw, list) else []):
                check_fields(item, fields, f"{field_name}[{i}]")
        stations = [
            Station(
                get(s, "id", f"stations[{i}]"),
                get_opt(s, "kind", f"stations[{i}]", "machine"),
                get_opt(s, "capacity", f"stations[{i}]"),
                get_opt(s, "setup", f"stations[{i}]", 0),
            )
            for i, s in enumerate(get_list(data, "stations"))
        ]
        jobs = []
        for j, jd in enumerate(get_list(data, "jobs")):
            where = f"jobs[{j}]"
            check_fields(jd, ("id", "operations", "start", "end"), where)
            ops = []
            for o, od in enumerate(get_list(jd, "operations", where)):
                ow = f"{where}.operations[{o}]"
                check_fields(od, ("machines", "processing"), ow)
                machines = get(od, "machines", ow)
                if isinstance(machines, str):
                    machines = [machines]
                require(isinstance(machines, list), f"{ow}.machines", "must be a list of station ids")
                ops.append(Operation(tuple(machines), get(od, "processing", ow)))
            jobs.append(Job(get(jd, "id", where), tuple(ops), get_opt(jd, "start", where), get_opt(jd, "end", where)))
        robots = [
            TransportRobot(get(r, "id", f"robots[{i}]"), get(r, "start", f"robots[{i}]"))
            for i, r in enumerate(get_opt_list(data, "robots"))
        ]
        zones = [
            Zone(get(z, "id", f"zones[{i}]"), frozenset(map(str, get_list(z, "stations", f"zones[{i}]"))))
            for i, z in enumerate(get_opt_list(data, "zones"))
        ]
        failures = [
            RobotFailure(get(f, "robot", f"failures[{i}]"), get(f, "time", f"failures[{i}]"))
            for i, f in enumerate(get_opt_list(data, "failures"))
        ]
        breakdowns = [
            Breakdown(get(b, "machine", f"breakdowns[{i}]"), get(b, "start", f"breakdowns[{i}]"),
                      get(b, "end", f"breakdowns[{i}]"))
            for i, b in enumerate(get_opt_list(data, "breakdowns"))
        ]
        conflicts = []
        for i, c in enumerate(get_opt_list(data, "move_conflicts")):
            require(
                isinstance(c, list) and len(c) == 2 and all(isinstance(m, list) for m in c),
                f"move_conflicts[{i}]",
                "must be [[from, to], [from, to]]",
            )
            conflicts.append(MoveConflict(tuple(c[0]), tuple(c[1])))

        def matrix(name: str) -> tuple[tuple[int, ...], ...]:
            raw = get_opt(data, name, "", []) or []
            require(isinstance(raw, list) and all(isinstance(r, list) for r in raw), name, "must be a matrix")
            return tuple(tuple(r) for r in raw)

        blocking = get_opt(data, "blocking", "", False)
        require(isinstance(blocking, bool), "blocking", "must be true or false")
        ret = get_opt(data, "return_to_end", "", False)
        require(isinstance(ret, bool), "return_to_end", "must be true or false")
        return cls(
            stations=tuple(stations),
            jobs=tuple(jobs),
            robots=tuple(robots),
            loaded=matrix("loaded"),
            empty=matrix("empty"),
            blocking=blocking,
            return_to_end=ret,
            zones=tuple(zones),
            move_conflicts=tuple(conflicts),
            failures=tuple(failures),
            breakdowns=tuple(breakdowns),
            name=str(data.get("name", "transport")),
        )


def quickest_routes(matrix: tuple[tuple[int, ...], ...], *, stay: bool = True) -> tuple[tuple[int, ...], ...]:
    """The metric closure of a travel ``matrix``: entry (a, b) is the quickest route from
    ``a`` to ``b`` through any stations, entry (a, a) the quickest round trip through
    another station, or ``matrix[a][a]`` when that is less and ``stay`` is set. (Zero
    entries are drives of no time, not missing edges: the graph has ``inf`` as "no edge".)"""
    import numpy as np  # here, not at the top: loading an instance needs neither
    from scipy.sparse.csgraph import csgraph_from_dense, shortest_path

    raw = np.asarray(matrix, dtype=float)
    if len(raw) < 2:  # one station: no route through another
        return tuple(tuple(int(v) for v in row) for row in matrix)
    dist = shortest_path(csgraph_from_dense(raw, null_value=np.inf), method="auto", directed=True)
    off = dist + np.where(np.eye(len(raw), dtype=bool), np.inf, 0)
    round_trip = (off + off.T).min(axis=1)
    np.fill_diagonal(dist, np.minimum(np.diag(raw), round_trip) if stay else round_trip)
    return tuple(tuple(int(v) for v in row) for row in dist)


def zone_of(problem: TransportProblem, station_id: str) -> list[str]:
    """Ids of the zones that contain ``station_id``."""
    return [z.id for z in problem.zones if station_id in z.stations]


__all__ = [
    "Breakdown",
    "InputError",
    "Job",
    "MoveConflict",
    "Operation",
    "RobotFailure",
    "Station",
    "TransportProblem",
    "TransportRobot",
    "Zone",
    "zone_of",
]
