"""Lower bounds for transport instances: a robot-free relaxation (CP-SAT) and the robots' workload.

Why: where the exact models are restrictions (blocking with buffers, or a free choice to
run consecutive operations on one machine; see :func:`transport_chain.restriction`), their
own bounds are not valid for the instance. This relaxation is valid for *every* feasible
schedule: machines stay capacity 1 for set-up + processing (blocking only lengthens their
occupancy), robots are dropped, and between consecutive operations a job needs at least
the quickest way of carrying it (direct, or through any one buffer... or any walk: we use
shortest paths over the loaded matrix), before its set-up; the first operation also waits
for the nearest robot to reach the job. Its best CP-SAT bound is a valid makespan bound.
"""

from __future__ import annotations

from collections import defaultdict

from ortools.sat.python import cp_model

from robosched.formulations.cpsat.run import run
from robosched.formulations.transport_chain import job_moves, merged, restriction, shared_machines, trivial_lower_bound
from robosched.problems.transport import TransportProblem


def _shortest(problem: TransportProblem) -> dict[tuple[str, str], int]:
    """All-pairs shortest loaded travel (Floyd-Warshall): any walk a job may take."""
    ids = [s.id for s in problem.stations]
    d = {(a, b): problem.loaded_time(a, b) for a in ids for b in ids}
    for k in ids:
        for a in ids:
            for b in ids:
                if d[(a, k)] + d[(k, b)] < d[(a, b)]:
                    d[(a, b)] = d[(a, k)] + d[(k, b)]
    return d


def relaxation_bound(
    problem: TransportProblem, *, time_limit: float = 5.0, threads: int | None = 1, seed: int = 0
) -> int:
    """A valid lower bound on the instance's makespan (at least :func:`trivial_lower_bound`).

    CP-SAT runs through :func:`robosched.formulations.cpsat.run.run` (``threads=None``:
    the default thread count; a stop request ends it with the bound so far)."""
    best = trivial_lower_bound(problem)
    m = cp_model.CpModel()
    H = problem.horizon()
    sp = _shortest(problem) if problem.has_transport else {}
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
                        reach = min(problem.empty_time(r.start, job.start) for r in problem.robots)
                        lag = reach + sp[(job.start, mach)]
                    m.add(s - setup >= lag).only_enforce_if(lit)
                else:
                    prev_ops = job.operations[k - 1].machines
                    lag = min(sp[(a, mach)] for a in prev_ops) if problem.has_transport else 0
                    if may_stay:
                        lag = 0
                    m.add(s - setup >= prev_end + lag).only_enforce_if(lit)
            prev_end = s + op.processing
        assert prev_end is not None
        if problem.has_transport and problem.return_to_end:
            assert job.end is not None
            ends.append(prev_end + min(sp[(a, job.end)] for a in job.operations[-1].machines))
        else:
            ends.append(prev_end)
    for ivs in by_machine.values():
        m.add_no_overlap(ivs)
    mk = m.new_int_var(0, H, "makespan")
    m.add_max_equality(mk, ends)
    m.minimize(mk)
    out = run(m, time_limit=time_limit, seed=seed, threads=threads, source="transport-relaxation")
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
    model's own work on the instance's clock: on ft10 it spent 2 s of a 30 s budget and
    never moved the bound.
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


__all__ = ["instance_lower_bound", "relaxation_bound", "relaxation_helps", "robot_bound"]
