"""Greedy rollout of a Q network: append the best valid (task, robot) pair until done.

Why greedy over *valid* pairs only: the paper's policy is ``argmax_u Q(s, u)``; masking
with the exact STN test of :class:`~robosched.learning.graphs.ScheduleState` means a pair
that would make the STN inconsistent is never taken, so the final earliest-time schedule
always satisfies every constraint. When unscheduled tasks remain but no pair is valid,
the rollout stops and reports the dead end instead of returning an infeasible schedule.

All candidate pairs of a step are scored in one forward pass; torch runs on one thread.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from robosched.learning.graphs import ScheduleState
from robosched.learning.model import RoboGNN, collate
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem


@dataclass(frozen=True)
class RolloutOutcome:
    """The schedule (``None`` on failure), why it failed, and the time it took."""

    schedule: Schedule | None
    makespan: float | None
    steps: int
    seconds: float
    message: str = ""
    inconsistent: bool = False  # the problem's own STN has no solution


def greedy_rollout(problem: TemporalProblem, model: RoboGNN, *, threads: int = 1) -> RolloutOutcome:
    """Build a schedule for ``problem`` with ``model``'s greedy policy."""
    t0 = time.perf_counter()
    state = ScheduleState(problem)
    if not state.consistent:
        cycle = state.stn.negative_cycle() or []
        return RolloutOutcome(
            None, None, 0, time.perf_counter() - t0,
            "the temporal constraints alone are inconsistent: " + "; ".join(cycle), inconsistent=True,
        )
    previous = torch.get_num_threads()
    torch.set_num_threads(max(1, threads))
    was_training = model.training
    model.eval()
    try:
        with torch.inference_mode():
            while not state.done:
                mask = state.valid_mask()
                if not mask.any():
                    left = [state.task_ids[i] for i in np.flatnonzero(state.robot_of < 0)]
                    shown = ", ".join(left[:8]) + (" ..." if len(left) > 8 else "")
                    return RolloutOutcome(
                        None, None, len(state.order), time.perf_counter() - t0,
                        f"gnn rollout reached a dead end after {len(state.order)} of {state.n_tasks} tasks: "
                        f"no (task, robot) pair keeps the STN consistent for {shown}",
                    )
                g = state.graph(mask)
                if len(g.pairs) == 1:
                    best = 0
                else:
                    q = model(collate([g]))
                    best = int(torch.argmax(q).item())
                task, robot = (int(v) for v in g.pairs[best])
                state.commit(task, robot)
    finally:
        torch.set_num_threads(previous)
        model.train(was_training)
    seconds = time.perf_counter() - t0
    schedule = state.schedule(method="gnn")
    return RolloutOutcome(schedule, state.makespan(), len(state.order), seconds)
