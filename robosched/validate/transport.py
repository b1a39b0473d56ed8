"""Independent checker for transport (job shop + robots) schedules.

Re-derives from the instance alone, for every job, the walk its moves make through the
stations: it must start at the job's start station, reach each operation's machine in
order (resting only at buffers in between), leave a station only when it may (after the
operation there), and end at its end station when ``return_to_end``. Then it checks
machines (capacity 1; occupancy per the blocking rule; a zero-length stay may touch another
job's stay at its start or end, not fall inside it, as in the exact models), buffers (capacity), robots (one
move at a time, loaded travel, empty travel between moves, start station), zones and
move conflicts, robot failures (no move starts at or after its robot's failure) and
machine breakdowns (no processing, nor the set-up of a new stay, in a down window).
Without robots it is a classic job-shop check. Every violation is listed:
a job whose route breaks gets one route violation and the other jobs are still checked.

Makespan (:func:`transport_metrics`): the end of the last operation or, with robots and
``return_to_end``, of the last delivery to an end station (the problem module's
definition); a move that carries a finished job elsewhere without ``return_to_end`` does
not extend it.
"""

from __future__ import annotations

import itertools

from robosched.problems.schedule import Move, OperationRun, Schedule
from robosched.problems.transport import TransportProblem
from robosched.validate.violation import Violation, overlapping_index_pairs, sorted_pairs

Stay = tuple[int, int, str]  # (from, to, job)


def _check_operations(
    problem: TransportProblem, schedule: Schedule, out: list[Violation]
) -> dict[tuple[str, int], OperationRun]:
    jobs = {j.id: j for j in problem.jobs}
    runs: dict[tuple[str, int], OperationRun] = {}
    for o in schedule.operations:
        if o.job not in jobs:
            out.append(Violation("unknown_job", (o.job,), f"job {o.job!r} is not in the instance"))
            continue
        ops = jobs[o.job].operations
        if not 0 <= o.operation < len(ops):
            out.append(
                Violation(
                    "unknown_operation", (o.job, str(o.operation)), f"job {o.job!r} has no operation {o.operation}"
                )
            )
            continue
        key = (o.job, o.operation)
        if key in runs:
            out.append(
                Violation(
                    "duplicate_operation",
                    (o.job, str(o.operation)),
                    f"operation {o.operation} of job {o.job!r} is scheduled twice",
                )
            )
            continue
        spec = ops[o.operation]
        if o.machine not in spec.machines:
            out.append(
                Violation(
                    "eligibility",
                    (o.job, str(o.operation), o.machine),
                    f"operation {o.operation} of job {o.job!r} cannot run on {o.machine!r} (eligible: {list(spec.machines)})",
                )
            )
        if o.end - o.start != spec.processing:
            out.append(
                Violation(
                    "processing",
                    (o.job, str(o.operation)),
                    f"operation {o.operation} of job {o.job!r} lasts {o.end - o.start}, its processing time is {spec.processing}",
                )
            )
        if o.start < 0:
            out.append(
                Violation(
                    "start", (o.job, str(o.operation)), f"operation {o.operation} of job {o.job!r} starts before 0"
                )
            )
        runs[key] = o
    flagged = {v.ids[:2] for v in out}  # operations with a violation of their own already
    for j in problem.jobs:
        for k in range(len(j.operations)):
            if (j.id, k) not in runs and (j.id, str(k)) not in flagged:
                out.append(
                    Violation("missing_operation", (j.id, str(k)), f"operation {k} of job {j.id!r} is not scheduled")
                )
    return runs


def _setup(problem: TransportProblem, machine: str) -> int:
    return next((s.setup for s in problem.stations if s.id == machine), 0)


