"""DAgger for DBGM: the expert labels the states the learned policy itself reaches.

Imitation on expert states alone never shows the policy the states its own mistakes lead
to, so a greedy rollout compounds its errors, though each decision looks right on expert
states (see docs/studies/dbgm.md). DAgger
(Ross et al., 2011) closes that gap: roll the current policy out on the training
instances, pick some of the decision times it visited, and ask the expert what it would
do *from there*: CP-SAT's best completion with the policy's prefix frozen
(:func:`robosched.formulations.coalition_adapt.continue_plan`, hinted with the policy's
own completion, so it is never worse than the policy). Each completion is decomposed from
that time on (:func:`~robosched.learning.coalition.train.decompose` with ``prefix``) and
the samples are added to the training set; the network is then retrained on the union.

The CP-SAT calls run in worker processes (one per core), each with a *deterministic*
time limit, so the labels are the same on every run; rollouts stay in this process.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robosched.learning.coalition.experts import CoalitionExpert
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Schedule


@dataclass(frozen=True)
class State:
    """A decision time the policy reached: its prefix (rows started before ``time``)."""

    problem: CoalitionProblem
    policy_schedule: Schedule  # the policy's whole schedule (the prefix and the hint)
    time: int

    @property
    def frozen(self) -> dict[str, tuple[tuple[str, ...], int]]:
        return {a.task: (tuple(a.robots), int(a.start)) for a in self.policy_schedule.assignments if a.start < self.time}


def visited_states(
    experts: Sequence[CoalitionExpert], model: Any, per_instance: int, rng: np.random.Generator
) -> list[State]:
    """Roll ``model`` out on each expert's problem; up to ``per_instance`` of the decision
    times it visited (after the first, where the expert's own state already is), drawn
    by ``rng``."""
    from robosched.learning.coalition.rollout import rollout

    states: list[State] = []
    for e in experts:
        out, stats = rollout(e.problem, model)
        if out.schedule is None:
            continue
        times = sorted({int(t) for t in stats.times if t > 0})
        pick = rng.choice(len(times), size=min(per_instance, len(times)), replace=False) if times else []
        states += [State(e.problem, out.schedule, times[k]) for k in sorted(pick)]
    return states


def _label(expert_time: float, state: State) -> dict | None:
    """Worker: CP-SAT's completion of ``state`` (a schedule dict), or ``None``."""
    from robosched.formulations.coalition_adapt import continue_plan
    from robosched.learning.coalition.objectives import expert_problem

    result = continue_plan(  # tie-broken like the experts (compact completions to imitate)
        expert_problem(state.problem), state.frozen, state.time, hint=state.policy_schedule,
        time_limit=8.0 * expert_time, threads=1, seed=0, max_deterministic_time=float(expert_time),
    )
    return None if result.schedule is None else result.schedule.to_dict()


def label_states(
    states: Sequence[State], expert_time: float, workers: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> list[tuple[State, Schedule]]:
    """Each state with CP-SAT's completion (states it found none for are dropped); a
    RuntimeError when every label failed (a broken worker, not a hard state)."""
    from robosched.learning.imitation import label_states as label

    return label(states, _label, expert_time, workers, progress)
