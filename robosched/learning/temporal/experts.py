"""Expert schedules for imitation: CP-SAT on generated small instances, cached on disk.

Why a cache: CP-SAT is the expensive part of training; each instance's expert solution is
written to its own JSON file (problem, status, schedule), so an interrupted run resumes
and a second training run with other settings reuses the same experts. Instances are
solved in parallel processes, or on a Dask cluster, by the shared cache of
:func:`robosched.learning.expert_cache.cached_experts` (only the driver writes cache files);
CP-SAT runs with one worker and a *deterministic* time limit, so the experts (and hence
training) are the same on every run with the same seed.

:func:`decompose` turns one expert schedule into the state-action pairs of the policy's
own generation process: tasks sorted by start time are appended one by one with
:class:`~robosched.learning.temporal.state.ScheduleState`; each step records the state graph,
the expert's (task, robot) among the valid pairs, and the discounted return
``R_t = sum_k gamma^k r_{t+k}`` with ``r = -(increase of the partial makespan) / unit``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from robosched.generators import rng_for
from robosched.generators import temporal as temporal_generator
from robosched.learning.expert_cache import ExpertCacheError, ExpertRecipe, expert_record, read_cached, solved_experts
from robosched.learning.temporal.state import ScheduleState, StateGraph
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem

DEFAULT_PRESET = "small"  # 16-20 tasks, 2-5 robots: the paper's training size


@dataclass(frozen=True)
class Expert:
    problem: TemporalProblem
    schedule: Schedule
    makespan: float
    optimal: bool


@dataclass(frozen=True)
class Sample:
    """One state-action pair: the state, the expert's row in ``graph.pairs``, the return."""

    graph: StateGraph
    expert: int
    ret: float
    #: rows of ``graph.pairs`` interchangeable with the expert's (the expert included):
    #: the expert schedule's other tasks that start at the same time. Appending any of
    #: them next gives the same schedule (same-start tasks are on different robots and
    #: not close, so the appends add the same constraints in any order), so none of them
    #: is a wrong alternative. Empty: the expert's row alone.
    equivalent: tuple[int, ...] = ()


def _solve_one(preset: str, seed: int, time_limit: float, index: int) -> dict[str, Any]:
    """Generate instance ``index`` and solve it with CP-SAT; the cache file's content.

    Runs where the engine puts it (a local process or a cluster worker); only the
    instance's recipe (preset, seed, index) travels, and only the driver writes files."""
    from robosched.formulations.cpsat.temporal import solve
    from robosched.settings import SolveSettings

    problem = temporal_generator.generate_one(preset, rng_for(seed, index), f"{preset}-{index:04d}")
    result = solve(
        problem,
        SolveSettings(time_limit=4.0 * time_limit, seed=0, threads=1),  # a safety net: the deterministic limit decides
        max_deterministic_time=float(time_limit),
    )
    return expert_record(problem, result)


def expert_dataset(count: int, **options: Any) -> list[Expert]:
    """CP-SAT expert schedules for instances ``0..count-1`` of a preset under a seed.

    ``options`` are those of :func:`~robosched.learning.expert_cache.solved_experts`
    (``seed``, ``cache_dir``, ``preset`` (default ``small``), ``time_limit`` (default 5 s),
    ``workers``, ``cluster``, ``progress``). Instances CP-SAT finds infeasible (or without
    a schedule in time) are skipped. An instance whose worker died (or that the cluster
    gave up on) is not cached: :class:`ExpertGenerationError` after the others are done,
    and the next run retries it.
    """
    try:
        return solved_experts(RECIPE, count, **options)
    except ExpertCacheError as exc:
        raise ExpertGenerationError(str(exc)) from None


class ExpertGenerationError(ExpertCacheError):
    """Some expert instances could not be solved (their worker died); retried next run."""


def load_expert(path: str | os.PathLike[str]) -> Expert | None:
    """The cached expert of ``path``; ``None`` when CP-SAT found no schedule."""
    data = read_cached(path)
    return None if data is None else _expert(data)


def _expert(data: dict[str, Any]) -> Expert:
    """A solved cache record's expert."""
    return Expert(
        problem=TemporalProblem.from_dict(data["problem"]),
        schedule=Schedule.from_dict(data["schedule"]),
        makespan=float(data["objective"]),
        optimal=data["status"] == "optimal",
    )


RECIPE = ExpertRecipe("temporal", _solve_one, _expert, DEFAULT_PRESET, 5.0)


def decompose(
    problem: TemporalProblem,
    schedule: Schedule,
    gamma: float = 0.99,
    *,
    prefix: Sequence[tuple[int, int]] = (),
    strict: bool = True,
    keep: int | None = None,
) -> list[Sample]:
    """The expert's state-action pairs, by start time, with discounted returns.

    ``prefix``: (task index, robot index) pairs appended first, without samples: the
    state a DAgger round labelled (``schedule`` then completes it; its rows for the
    prefix's tasks are skipped). The rewards start from the prefix's makespan.

    Raises ``ValueError`` if an expert step is not a valid action of the rollout (it would
    mean the rollout's rules exclude a feasible schedule, which they must not); with
    ``strict=False`` no sample at all is returned then (a DAgger label that the rollout
    cannot replay is dropped: the returns of a cut trajectory would be wrong).
    ``keep``: only the first ``keep`` samples (their returns still count the whole
    schedule); the states right after a DAgger prefix are the ones imitation lacks, later
    ones are expert states again. Their graphs are not even built.
    """
    state = ScheduleState(problem)
    for t, r in prefix:
        state.commit(int(t), int(r))
    pos = {t: i for i, t in enumerate(state.task_ids)}
    rpos = {r: j for j, r in enumerate(state.robots)}
    done = {int(t) for t, _ in prefix}
    rows = sorted(
        (a for a in schedule.assignments if pos[a.task] not in done), key=lambda a: (a.start, a.end, pos[a.task])
    )
    graphs: list[StateGraph] = []
    chosen: list[int] = []
    ties: list[tuple[int, ...]] = []
    rewards: list[float] = []
    ms = state.makespan()
    for i, a in enumerate(rows):
        t, r = pos[a.task], rpos[a.robots[0]]
        mask = state.valid_mask()
        if not mask[t, r]:
            if not strict:
                return []  # a cut trajectory would give its states wrong returns
            raise ValueError(f"expert step ({a.task}, {a.robots[0]}) of {problem.name} is not a valid rollout action")
        if keep is None or len(graphs) < keep:
            g = state.graph(mask)
            graphs.append(g)
            chosen.append(int(np.flatnonzero((g.pairs[:, 0] == t) & (g.pairs[:, 1] == r))[0]))
            same = [(pos[b.task], rpos[b.robots[0]]) for b in rows[i:] if b.start == a.start]
            ties.append(tuple(
                int(k) for tt, rr in same if mask[tt, rr]
                for k in np.flatnonzero((g.pairs[:, 0] == tt) & (g.pairs[:, 1] == rr))
            ))
        state.commit(t, r)
        new_ms = state.makespan()
        rewards.append(-(new_ms - ms) / state.unit)
        ms = new_ms
    returns = np.zeros(len(rewards))
    acc = 0.0
    for i in range(len(rewards) - 1, -1, -1):
        acc = rewards[i] + gamma * acc
        returns[i] = acc
    return [Sample(g, k, float(R), e if len(e) > 1 else ()) for g, k, R, e in zip(graphs, chosen, returns, ties)]
