"""Bounds for transport instances, valid for the instance and not only for the model.

Robot-free relaxation and robots' workload
------------------------------------------
Lower bounds for transport instances: a robot-free relaxation (CP-SAT) and the robots' workload.

Why: where the exact models are restrictions (blocking with buffers, or a free choice to
run consecutive operations on one machine; see :func:`robosched.analysis.transport.restriction`), their
own bounds are not valid for the instance. This relaxation is valid for *every* feasible
schedule: machines stay capacity 1 for set-up + processing (blocking only lengthens their
occupancy), robots are dropped, and between consecutive operations a job needs at least
the quickest way of carrying it (direct, or through any one buffer... or any walk: we use
shortest paths over the loaded matrix), before its set-up; the first operation also waits
for the nearest robot to reach the job. Its best CP-SAT bound is a valid makespan bound.

The return trip
---------------
A lower bound and a first plan for transport instances with the return trip, from the
model without it.

Why: with ``return_to_end`` the CP-SAT model's bound is weak, although the instance
*without* the return trip is often proven at once. Every schedule with the return trip, its final deliveries
removed, is a schedule of the instance without it; and each job's delivery ends at least
its shortest loaded trip after its last operation. So the makespan is at least the
optimum of the no-return model whose objective is ``max_j (end_j + shortest return_j)``
("tails"), and CP-SAT's bound on that model is a valid bound for the instance. It sees
the robots' interplay up to the last operations, which the robot-free relaxation does not
(see docs/studies/transport-exact.md).

The tails model's best schedule is also a plan for everything but the final deliveries:
:func:`hint_without_returns` hints the full model with it, and CP-SAT fills in the return
trips. Why: the quarter of the time the bound costs otherwise costs schedules, and with
the hint the first schedules come much sooner (see docs/studies/transport-exact.md).
"""

from __future__ import annotations

import time
from collections import defaultdict
from collections.abc import Mapping
from dataclasses import dataclass, replace

from ortools.sat.python import cp_model

from robosched.analysis.transport import (
    job_moves,
    merged,
    reach_time,
    restriction,
    shared_machines,
    trivial_lower_bound,
)
from robosched.formulations.cpsat.run import run as run_cpsat
from robosched.formulations.cpsat.transport.model import build
from robosched.formulations.cpsat.transport.solution import add_hint
from robosched.formulations.cpsat.transport.solving import solve_model
from robosched.formulations.cpsat.transport.symmetry import break_robot_symmetry, canonical_robots
from robosched.formulations.cpsat.transport.variables import TransportCpModel
from robosched.problems.schedule import Move, Schedule
from robosched.problems.transport import TransportProblem


def minimise_latest_end(
    m: cp_model.CpModel,
    by_machine: Mapping[str, list[cp_model.IntervalVar]],
    ends: list[cp_model.LinearExprT],
    horizon: int,
) -> cp_model.IntVar:
    """Close a job-shop model: one NoOverlap per machine, and the makespan (the latest of
    the jobs' ``ends``, at most ``horizon``) minimised; returns the makespan variable.

    Why here: the robot-free relaxation ends this way, and so does the textbook model that
    ``benchmarks/transport_classic.py`` holds robosched's model against."""
    for ivs in by_machine.values():
        m.add_no_overlap(ivs)
    makespan = m.new_int_var(0, horizon, "makespan")
    m.add_max_equality(makespan, ends)
    m.minimize(makespan)
    return makespan


