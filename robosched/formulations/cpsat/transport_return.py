"""A lower bound for transport instances with the return trip, from the model without it.

Why: with ``return_to_end`` the CP-SAT model's bound is weak (Bilge-Ulusoy EX14, 60 s,
1 thread: schedule 146, bound 97, although the instance *without* the return trip is
proven at 103 in a second). Every schedule with the return trip, its final deliveries
removed, is a schedule of the instance without it; and each job's delivery ends at least
its shortest loaded trip after its last operation. So the makespan is at least the
optimum of the no-return model whose objective is ``max_j (end_j + shortest return_j)``
("tails"), and CP-SAT's bound on that model is a valid bound for the instance. It sees
the robots' interplay up to the last operations, which the robot-free relaxation does not:
EX14 122 (instead of 97), EX21 108 (92), EX84 177, each proven within 15 s.
"""

from __future__ import annotations

from dataclasses import replace

from robosched.formulations.cpsat import transport as cp
from robosched.formulations.transport_chain import restriction
from robosched.problems.transport import TransportProblem


def return_trip_bound(
    problem: TransportProblem, *, time_limit: float = 5.0, threads: int | None = 1, seed: int = 0
) -> int:
    """A valid makespan bound for ``problem`` (0 when it has no return trip, or when the
    no-return model is a restriction, whose bound would then not be valid)."""
    if not (problem.has_transport and problem.return_to_end):
        return 0
    without = replace(problem, return_to_end=False)
    if restriction(without):
        return 0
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
    return 0 if res.bound is None else int(res.bound)


__all__ = ["return_trip_bound"]
