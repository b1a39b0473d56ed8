"""Experts at scale for the learned dispatcher: ``dispatch+lns`` schedules of large instances.

Why not CP-SAT: the full model has no schedule on 500-1,000 tasks within a useful time,
and its xl schedules at 2 s were worse than the dispatcher's own. The neighbourhood search
started from the dispatcher's own schedule ends 8-15% below it at 500-1,000 tasks within
tens of seconds, so imitating it teaches the dispatcher the decisions its greedy rollout
gets wrong at the sizes it is used on (a round of expert iteration: the policy's own start,
improved by search, becomes the target).

The cache is :func:`robosched.learning.expert_cache.solved_experts`' (one JSON file per
instance, under ``temporal-lns-PRESET-seedSEED-dtTIME``), so a second training run reuses
them. Unlike the CP-SAT experts, the search is bounded by wall-clock time (its
sub-models by CP-SAT's deterministic time, its rounds by the clock), so the experts of
another machine may differ by a few rounds; the cache pins them.
"""

from __future__ import annotations

from typing import Any

from robosched.generators import rng_for
from robosched.generators import temporal as temporal_generator
from robosched.learning.expert_cache import ExpertCacheError, ExpertRecipe, expert_record, solved_experts
from robosched.learning.temporal.experts import Expert, ExpertGenerationError, _expert

#: the preset and search seconds of the scale experts by default
DEFAULT_PRESET = "xxl-r20"
DEFAULT_TIME = 20.0


def _solve_one(preset: str, seed: int, time_limit: float, index: int) -> dict[str, Any]:
    """Generate instance ``index`` and improve the dispatcher's schedule of it by the search
    for ``time_limit`` seconds; the cache file's content (instances are named ``scale``
    apart from the CP-SAT experts' of the same preset and seed)."""
    from robosched.solve import solve

    problem = temporal_generator.generate_one(preset, rng_for(seed, index), f"{preset}-scale-{index:04d}")
    return expert_record(problem, solve(problem, "dispatch+lns", time_limit=time_limit, seed=0, threads=1))


RECIPE = ExpertRecipe("temporal-lns", _solve_one, _expert, DEFAULT_PRESET, DEFAULT_TIME)


def scale_experts(count: int, **options: Any) -> list[Expert]:
    """``dispatch+lns`` expert schedules of instances ``0..count-1`` of a preset (default
    ``xxl-r20``, 20 s each); ``options`` as :func:`~robosched.learning.temporal.experts.expert_dataset`'s."""
    try:
        return solved_experts(RECIPE, count, **options)
    except ExpertCacheError as exc:
        raise ExpertGenerationError(str(exc)) from None
