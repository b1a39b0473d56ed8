"""A lower bound and a first plan for transport instances with the return trip, from the
model without it.

Why: with ``return_to_end`` the CP-SAT model's bound is weak (Bilge-Ulusoy EX14, 60 s,
1 thread: schedule 146, bound 97, although the instance *without* the return trip is
proven at 103 in a second). Every schedule with the return trip, its final deliveries
removed, is a schedule of the instance without it; and each job's delivery ends at least
its shortest loaded trip after its last operation. So the makespan is at least the
optimum of the no-return model whose objective is ``max_j (end_j + shortest return_j)``
("tails"), and CP-SAT's bound on that model is a valid bound for the instance. It sees
the robots' interplay up to the last operations, which the robot-free relaxation does not:
EX14 122 (instead of 97), EX21 108 (92), EX84 177, each proven within 15 s.

The tails model's best schedule is also a plan for everything but the final deliveries:
:func:`hint_without_returns` hints the full model with it, and CP-SAT fills in the return
trips. Why: the quarter of the time the bound costs otherwise costs schedules (issue 12:
EX71 159 against 142 without the bound); with the hint, EX21's first schedules come in
0.4 s instead of 8 s (benchmarks/README.md).
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, replace

from robosched.formulations.cpsat import transport as cp
from robosched.formulations.transport_chain import restriction
from robosched.problems.schedule import Move, Schedule
from robosched.problems.transport import TransportProblem


@dataclass(frozen=True)
class TailsRelaxation:
    """CP-SAT's bound on the tails model (0 when there is none) and its best schedule, a
    schedule of the instance *without* the return trip (``None`` when it found none)."""

    bound: int
    schedule: Schedule | None


def tails_relaxation(
    problem: TransportProblem, *, time_limit: float = 5.0, threads: int | None = 1, seed: int = 0
) -> TailsRelaxation:
    """Solve the tails model of ``problem`` (see the module doc). The bound is valid for
    ``problem``; it is 0 when ``problem`` has no return trip, or when the no-return model
    is a restriction (its bound would then not be valid)."""
    if not (problem.has_transport and problem.return_to_end):
        return TailsRelaxation(0, None)
    without = replace(problem, return_to_end=False)
    if restriction(without):
        return TailsRelaxation(0, None)
    cm = cp.build(without)
    tails = []
    for j, job in enumerate(without.jobs):
        assert job.end is not None
        last = len(job.operations) - 1
        trip = min(problem.loaded_time(m, job.end) for m in job.operations[last].machines)
        tails.append(cm.start[(j, last)] + job.operations[last].processing + trip)
    worst = cm.model.new_int_var(0, 2 * cm.horizon, "tail_makespan")
    cm.model.add_max_equality(worst, tails)
    cm.model.minimize(worst)
    res = cp.solve_model(cm, time_limit=time_limit, seed=seed, threads=threads)
    return TailsRelaxation(0 if res.bound is None else int(res.bound), res.schedule)


def return_trip_bound(
    problem: TransportProblem, *, time_limit: float = 5.0, threads: int | None = 1, seed: int = 0
) -> int:
    """A valid makespan bound for ``problem``: :func:`tails_relaxation`'s."""
    return tails_relaxation(problem, time_limit=time_limit, threads=threads, seed=seed).bound


def hint_without_returns(cm: cp.TransportCpModel, schedule: Schedule) -> int:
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


__all__ = ["TailsRelaxation", "hint_without_returns", "return_trip_bound", "tails_relaxation"]
