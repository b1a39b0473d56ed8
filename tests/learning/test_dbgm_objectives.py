"""DBGM and the objective: features that follow it, the experts solved for it, and a
checkpoint that says when it was not trained for the instance's objective."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

from robosched.generators import generate
from robosched.learning.coalition import objectives, policy
from robosched.learning.coalition.network import DBGMNet
from robosched.learning.coalition.state import K_MAX, Static
from robosched.learning.coalition.train import TrainSettings, save
from robosched.solve import solve


def problem(objective: str, weight: float = 0.1):
    return objectives.with_objective(generate("coalition", "6r-18t", 1, seed=3)[0], objective, weight)


def test_team_features_carry_the_objective() -> None:
    seen = []
    for obj, w in (("makespan", 0.1), ("resource_cost", 0.1), ("weighted", 0.1), ("weighted", 2.0)):
        static = Static(problem(obj, w))
        team = (static.problem.robots[0].id,)
        seen.append(static.team_base(team)[K_MAX + 5:].copy())
    assert len({tuple(v) for v in seen}) == 4  # every objective (and weight) reads differently
    assert seen[0][-1] == 0.0 and seen[1][-1] == 1.0 and 0 < seen[2][-1] < seen[3][-1] < 1


def test_mixed_preset_asks_each_objective_of_one_instance() -> None:
    a, b, c = (objectives.mixed_problem("6r-18t-mix", 0, i) for i in range(3))
    assert (a.objective, b.objective, c.objective) == objectives.OBJECTIVES
    assert a.tasks == b.tasks == c.tasks and a.robots == c.robots
    assert c.resource_weight in objectives.MIX_WEIGHTS


def test_expert_stand_in_keeps_the_objective_first() -> None:
    p = problem("resource_cost")
    stand_in = objectives.expert_problem(p)
    assert stand_in.objective == "weighted" and stand_in.resource_weight >= 1000
    assert objectives.expert_problem(problem("weighted", 0.5)).resource_weight == 0.5
    rc = solve(p, "cpsat", time_limit=10, threads=1, seed=0)
    tie = solve(stand_in, "cpsat", time_limit=10, threads=1, seed=0)
    from robosched.analysis.coalition import objective_value

    assert objective_value(p, tie.schedule) == pytest.approx(rc.objective)  # same optimal resource cost


def test_coverage_and_untrained_reason() -> None:
    trained = objectives.coverage([problem("makespan"), problem("weighted", 0.2), problem("weighted", 1.0)])
    assert trained == {"makespan": True, "weighted": [0.2, 1.0]}
    assert objectives.untrained_reason(problem("makespan"), trained) is None
    assert objectives.untrained_reason(problem("weighted", 0.5), trained) is None
    assert "resource_cost" in objectives.untrained_reason(problem("resource_cost"), trained)
    assert "resource_weight 5" in objectives.untrained_reason(problem("weighted", 5.0), trained)
    # an old checkpoint (nothing recorded) was trained on weighted 0.1 only
    assert objectives.untrained_reason(problem("weighted", 0.1), None) is None
    assert objectives.untrained_reason(problem("makespan"), None) is not None


def weighted_only_checkpoint(tmp_path: Path) -> Path:
    torch.manual_seed(0)
    path = tmp_path / "weighted-only.pt"
    s = TrainSettings(epochs=1, extra={"objectives": {"weighted": [0.1, 0.1]}})
    save(path, DBGMNet(), s, [{"epoch": 1, "loss": 1.0}])
    return path


def test_a_checkpoint_not_trained_for_the_objective_says_so(tmp_path: Path) -> None:
    path = weighted_only_checkpoint(tmp_path)
    with pytest.warns(policy.ObjectiveWarning, match="not trained for objective 'resource_cost'"):
        r = solve(problem("resource_cost"), "dbgm", time_limit=10, seed=0, checkpoint=str(path), samples=0)
    assert r.schedule is not None and r.metrics["objective_trained"] is False
    assert "resource_cost" in r.metrics["objective_warning"]
    with warnings.catch_warnings():
        warnings.simplefilter("error", policy.ObjectiveWarning)
        ok = solve(problem("weighted", 0.1), "dbgm", time_limit=10, seed=0, checkpoint=str(path), samples=0)
    assert ok.metrics["objective_trained"] is True and "objective_warning" not in ok.metrics


def test_shipped_checkpoint_is_trained_for_every_objective() -> None:
    _, info = policy.load_model()
    trained = policy.trained_objectives(info)
    assert trained is not None
    for obj in ("makespan", "resource_cost"):
        assert objectives.untrained_reason(problem(obj), trained) is None
    for w in (0.05, 0.1, 0.5, 2.0):
        assert objectives.untrained_reason(problem("weighted", w), trained) is None


def test_the_shipped_policy_schedules_resource_cost_for_its_cost() -> None:
    """Objective-aware: on resource_cost instances the shipped policy's greedy rollout
    spends less excess payload than the same policy told the objective is makespan."""
    from robosched.analysis.coalition import objective_value

    costs = []
    for seed in range(4):
        p = objectives.with_objective(generate("coalition", "6r-18t", 1, seed=100 + seed)[0], "resource_cost")
        told = solve(p, "dbgm", time_limit=10, seed=0, samples=0)
        blind = solve(objectives.with_objective(p, "makespan"), "dbgm", time_limit=10, seed=0, samples=0)
        costs.append((told.objective, objective_value(p, blind.schedule)))
    told_sum, blind_sum = np.sum(costs, axis=0)
    assert told_sum < blind_sum