def _walk_without_robots(
    problem: TransportProblem,
    runs: dict[tuple[str, int], OperationRun],
    out: list[Violation],
    machine_stays: dict[str, list[Stay]],
) -> None:
    """Classic job shop: operations in order; a job reaches its next machine at once."""
    for j in problem.jobs:
        ops = [runs.get((j.id, k)) for k in range(len(j.operations))]
        if any(o is None for o in ops):
            continue
        arrival = 0
        for k, o in enumerate(ops):
            assert o is not None
            setup = _setup(problem, o.machine)
            if o.start - setup < arrival:
                out.append(
                    Violation(
                        "job_order" if k else "setup",
                        (j.id, str(k)),
                        f"operation {k} of job {j.id!r} starts at {o.start} but the job is only ready at {arrival}"
                        + (f" plus set-up {setup}" if setup else ""),
                    )
                )
            nxt = ops[k + 1] if k + 1 < len(ops) else None
            if problem.blocking and nxt is not None:
                leave = max(o.end, nxt.start - _setup(problem, nxt.machine))
                machine_stays.setdefault(o.machine, []).append((o.start - setup, leave, j.id))
                arrival = leave
            else:
                machine_stays.setdefault(o.machine, []).append((o.start - setup, o.end, j.id))
                arrival = o.end


def _walk_with_robots(
    problem: TransportProblem,
    runs: dict[tuple[str, int], OperationRun],
    moves_by_job: dict[str, list[Move]],
    out: list[Violation],
    machine_stays: dict[str, list[Stay]],
    buffer_stays: dict[str, list[Stay]],
) -> None:
    kinds = {s.id: s.kind for s in problem.stations}
    for j in problem.jobs:
        n = len(j.operations)
        if any((j.id, k) not in runs for k in range(n)):
            continue
        ops = [runs[(j.id, k)] for k in range(n)]
        loc = j.start
        ready = 0  # when the job may leave loc
        arrived = 0  # when the job came to loc
        k = 0
        first = 0  # the job's first operation at loc (its stay there runs ops[first:k])
        lost = False  # the route broke: later moves of this job cannot be checked against it
        for mv in sorted(moves_by_job.get(j.id, []), key=lambda m: (m.start, m.end)):
            if mv.origin != loc:
                out.append(
                    Violation(
                        "job_route",
                        (j.id, mv.robot),
                        f"job {j.id!r} is picked up at {mv.origin!r} at {mv.start} but it is at {loc!r}",
                    )
                )
                lost = True
                break
            if mv.start < ready:
                out.append(
                    Violation(
                        "job_route",
                        (j.id, mv.robot),
                        f"job {j.id!r} is picked up at {mv.origin!r} at {mv.start} before it is free there at {ready}",
                    )
                )
            if kinds.get(loc) == "machine":
                stay_end = mv.start if problem.blocking else None
                _close_machine_stay(problem, machine_stays, loc, j.id, arrived, stay_end, ops[first:k])
            elif kinds.get(loc) == "buffer":
                buffer_stays.setdefault(loc, []).append((arrived, mv.start, j.id))
            dest = mv.destination
            kind = kinds.get(dest)
            loc, arrived, ready, first = dest, mv.end, mv.end, k
            if kind == "machine":
                if k >= n or ops[k].machine != dest:
                    want = f"{ops[k].machine!r} for operation {k}" if k < n else "no machine (all operations done)"
                    out.append(
                        Violation("job_route", (j.id, dest), f"job {j.id!r} is brought to {dest!r}, it needs {want}")
                    )
                    lost = True
                    break
                while k < n and ops[k].machine == dest:
                    o = ops[k]
                    earliest = arrived + _setup(problem, dest) if k == first else ops[k - 1].end
                    if o.start < earliest:
                        out.append(
                            Violation(
                                "setup" if k == first else "job_order",
                                (j.id, str(k)),
                                f"operation {k} of job {j.id!r} starts at {o.start}, the job is ready on {dest!r} at {earliest}",
                            )
                        )
                    ready = o.end
                    k += 1
            elif kind == "tray" and k < n:
                out.append(
                    Violation(
                        "job_route", (j.id, dest), f"job {j.id!r} is taken to tray {dest!r} before its operation {k}"
                    )
                )
                lost = True
                break
        if lost:  # one route error per job; go on with the other jobs
            continue
        if k < n:
            out.append(
                Violation(
                    "job_route",
                    (j.id, str(k)),
                    f"job {j.id!r} never reaches machine {ops[k].machine!r} for operation {k}",
                )
            )
            continue
        if kinds.get(loc) == "machine":
            _close_machine_stay(problem, machine_stays, loc, j.id, arrived, None, ops[first:k])
        elif kinds.get(loc) == "buffer":
            out.append(Violation("job_route", (j.id, loc), f"job {j.id!r} is left in buffer {loc!r}"))
        if problem.return_to_end and loc != j.end:
            out.append(
                Violation("return_to_end", (j.id,), f"job {j.id!r} ends at {loc!r}, not at its end station {j.end!r}")
            )