def relaxation_bound(
    problem: TransportProblem, *, time_limit: float = 5.0, threads: int | None = 1, seed: int = 0
) -> int:
    """A valid lower bound on the instance's makespan (at least :func:`trivial_lower_bound`).

    CP-SAT runs through :func:`robosched.formulations.cpsat.run.run` (``threads=None``:
    the default thread count; a stop request ends it with the bound so far)."""
    best = trivial_lower_bound(problem)
    m = cp_model.CpModel()
    H = problem.horizon()
    by_machine: dict[str, list[cp_model.IntervalVar]] = defaultdict(list)
    ends = []
    for j, job in enumerate(problem.jobs):
        prev_end = None
        for k, op in enumerate(job.operations):
            s = m.new_int_var(0, H, f"s{j}_{k}")
            lits = {mach: m.new_bool_var(f"x{j}_{k}_{mach}") for mach in op.machines}
            m.add_exactly_one(lits.values())
            may_stay = merged(problem, j, k) or bool(shared_machines(problem, j, k))
            for mach, lit in lits.items():
                setup = 0 if may_stay else problem.station(mach).setup
                by_machine[mach].append(m.new_optional_fixed_size_interval_var(s - setup, op.processing + setup, lit, ""))
                if prev_end is None:
                    lag = 0
                    if problem.has_transport:
                        assert job.start is not None
                        reach = min(reach_time(problem, r.start, job.start) for r in problem.robots)
                        lag = reach + problem.loaded_time(job.start, mach)
                    m.add(s - setup >= lag).only_enforce_if(lit)
                else:
                    prev_ops = job.operations[k - 1].machines
                    lag = min(problem.loaded_time(a, mach) for a in prev_ops) if problem.has_transport else 0
                    if may_stay:
                        lag = 0
                    m.add(s - setup >= prev_end + lag).only_enforce_if(lit)
            prev_end = s + op.processing
        assert prev_end is not None
        if problem.has_transport and problem.return_to_end:
            assert job.end is not None
            ends.append(prev_end + min(problem.loaded_time(a, job.end) for a in job.operations[-1].machines))
        else:
            ends.append(prev_end)
    minimise_latest_end(m, by_machine, ends, H)
    out = run_cpsat(m, time_limit=time_limit, seed=seed, threads=threads, source="transport-relaxation")
    if out.bound is not None:  # CP-SAT's bound on the relaxation, rounded up: still valid
        best = max(best, int(out.bound))
    return best


def relaxation_helps(problem: TransportProblem) -> bool:
    """Whether :func:`instance_lower_bound` can tell the exact CP-SAT model anything.

    Only with robots (the relaxation drops them, so it is a smaller problem whose bound
    comes early) or where the model is a restriction (its own bound is then not valid for
    the instance, and the relaxation's is). Without robots and unrestricted, every
    constraint of the relaxation is implied by the model (same machines, set-ups and
    precedences; blocking only lengthens occupancy), so solving it first repeats the
    model's own work on the instance's clock and never moves the bound (see
    docs/studies/transport-classic.md).
    """
    return problem.has_transport or bool(restriction(problem))


