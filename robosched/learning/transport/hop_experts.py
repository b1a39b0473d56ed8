"""CP-SAT's schedules of job shops as demonstrations for the hop policy.

Why: self-labelling alone imitates the policy's own best samples, which on the training
job shops ended 3.8% better than the best rule, while CP-SAT schedules a generated 15x15
shop 10-15% better than the best rule in a few seconds on one thread. A schedule becomes
a demonstration by replaying it through the policy's decision points
(:func:`~.hop_rollout.decision_hops`): at each, the hop whose operation starts first in
CP-SAT's schedule. In a shop without robots that replay gives back CP-SAT's makespan or
better (every decision is Giffler and Thompson's, and the replay left-shifts what it can).
Cells with robots are not demonstrated this way: CP-SAT's default model holds no buffer
visits, and matching its moves to the dispatcher's hops is ambiguous; there the rules and
self-labelling teach.
"""

from __future__ import annotations

from robosched.learning.transport.hop_rollout import Chooser, Episode, play
from robosched.problems import Schedule, TransportProblem

#: CP-SAT's seconds per operation for a demonstration (2 s at 10x10, 6 s at 20x15)
SECONDS_PER_OPERATION = 0.02


def demonstrable(problem: TransportProblem) -> bool:
    """Whether CP-SAT's schedule of ``problem`` can be replayed as a demonstration."""
    return not problem.robots and not problem.blocking and not problem.buffers


def schedule_chooser(problem: TransportProblem, schedule: Schedule) -> Chooser:
    """Picks the hop whose operation starts first in ``schedule`` (then the earliest hop)."""
    start = {(r.job, r.operation): r.start for r in schedule.operations}
    n_ops = {j.id: len(j.operations) for j in problem.jobs}
    never = float("inf")

    def choose(_x: object, hops: list) -> int:
        return min(range(len(hops)), key=lambda i: (
            start.get((hops[i].job, n_ops[hops[i].job] - hops[i].ops_left), never), hops[i].start))

    return choose


def expert_episode(problem: TransportProblem, seconds_per_operation: float = SECONDS_PER_OPERATION,
                   seed: int = 0) -> Episode | None:
    """CP-SAT's schedule of ``problem`` (one thread) replayed and recorded; None where
    ``problem`` is not :func:`demonstrable` or CP-SAT found no schedule in its time."""
    if not demonstrable(problem) or seconds_per_operation <= 0:
        return None
    from robosched.solve import solve

    ops = sum(len(j.operations) for j in problem.jobs)
    res = solve(problem, "cpsat", time_limit=max(1.0, seconds_per_operation * ops), threads=1, seed=seed)
    if res.schedule is None:
        return None
    ep = play(problem, schedule_chooser(problem, res.schedule), record=True)
    return ep if ep.makespan is not None else None


__all__ = ["SECONDS_PER_OPERATION", "demonstrable", "expert_episode", "schedule_chooser"]