def _close_machine_stay(
    problem: TransportProblem,
    machine_stays: dict[str, list[Stay]],
    machine: str,
    job: str,
    arrived: int,
    left: int | None,
    here: list[OperationRun],
) -> None:
    """Record when ``machine`` was busy with ``job`` during the stay that just ended;
    ``here``: the operations of that stay (by index, not by time: an earlier stay's
    zero-length operation may start at this stay's arrival)."""
    if not here:
        return
    last_end = max(o.end for o in here)
    if problem.blocking:
        machine_stays.setdefault(machine, []).append((arrived, left if left is not None else last_end, job))
    else:
        first_start = min(o.start for o in here)
        machine_stays.setdefault(machine, []).append((first_start - _setup(problem, machine), last_end, job))


def _check_capacity(
    stays: dict[str, list[Stay]], capacity: dict[str, int | None], what: str, out: list[Violation], instants: bool
) -> None:
    """Stays are half-open ``[from, to)``. ``instants``: a zero-length stay at ``t`` still
    needs a place at ``t`` (machines: the exact models' ``NoOverlap``/disjunctions, where
    it may touch another stay's start or end but not fall inside it); otherwise it takes
    none (buffers: CP-SAT's cumulative ignores zero-size intervals)."""
    for station, items in stays.items():
        cap = capacity.get(station)
        if cap is None:
            continue
        events = []
        for s, f, job in items:
            if f > s:
                events.append((s, 1, job))
                events.append((f, -1, job))
            elif f == s and instants:
                events.append((s, 0, job))
        # at one time: who leaves, then the instants (inside: the stays with s < t < f), then who arrives
        events.sort(key=lambda e: (e[0], e[1]))
        inside: list[str] = []
        for t, delta, job in events:
            if delta >= 0:
                inside.append(job)
                if len(inside) > cap:
                    out.append(
                        Violation(
                            f"{what}_capacity",
                            (station, *inside),
                            f"{what} {station!r} holds {len(inside)} jobs {inside} at time {t} (capacity {cap})",
                        )
                    )
                if delta == 0:
                    inside.pop()
            else:
                inside.remove(job)