def robot_bound(problem: TransportProblem) -> int:
    """A makespan bound from the robots' workload.

    Each robot works a chain of moves from time 0; before each move it must get to the
    pick-up: from its start, from another move's drop-off (empty travel), or, after the
    same job's previous move, wait for that operation's set-up and processing too. So
    ``R * makespan >= sum(loaded) + min-cost choice of one predecessor per move`` (a move
    precedes at most one move, a robot start at most one): an assignment problem. Robots'
    last moves are followed by their job's remaining set-up + processing (added: the R
    smallest such tails). Valid for every schedule; 0 without robots.
    """
    if not problem.has_transport:
        return 0
    # imported here, after the check: scipy.optimize costs ~0.5 s on a first call, and an
    # instance without robots (a classic job shop) must not pay it on its clock
    import numpy as np
    from scipy.optimize import linear_sum_assignment

    specs = [s for ss in job_moves(problem) for s in ss]
    n, R = len(specs), len(problem.robots)
    big = 10**9

    def remaining(s) -> int:  # set-up + processing still due on the job after this drop-off
        if s.dest_op is None:
            return 0
        ops = problem.jobs[s.job].operations
        tot = 0
        for k in range(s.dest_op, len(ops)):
            setup = 0 if merged(problem, s.job, k) else min(problem.station(mm).setup for mm in ops[k].machines)
            tot += setup + ops[k].processing
        return tot

    # rows: predecessors (n moves, then R robot starts); columns: successors (n moves,
    # then R "end of a robot's chain" slots). A perfect assignment is a set of robot
    # chains (plus, as the relaxation, cycles among moves).
    cost = np.full((n + R, n + R), big, dtype=np.int64)
    for b, sb in enumerate(specs):
        for a, sa in enumerate(specs):
            if a == b or (sa.job == sb.job and sb.index <= sa.index):
                continue
            gap = min(problem.empty_time(x, y) for x in sa.destinations for y in sb.origins)
            if sa.job == sb.job and sb.origin_op is not None and sa.dest_op == sb.origin_op:
                op = problem.jobs[sa.job].operations[sb.origin_op]
                setup = 0 if merged(problem, sa.job, sa.dest_op) else min(problem.station(mm).setup for mm in op.machines)
                gap = max(gap, setup + op.processing)
            cost[a, b] = gap
        for r, robot in enumerate(problem.robots):
            cost[n + r, b] = min(problem.empty_time(robot.start, y) for y in sb.origins)
    cost[:, n:] = 0  # any move may end a chain; an unused robot's start goes straight to an end
    rows, cols = linear_sum_assignment(cost)
    gaps = int(cost[rows, cols].sum())
    if gaps >= big:
        return 0
    loaded = sum(min(problem.loaded_time(x, y) for x in s.origins for y in s.destinations) for s in specs)
    tails = sorted(remaining(s) for s in specs)[:R]
    return -(-(loaded + gaps + sum(tails)) // R)


def instance_lower_bound(
    problem: TransportProblem, *, time_limit: float = 2.0, threads: int | None = 1, seed: int = 0
) -> int:
    """The best of the machine-side relaxation and the robot-workload bound (both valid)."""
    return max(relaxation_bound(problem, time_limit=time_limit, threads=threads, seed=seed), robot_bound(problem))


@dataclass(frozen=True)
class TailsRelaxation:
    """CP-SAT's bound on the tails model (0 when there is none) and its best schedule, a
    schedule of the instance *without* the return trip (``None`` when it found none)."""

    bound: int
    schedule: Schedule | None


def tails_relaxation(
    problem: TransportProblem,
    *,
    time_limit: float = 5.0,
    threads: int | None = 1,
    seed: int = 0,
    deliveries: bool = True,
) -> TailsRelaxation:
    """Solve the tails model of ``problem`` (see the module doc). The bound is valid for
    ``problem``; it is 0 when ``problem`` has no return trip, or when the no-return model
    is a restriction (its bound would then not be valid).

    ``deliveries`` (default): in the time the plain tails model leaves, solve it again
    with each final delivery as an interval on one of the robots (its shortest loaded
    trip, after the job's last operation, never overlapping that robot's other moves),
    floored at the plain bound and hinted with its plan. Still a relaxation (the empty
    drives to and from the deliveries are left out), and it sees that two robots carry
    all of them, which raises the bound on most open return-trip instances. It proves more
    slowly, hence plain first, so the plain bound is never lost (see
    docs/studies/transport-exact.md)."""
    if not (problem.has_transport and problem.return_to_end):
        return TailsRelaxation(0, None)
    without = replace(problem, return_to_end=False)
    if restriction(without):
        return TailsRelaxation(0, None)
    t0 = time.perf_counter()
    plain = _solve_tails(problem, without, time_limit=time_limit, threads=threads, seed=seed)
    left = time_limit - (time.perf_counter() - t0)
    if not deliveries or left < 0.5:
        return plain
    strong = _solve_tails(problem, without, time_limit=left, threads=threads, seed=seed, floor=plain.bound,
                          hint=plain.schedule, deliveries=True)
    return TailsRelaxation(max(plain.bound, strong.bound), strong.schedule or plain.schedule)


def _solve_tails(
    problem: TransportProblem,
    without: TransportProblem,
    *,
    time_limit: float,
    threads: int | None,
    seed: int,
    floor: int = 0,
    hint: Schedule | None = None,
    deliveries: bool = False,
) -> TailsRelaxation:
    """The no-return model ``without`` minimising ``max_j (end_j + return_j)``; with
    ``deliveries``, each return an interval on one robot (see :func:`tails_relaxation`)."""
    cm = build(without)
    break_robot_symmetry(cm)  # a relaxation of the instance: its symmetry holds here too
    m = cm.model
    ends = []
    robots = range(len(problem.robots))
    carried: dict[int, list[object]] = {r: [] for r in robots}
    for j, job in enumerate(without.jobs):
        assert job.end is not None
        last = len(job.operations) - 1
        trip = min(problem.loaded_time(mach, job.end) for mach in job.operations[last].machines)
        done = cm.start[(j, last)] + job.operations[last].processing
        if not deliveries:
            ends.append(done + trip)
            continue
        pick = m.new_int_var(0, 2 * cm.horizon, f"delivery_{j}")
        m.add(pick >= done)
        lits = [m.new_bool_var(f"delivery_{j}_by_{r}") for r in robots]
        m.add_exactly_one(lits)
        for r, lit in zip(robots, lits):
            carried[r].append(m.new_optional_fixed_size_interval_var(pick, trip, lit, f"delivery_{j}_{r}"))
        ends.append(pick + trip)
    if deliveries:
        for r in robots:
            m.add_no_overlap([cm.robot_interval[sl.key][r] for sl in cm.slots] + carried[r])
    worst = m.new_int_var(0, 2 * cm.horizon, "tail_makespan")
    m.add_max_equality(worst, ends)
    if floor:
        m.add(worst >= floor)
    m.minimize(worst)
    if hint is not None:
        add_hint(cm, canonical_robots(cm, hint))
    res = solve_model(cm, time_limit=time_limit, seed=seed, threads=threads)
    return TailsRelaxation(0 if res.bound is None else int(res.bound), res.schedule)


def return_trip_bound(
    problem: TransportProblem, *, time_limit: float = 5.0, threads: int | None = 1, seed: int = 0
) -> int:
    """A valid makespan bound for ``problem``: :func:`tails_relaxation`'s."""
    return tails_relaxation(problem, time_limit=time_limit, threads=threads, seed=seed).bound


def hint_without_returns(cm: TransportCpModel, schedule: Schedule) -> int:
    """Hint ``cm`` (a model with the return trip, built without buffer visits) with
    ``schedule``, a schedule of the same instance without it: every operation's start and
    machine, every move's times and robot but the final deliveries, which CP-SAT chooses.
    A partial hint, so CP-SAT repairs what does not fit. Returns the number of values
    hinted (0: nothing usable, e.g. a job id the model does not have)."""
    p = cm.problem
    jidx = {job.id: j for j, job in enumerate(p.jobs)}
    ridx = {r.id: i for i, r in enumerate(p.robots)}
    hints: list[tuple[object, int]] = []
    for run in schedule.operations:
        key = (jidx.get(run.job, -1), run.operation)
        if key not in cm.start or run.machine not in cm.assign[key]:
            return 0
        hints.append((cm.start[key], run.start))
        hints += [(lit, int(mach == run.machine)) for mach, lit in cm.assign[key].items()]
    per_job: dict[int, list[Move]] = defaultdict(list)
    for mv in schedule.moves:
        per_job[jidx.get(mv.job, -1)].append(mv)
    for j, moves in per_job.items():
        # the k-th move of a job is the k-th of its chain (the chain without the return
        # trip is the one with it, less the final delivery)
        chain = cm.moves[j] if 0 <= j < len(cm.moves) else []
        if len(moves) >= len(chain):
            return 0
        for spec, mv in zip(chain, sorted(moves, key=lambda m: (m.start, m.end))):
            slot = (*spec.key, 0, "")
            if slot not in cm.carrier or mv.robot not in ridx:
                return 0
            hints += [(cm.pickup[spec.key], mv.start), (cm.dropoff[spec.key], mv.end)]
            hints += [(lit, int(r == ridx[mv.robot])) for r, lit in cm.carrier[slot].items()]
    cm.model.clear_hints()
    for var, value in hints:
        cm.model.add_hint(var, value)
    return len(hints)


__all__ = [
    "TailsRelaxation",
    "hint_without_returns",
    "instance_lower_bound",
    "relaxation_bound",
    "relaxation_helps",
    "return_trip_bound",
    "robot_bound",
    "tails_relaxation",
]
