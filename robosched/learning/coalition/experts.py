"""CP-SAT expert schedules for DBGM imitation, generated and cached by the shared layer.

Each instance ``index`` of ``preset`` under ``seed`` is generated, solved by CP-SAT with
one worker and a *deterministic* time limit (so the cache is the same on every run), and
stored as one JSON file by :func:`robosched.learning.expert_cache.cached_experts`.
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robosched.learning.expert_cache import cached_experts, expert_record, read_cached
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Schedule

DEFAULT_PRESET = "6r-18t"


@dataclass(frozen=True)
class CoalitionExpert:
    problem: CoalitionProblem
    schedule: Schedule
    objective: float
    optimal: bool


def cache_folder(cache_dir: str | os.PathLike[str], preset: str, seed: int, time_limit: float) -> Path:
    return Path(cache_dir) / f"coalition-{preset}-seed{seed}-dt{time_limit:g}"


def solve_one(preset: str, seed: int, time_limit: float, index: int) -> dict[str, Any]:
    """Instance ``index``, solved by CP-SAT: the cache file's content."""
    from robosched.generators import coalition as gen
    from robosched.generators import rng_for
    from robosched.solve import solve

    problem = gen.generate_one(preset, rng_for(seed, index), f"{preset}-{index:04d}")
    result = solve(
        problem, "cpsat", time_limit=4.0 * time_limit, seed=0, threads=1, max_deterministic_time=float(time_limit)
    )
    return expert_record(problem, result)


def expert_dataset(
    count: int,
    *,
    seed: int = 0,
    cache_dir: str | os.PathLike[str] = ".robosched-cache/experts",
    preset: str = DEFAULT_PRESET,
    time_limit: float = 2.0,
    workers: int = 2,
    cluster: Any = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[CoalitionExpert]:
    """The experts of instances ``0..count-1`` (those CP-SAT found no schedule for skipped).

    ``cluster``: ``tcp://host:port`` or ``local:N`` (see :mod:`robosched.executors`)."""
    from robosched.executors import parse_cluster
    from robosched.problems.common import check_time_limit

    time_limit = check_time_limit(time_limit, "expert_time")
    cluster = parse_cluster(cluster, "cluster")
    paths = cached_experts(
        cache_folder(cache_dir, preset, seed, time_limit), count,
        functools.partial(solve_one, preset, seed, float(time_limit)),
        workers=workers, cluster=cluster, progress=progress,
    )
    out = []
    for p in paths:
        data = read_cached(p)
        if data is None:
            continue
        out.append(
            CoalitionExpert(
                CoalitionProblem.from_dict(data["problem"]), Schedule.from_dict(data["schedule"]),
                float(data["objective"]), data["status"] == "optimal",
            )
        )
    return out