def validate_transport(problem: TransportProblem, schedule: Schedule) -> list[Violation]:
    out: list[Violation] = []
    if schedule.assignments:
        out.append(Violation("structure", (), "transport schedules use operations and moves, not assignments"))
    runs = _check_operations(problem, schedule, out)
    stations = {s.id: s for s in problem.stations}
    jobs = {j.id for j in problem.jobs}
    robots = {r.id: r for r in problem.robots}
    machine_stays: dict[str, list[Stay]] = {}
    buffer_stays: dict[str, list[Stay]] = {}

    if not problem.robots:
        if schedule.moves:
            out.append(Violation("structure", (), "this instance has no robots, so its schedule has no moves"))
        _walk_without_robots(problem, runs, out, machine_stays)
    else:
        good_moves: list[Move] = []
        for m in schedule.moves:
            bad = [x for x, known in ((m.robot, m.robot in robots), (m.job, m.job in jobs)) if not known]
            bad += [s for s in (m.origin, m.destination) if s not in stations]
            if bad:
                out.append(
                    Violation(
                        "unknown_id",
                        (m.robot, m.job, *bad),
                        f"move of job {m.job!r} by {m.robot!r} names unknown ids {bad}",
                    )
                )
                continue
            need = problem.loaded_time(m.origin, m.destination)  # the quickest route (docs/kinds.md)
            if m.end - m.start < need:
                out.append(
                    Violation(
                        "loaded_travel",
                        (m.robot, m.job),
                        f"move of job {m.job!r} {m.origin}->{m.destination} by {m.robot!r} takes {m.end - m.start} < {need}",
                    )
                )
            if m.start < 0:
                out.append(Violation("start", (m.robot, m.job), f"move of job {m.job!r} starts before 0"))
            good_moves.append(m)
        by_job: dict[str, list[Move]] = {}
        by_robot: dict[str, list[Move]] = {}
        for m in good_moves:
            by_job.setdefault(m.job, []).append(m)
            by_robot.setdefault(m.robot, []).append(m)
        _walk_with_robots(problem, runs, by_job, out, machine_stays, buffer_stays)
        for rid, items in by_robot.items():
            items.sort(key=lambda m: (m.start, m.end))
            here, free = robots[rid].start, 0
            for m in items:
                empty = problem.empty_time(here, m.origin)  # the quickest empty route
                if m.start < free + empty:
                    out.append(
                        Violation(
                            "robot_travel",
                            (rid, m.job),
                            f"robot {rid!r} picks up {m.job!r} at {m.origin!r} at {m.start} but can be there at {free + empty} at the earliest",
                        )
                    )
                here, free = m.destination, max(free, m.end)
        _check_swaps(problem, by_robot, machine_stays, buffer_stays, out)
        _check_zones(problem, good_moves, out)

    _check_disruptions(problem, schedule, runs, out)
    capacity = {s.id: s.effective_capacity for s in problem.stations}
    _check_capacity(machine_stays, capacity, "machine", out, instants=True)
    _check_capacity(buffer_stays, capacity, "buffer", out, instants=False)
    return out


def _check_disruptions(
    problem: TransportProblem, schedule: Schedule, runs: dict[tuple[str, int], OperationRun], out: list[Violation]
) -> None:
    """Robot failures and machine breakdowns (see :mod:`robosched.problems.transport`)."""
    robots = {r.id for r in problem.robots}
    for m in schedule.moves:
        down = problem.failure_time(m.robot) if m.robot in robots else None
        if down is not None and m.start >= down:
            out.append(
                Violation("failure", (m.robot, m.job),
                          f"robot {m.robot!r} failed at {down} but picks up {m.job!r} at {m.start}")
            )
    if not problem.breakdowns:
        return
    for (job, k), o in runs.items():
        prev = runs.get((job, k - 1))
        stays_on = prev is not None and prev.machine == o.machine and prev.end == o.start
        setup = 0 if stays_on else _setup(problem, o.machine)
        for a, b in problem.downtimes(o.machine):
            if o.start - setup < b and a < o.end and (o.end > o.start or setup > 0):
                out.append(
                    Violation("breakdown", (job, str(k), o.machine),
                              f"operation {k} of job {job!r} is worked on {o.machine!r} over [{o.start - setup}, {o.end}), "
                              f"but the machine is down over [{a}, {b})")
                )


