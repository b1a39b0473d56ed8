"""CP-SAT expert schedules for DBGM imitation, generated and cached by the shared layer.

Each instance ``index`` of ``preset`` under ``seed`` is generated, solved by CP-SAT with
one worker and a *deterministic* time limit (so the cache is the same on every run), and
stored as one JSON file by :func:`robosched.learning.expert_cache.cached_experts`. A
preset ending in ``-mix`` (e.g. ``6r-18t-mix``) cycles its instances through the
objectives (:func:`~robosched.learning.coalition.objectives.mixed_problem`); every
expert is solved for its own objective, with the other part of the cost as a tie-break
(:func:`~robosched.learning.coalition.objectives.expert_problem`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from robosched.learning.expert_cache import ExpertRecipe, expert_record, solved_experts
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Schedule

DEFAULT_PRESET = "6r-18t"


@dataclass(frozen=True)
class CoalitionExpert:
    problem: CoalitionProblem
    schedule: Schedule
    objective: float
    optimal: bool


def solve_one(preset: str, seed: int, time_limit: float, index: int) -> dict[str, Any]:
    """Instance ``index``, solved by CP-SAT: the cache file's content."""
    from dataclasses import replace

    from robosched.analysis.coalition import objective_value
    from robosched.generators import coalition as gen
    from robosched.generators import rng_for
    from robosched.learning.coalition.objectives import MIX_SUFFIX, expert_problem, mixed_problem
    from robosched.solve import solve

    if preset.endswith(MIX_SUFFIX):
        problem = mixed_problem(preset, seed, index)
    else:
        problem = gen.generate_one(preset, rng_for(seed, index), f"{preset}-{index:04d}")
    result = solve(
        expert_problem(problem), "cpsat", time_limit=4.0 * time_limit, seed=0, threads=1,
        max_deterministic_time=float(time_limit),
    )
    if result.schedule is not None:  # the objective asked, not the tie-broken stand-in's
        result = replace(result, objective=objective_value(problem, result.schedule))
    return expert_record(problem, result)


def expert_dataset(count: int, **options: Any) -> list[CoalitionExpert]:
    """The experts of instances ``0..count-1`` (those CP-SAT found no schedule for skipped).

    ``options`` are those of :func:`~robosched.learning.expert_cache.solved_experts`
    (``seed``, ``cache_dir``, ``preset`` (default ``6r-18t``), ``time_limit`` (default
    2 s), ``workers``, ``cluster``: ``tcp://host:port`` or ``local:N``, ``progress``)."""
    return solved_experts(RECIPE, count, **options)


def _expert(data: dict[str, Any]) -> CoalitionExpert:
    """A solved cache record's expert."""
    return CoalitionExpert(
        CoalitionProblem.from_dict(data["problem"]), Schedule.from_dict(data["schedule"]),
        float(data["objective"]), data["status"] == "optimal",
    )


RECIPE = ExpertRecipe("coalition", solve_one, _expert, DEFAULT_PRESET, 2.0)
