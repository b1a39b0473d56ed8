"""The objective as DBGM sees it: input features, the mixed training set, coverage checks.

Why: one checkpoint schedules every coalition objective (``makespan``, ``resource_cost``
and ``weighted`` with any ``resource_weight``). A policy blind to the objective schedules
the same way whatever the instance asks (trained on ``weighted`` 0.1 alone it was about
2x the optimum on ``resource_cost``), so the objective enters the network as features
(:func:`objective_features`, appended to every team's features), the experts are solved
for each objective (:func:`mixed_problem`, :func:`expert_problem`) and a checkpoint
records which objectives it was trained on (:func:`coverage`), so a rollout on another
says so (:func:`untrained_reason`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import replace
from typing import Any

import numpy as np

from robosched.problems.coalition import CoalitionProblem

OBJECTIVES = ("makespan", "resource_cost", "weighted")
#: one-hot of the objective, then its cost share (see :func:`cost_share`)
OBJECTIVE_FEATURES = len(OBJECTIVES) + 1
#: suffix of a training preset whose instances cycle through the objectives (``6r-18t-mix``)
MIX_SUFFIX = "-mix"
#: ``resource_weight`` of the ``weighted`` instances of a ``-mix`` preset
MIX_WEIGHTS = (0.05, 0.1, 0.2, 0.5, 1.0, 2.0)
#: ``resource_weight`` drawn for the held-out set (half of them never seen in training)
HELDOUT_WEIGHTS = (0.05, 0.1, 0.15, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0)
#: what a checkpoint without a record was trained on (the paper's set-up: ``weighted`` 0.1)
LEGACY_COVERAGE: dict[str, Any] = {"weighted": [0.1, 0.1]}
#: lexicographic stand-ins for the experts: the objective first, the other part as tie-break
#: (18 tasks: makespan < 1000 and excess payload < 1000, so the order is strict)
TIE_WEIGHT = {"makespan": 0.001, "resource_cost": 1000.0}


def cost_share(problem: CoalitionProblem) -> float:
    """How much of the objective is excess payload: 0 for ``makespan``, 1 for
    ``resource_cost``, ``w / (1 + w)`` for ``weighted`` with ``resource_weight`` ``w``
    (a bounded scale: 0.1 gives 0.09, 1 gives 0.5, 10 gives 0.91)."""
    if problem.objective == "makespan":
        return 0.0
    if problem.objective == "resource_cost":
        return 1.0
    w = float(problem.resource_weight)
    return w / (1.0 + w)


def objective_features(problem: CoalitionProblem) -> np.ndarray:
    """``[makespan, resource_cost, weighted, cost share]`` (see :func:`cost_share`)."""
    v = np.zeros(OBJECTIVE_FEATURES, dtype=np.float32)
    v[OBJECTIVES.index(problem.objective)] = 1.0
    v[-1] = cost_share(problem)
    return v


def with_objective(problem: CoalitionProblem, objective: str, weight: float | None = None) -> CoalitionProblem:
    """``problem`` asking for ``objective`` (``weight``: its ``resource_weight``, kept if ``None``)."""
    rw = problem.resource_weight if weight is None else weight
    return replace(problem, objective=objective, resource_weight=rw)


def mixed_problem(preset: str, seed: int, index: int) -> CoalitionProblem:
    """Instance ``index`` of a ``-mix`` preset: the base preset's instance ``index // 3``
    under ``seed``, asking for objective ``index % 3`` (the same instance under every
    objective, so the labels differ only by what is asked); ``weighted`` draws its
    ``resource_weight`` from :data:`MIX_WEIGHTS`."""
    from robosched.generators import coalition as gen
    from robosched.generators import rng_for

    base = preset[: -len(MIX_SUFFIX)]
    problem = gen.generate_one(base, rng_for(seed, index // 3), f"{preset}-{index:04d}")
    objective = OBJECTIVES[index % 3]
    weight = MIX_WEIGHTS[int(rng_for(seed + 7919, index).integers(len(MIX_WEIGHTS)))]
    return with_objective(problem, objective, weight if objective == "weighted" else None)


def heldout_problem(preset: str, seed: int, index: int) -> CoalitionProblem:
    """Instance ``index`` of the held-out mixed-objective set: the base ``preset``'s
    instance under ``seed`` with an objective drawn uniformly and, for ``weighted``, a
    ``resource_weight`` from :data:`HELDOUT_WEIGHTS`."""
    from robosched.generators import coalition as gen
    from robosched.generators import rng_for

    problem = gen.generate_one(preset, rng_for(seed, index), f"{preset}-mixed-{index:04d}")
    rng = rng_for(seed + 104729, index)
    objective = OBJECTIVES[int(rng.integers(len(OBJECTIVES)))]
    weight = HELDOUT_WEIGHTS[int(rng.integers(len(HELDOUT_WEIGHTS)))]
    return with_objective(problem, objective, weight if objective == "weighted" else None)


def expert_problem(problem: CoalitionProblem) -> CoalitionProblem:
    """The problem CP-SAT solves for an expert of ``problem``: ``makespan`` and
    ``resource_cost`` as ``weighted`` with :data:`TIE_WEIGHT` (same optimal value of the
    objective asked, the other part least among those optima), so the expert does not
    spend idle time or payload the objective happens not to count; a policy imitates a
    compact schedule far better than an arbitrary one of the same value."""
    weight = TIE_WEIGHT.get(problem.objective)
    return problem if weight is None else with_objective(problem, "weighted", weight)


def coverage(problems: Iterable[CoalitionProblem]) -> dict[str, Any]:
    """The objectives of ``problems``: ``{"makespan": True, "resource_cost": True,
    "weighted": [lowest, highest resource_weight]}`` (keys only for those present)."""
    out: dict[str, Any] = {}
    weights: list[float] = []
    for p in problems:
        if p.objective == "weighted":
            weights.append(float(p.resource_weight))
        else:
            out[p.objective] = True
    if weights:
        out["weighted"] = [min(weights), max(weights)]
    return out


def untrained_reason(problem: CoalitionProblem, trained: dict[str, Any] | None) -> str | None:
    """Why a checkpoint trained on ``trained`` (:func:`coverage`; ``None``: an old
    checkpoint, :data:`LEGACY_COVERAGE`) was not trained for ``problem``'s objective, or
    ``None`` if it was. A ``weighted`` instance counts as covered when its weight lies
    within the trained range (a factor 1.5 either side: the features are smooth in it)."""
    trained = LEGACY_COVERAGE if trained is None else trained
    if problem.objective != "weighted":
        if trained.get(problem.objective):
            return None
        return f"the checkpoint was not trained for objective {problem.objective!r} (trained: {describe(trained)})"
    span = trained.get("weighted")
    w = float(problem.resource_weight)
    if span and span[0] / 1.5 - 1e-12 <= w <= span[1] * 1.5 + 1e-12:
        return None
    return (f"the checkpoint was not trained for objective 'weighted' with resource_weight {w:g} "
            f"(trained: {describe(trained)})")


def describe(trained: dict[str, Any]) -> str:
    """A checkpoint's objectives in words, e.g. ``makespan, weighted 0.05..2``."""
    parts = [k for k in OBJECTIVES if k != "weighted" and trained.get(k)]
    span = trained.get("weighted")
    if span:
        lo, hi = span
        parts.append(f"weighted {lo:g}" if math.isclose(lo, hi) else f"weighted {lo:g}..{hi:g}")
    return ", ".join(parts) or "none recorded"