def _check_swaps(
    problem: TransportProblem,
    by_robot: dict[str, list[Move]],
    machine_stays: dict[str, list[Stay]],
    buffer_stays: dict[str, list[Stay]],
    out: list[Violation],
) -> None:
    """A one-gripper robot cannot drop a job at a full station and take another away at the
    same instant: it drops first, so for that instant the station holds both. Half-open
    stays would let that swap through, hence this check."""
    kinds = {s.id: s for s in problem.stations}
    for rid, items in by_robot.items():
        for prev, m in itertools.pairwise(items):
            station = kinds.get(m.origin)
            if prev.destination != m.origin or prev.job == m.job or m.start != prev.end or station is None:
                continue
            if station.kind == "machine" and problem.blocking:
                stays = machine_stays.get(station.id, [])
            elif station.kind == "buffer":
                stays = buffer_stays.get(station.id, [])
            else:
                continue
            cap = station.effective_capacity
            present = {job for s, f, job in stays if s <= m.start < f} | {m.job, prev.job}
            if cap is not None and len(present) > cap:
                out.append(
                    Violation(
                        "robot_swap",
                        (rid, station.id, prev.job, m.job),
                        f"robot {rid!r} drops {prev.job!r} at full {station.id!r} at {m.start} and only then picks up {m.job!r}",
                    )
                )


def _overlapping_moves(moves: list[Move]) -> list[tuple[int, int]]:
    """Indices ``(i, j)``, ``i < j``, of the moves that share time, in double-loop order
    (a sweep over start times, not every pair)."""
    return sorted_pairs(overlapping_index_pairs([m.start for m in moves], [m.end for m in moves]))


def _conflicting_pairs(first: list[Move], second: list[Move], same: bool) -> list[tuple[Move, Move]]:
    """Every ``(a, b)``, ``a`` of ``first`` and ``b`` of ``second``, that overlap in time, in
    the order ``for a in first: for b in second``; ``same``: the two lists are one route's
    moves, so each overlapping pair comes both ways."""
    if same:
        pairs = _overlapping_moves(first)
        both = sorted(pairs + [(j, i) for i, j in pairs])
        return [(first[i], first[j]) for i, j in both]
    joined = first + second
    n = len(first)
    cross = sorted((i, j - n) for i, j in _overlapping_moves(joined) if i < n <= j)
    return [(first[i], second[j]) for i, j in cross]


def _check_zones(problem: TransportProblem, moves: list[Move], out: list[Violation]) -> None:
    for z in problem.zones:
        inside = [m for m in moves if m.origin in z.stations or m.destination in z.stations]
        for i, j in _overlapping_moves(inside):
            a, b = inside[i], inside[j]
            if a.robot != b.robot:
                out.append(
                    Violation(
                        "zone",
                        (z.id, a.robot, b.robot),
                        f"robots {a.robot!r} and {b.robot!r} are in zone {z.id!r} at the same time",
                    )
                )
    for c in problem.move_conflicts:
        first = [m for m in moves if (m.origin, m.destination) == tuple(c.first)]
        second = [m for m in moves if (m.origin, m.destination) == tuple(c.second)]
        for a, b in _conflicting_pairs(first, second, tuple(c.first) == tuple(c.second)):
            if a.robot != b.robot:
                out.append(
                    Violation(
                        "move_conflict",
                        (a.robot, b.robot, a.job, b.job),
                        f"moves {a.origin}->{a.destination} ({a.robot!r}) and {b.origin}->{b.destination} ({b.robot!r}) overlap",
                    )
                )


def transport_metrics(problem: TransportProblem, schedule: Schedule) -> dict[str, float]:
    """The makespan as :mod:`robosched.problems.transport` defines it: the end of the last
    operation or, with robots and ``return_to_end``, of the last delivery of a job to its
    end station, whichever is later. Other moves do not count: without ``return_to_end`` a
    job is done when its last operation ends, even if a robot then carries it to a tray
    (robots' empty drives are never part of it either). Every exact model and heuristic
    minimises this same quantity."""
    ends = [o.end for o in schedule.operations]
    if problem.has_transport and problem.return_to_end:
        end_of = {j.id: j.end for j in problem.jobs}
        ends += [m.end for m in schedule.moves if m.job in end_of and m.destination == end_of[m.job]]
    return {"makespan": max(ends, default=0)}
