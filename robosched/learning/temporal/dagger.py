"""DAgger for the temporal RoboGNN: CP-SAT labels the states the greedy policy reaches.

Why: imitation on expert states never shows the policy the states its own mistakes lead
to, so the greedy rollout compounds its errors, while its single decisions on expert
states look right (see docs/studies/temporal-gnn.md). DAgger (Ross et al., 2011) rolls the current policy out, picks
some of the partial schedules it built, and asks the expert how it would go on *from
there*. The expert is CP-SAT's best completion with the policy's prefix frozen
(:func:`complete_prefix`), hinted with the policy's own completion, so it is never worse
than the policy. Each completion is decomposed from that state on
(:func:`robosched.learning.temporal.experts.decompose` with ``prefix``) and added to the training
set; the network is then retrained on the union.

"Frozen prefix" means exactly what the rollout's appends mean
(:class:`~robosched.learning.temporal.state.ScheduleState`): every prefix task keeps its robot,
each robot's prefix tasks keep their order, and every later task goes after its robot's
last prefix task and after every prefix task close to it. So each completion replays as a
sequence of valid rollout actions.

States can come from instances larger than the imitation's: labelling a state needs no
expert trajectory, only a CP-SAT solve from it, so a DAgger round on medium instances
shows the policy the states it reaches there.

The CP-SAT calls run in worker processes (one per core), each with a *deterministic*
time limit, so the labels are the same on every run; rollouts stay in this process.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem


@dataclass(frozen=True)
class VisitedState:
    """A partial schedule the policy built: its first ``len(prefix)`` appends."""

    problem: TemporalProblem
    prefix: tuple[tuple[int, int], ...]  # (task index, robot index), in append order
    hint: Schedule | None  # the policy's whole schedule (None when its rollout dead-ended)


def visited_states(
    problems: Sequence[TemporalProblem], model: Any, per_instance: int, rng: np.random.Generator
) -> list[VisitedState]:
    """Roll ``model`` out greedily on each problem; up to ``per_instance`` of the partial
    schedules it built, their lengths drawn by ``rng`` from 1 to the last decision with a
    choice left (length 0 is the expert's own first state). A rollout that dead-ended
    gives states too, from the prefix it reached: those are the states imitation never
    showed it."""
    from robosched.learning.temporal.rollout import greedy_rollout

    states: list[VisitedState] = []
    for p in problems:
        out = greedy_rollout(p, model)
        n = len(out.order) - (1 if out.schedule is not None else 0)
        if n < 1:
            continue
        lengths = rng.choice(np.arange(1, n + 1), size=min(per_instance, n), replace=False)
        states += [VisitedState(p, out.order[: int(k)], out.schedule) for k in sorted(lengths)]
    return states


def complete_prefix(
    problem: TemporalProblem,
    prefix: Sequence[tuple[int, int]],
    *,
    hint: Schedule | None = None,
    expert_time: float = 1.0,
    seed: int = 0,
) -> Schedule | None:
    """CP-SAT's best completion of the append-order ``prefix`` within ``expert_time``
    deterministic seconds (one worker), or ``None`` when it finds none."""
    from robosched.formulations.cpsat.temporal import build, solve_model

    m = build(problem)
    tasks, robots = list(problem.task_ids), list(problem.robots)
    conflict = {frozenset(p) for p in problem.conflicting_pairs()}
    placed: list[str] = []
    last: dict[str, str] = {}
    for t_idx, r_idx in prefix:
        t, r = tasks[int(t_idx)], robots[int(r_idx)]
        m.model.add(m.presence[t, r] == 1)
        if r in last:
            m.model.add(m.end[last[r]] <= m.start[t])
        for c in placed:
            if frozenset((c, t)) in conflict:
                m.model.add(m.end[c] <= m.start[t])
        placed.append(t)
        last[r] = t
    done = set(placed)
    for task in problem.tasks:
        if task.id in done:
            continue
        for c in placed:
            if frozenset((c, task.id)) in conflict:
                m.model.add(m.end[c] <= m.start[task.id])
        for r, prev in last.items():
            if r in task.durations:
                m.model.add(m.end[prev] <= m.start[task.id]).only_enforce_if(m.presence[task.id, r])
    if hint is not None:
        m.hint(hint)
    result = solve_model(
        m, time_limit=8.0 * expert_time, seed=seed, threads=1, max_deterministic_time=float(expert_time)
    )
    return result.schedule


def _label(expert_time: float, job: tuple[dict, tuple[tuple[int, int], ...], dict | None]) -> dict | None:
    """Worker: the completion of one state as a schedule dict, or ``None``. The problem
    and the hint travel as dicts (their read-only mappings do not pickle)."""
    problem, prefix, hint = job
    schedule = complete_prefix(
        TemporalProblem.from_dict(problem), prefix, hint=None if hint is None else Schedule.from_dict(hint),
        expert_time=expert_time,
    )
    return None if schedule is None else schedule.to_dict()


def label_states(
    states: Sequence[VisitedState],
    expert_time: float,
    workers: int = 2,
    progress: Callable[[int, int], None] | None = None,
) -> list[tuple[VisitedState, Schedule]]:
    """Each state with CP-SAT's completion (states it found none for are dropped); a
    RuntimeError when every label failed (a broken worker, not a hard state)."""
    from robosched.learning.imitation import label_states as label

    def job(s: VisitedState) -> tuple[dict, tuple[tuple[int, int], ...], dict | None]:
        return s.problem.to_dict(), s.prefix, None if s.hint is None else s.hint.to_dict()

    return label(states, _label, expert_time, workers, progress, job=job)
