"""DBGM at fleet scale: its own event loop (no failures, more than 20 robots) gives
validator-clean schedules, and the sparse numpy scorer equals the network."""

from __future__ import annotations

import numpy as np
import torch

from robosched.generators import rng_for
from robosched.generators.coalition_scale import draw_with_witness
from robosched.learning.coalition import fleet
from robosched.learning.coalition.network import DBGMNet, collate
from robosched.learning.coalition.policy import load_model
from robosched.learning.coalition.rollout import FLEET_OFFER_K, Shared, rollout
from robosched.solve import solve
from robosched.validate import validate


def fleet_problem(seed: int = 0, robots: int = 30, tasks: int = 90, team: int = 3):
    return draw_with_witness(rng_for(seed, 0), robots, tasks, team, f"fleet-{seed}")[0]


def test_fleet_loop_applies_only_where_the_core_has_nothing_more_to_do() -> None:
    p = fleet_problem()
    assert fleet.applies(p, frozenset(), wait=False)
    assert not fleet.applies(p, frozenset({p.tasks[0].id}), wait=False)
    assert not fleet.applies(p, frozenset(), wait=True)
    small = draw_with_witness(rng_for(1, 0), 10, 20, 2, "small")[0]
    assert not fleet.applies(small, frozenset(), wait=False)


def test_fleet_schedules_are_valid_and_sampling_keeps_the_best() -> None:
    for seed in range(3):
        p = fleet_problem(seed)
        r = solve(p, "dbgm", time_limit=30, threads=1, seed=0, samples=2)
        assert r.status.has_schedule and validate(p, r.schedule) == []
        assert r.metrics["rollouts"] == 3 and r.metrics["decisions"] > 0
        greedy = solve(p, "dbgm", time_limit=30, threads=1, seed=0, samples=0)
        assert r.objective <= greedy.objective + 1e-9


def test_fleet_loop_offers_at_most_the_fleet_k_teams_per_task() -> None:
    p = fleet_problem(4)
    model, _ = load_model()
    shared = Shared(p, model)
    out, stats = rollout(p, model, subteams="always", wait=False, shared=shared)
    assert out.schedule is not None and validate(p, out.schedule) == []
    assert stats.pairs_scored <= stats.decisions * len(p.tasks) * FLEET_OFFER_K


def test_sparse_scorer_equals_the_network_on_a_fleet_decision() -> None:
    torch.manual_seed(1)
    net = DBGMNet()
    p = fleet_problem(5)
    shared = Shared(p, net)
    s = shared.static
    x = s.base.copy()
    x[:, 2] = 1.0
    x[:40, 0] = 1.0
    robots = [r.id for r in p.robots]
    pairs = [(s.task_ids[i], (robots[i % len(robots)],)) for i in range(40)]
    d = s.with_pairs(x, 0.0, {}, pairs)
    with torch.no_grad():
        want = net(collate([d])).numpy()
    assert np.allclose(shared.scorer(d, shared.adj), want, atol=1e-5)
