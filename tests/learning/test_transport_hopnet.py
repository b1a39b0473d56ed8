"""The size-agnostic hop policy: its env, features, network, methods and training."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

from robosched.errors import InputError
from robosched.generators import generate
from robosched.heuristics.transport_dispatch import Dispatcher, dispatch
from robosched.heuristics.transport_priority import RULES
from robosched.importers.jssp import read_jssp
from robosched.io import load_problem
from robosched.learning.transport.hop_env import HopEnv, hop_bound
from robosched.learning.transport.hop_features import N_FEATURES, HopFeatures
from robosched.learning.transport.hop_network import (
    DEFAULT_CHECKPOINT,
    HopNet,
    load_checkpoint,
    model_from_checkpoint,
    save,
)
from robosched.learning.transport.hop_rollout import decision_hops, play, rule_chooser
from robosched.learning.transport.hop_train import HopSettings, random_jobshop, train
from robosched.solve import solve
from robosched.validate import makespan, validate

FIXED = "instances/transport/ifac-fixed.json"
TA01 = "instances/transport/taillard/ta01.txt"


def problems() -> list:
    return [
        load_problem(FIXED),
        *generate("transport", "bilge-ulusoy-random", 2, seed=4),
        random_jobshop(6, 4, np.random.default_rng(1), "js"),
    ]


def test_check_env_passes_with_a_graph_observation() -> None:
    check_env(HopEnv(load_problem(FIXED)), skip_render_check=True)
    check_env(HopEnv(random_jobshop(5, 3, np.random.default_rng(0), "js")), skip_render_check=True)
    check_env(HopEnv(preset="tiny"), skip_render_check=True)


def test_env_episode_is_a_valid_schedule_and_its_return_is_the_makespan() -> None:
    p = load_problem(FIXED)
    env = HopEnv(p)
    obs, info = env.reset(seed=0)
    total, done = 0.0, False
    while not done:
        assert obs.nodes.shape == (info["hops"], N_FEATURES)
        assert info["action_mask"].sum() == info["hops"] and env.action_space.n >= info["hops"]
        obs, r, term, trunc, info = env.step(info["hops"] - 1)
        total += r
        done = term or trunc
    assert env.solved() and not validate(p, env.schedule())
    assert total == pytest.approx(-makespan(p, env.schedule()) / env.features.P)


def test_env_illegal_action_is_penalised_and_changes_nothing() -> None:
    env = HopEnv(load_problem(FIXED))
    _, info = env.reset()
    before = len(env.state.moves)
    _, r, term, _, _ = env.step(env.action_space.n - 1 if info["hops"] < env.action_space.n else 0)
    assert (r < 0 and len(env.state.moves) == before and not term) or info["hops"] == env.action_space.n


@pytest.mark.parametrize("rule", ["mwkr", "spt", "mor"])
@pytest.mark.parametrize("scheme", ["active", "non-delay"])
def test_rule_replayed_through_the_hop_driver_is_the_rule_in_a_cell(rule: str, scheme: str) -> None:
    """One core: with robots, a rule's picks among the hop candidates give the rule's own schedule."""
    for p in problems():
        if not p.robots:
            continue
        ep = play(p, rule_chooser(RULES[rule], scheme))
        assert ep.makespan == makespan(p, Dispatcher(p).run(RULES[rule], scheme).schedule)


def test_a_shop_without_robots_decides_on_giffler_thompsons_conflict_set() -> None:
    """Without robots the candidates are the active hops to the machine of the hop that
    finishes first, each able to start before that finish; with robots, the whole active set."""
    for p in problems():
        d = Dispatcher(p)
        st = d.start()
        while not d.done(st):
            active = d.legal_hops(st, "active")
            hops = decision_hops(d, st)
            assert hops and all(h in active for h in hops)
            if p.robots:
                assert hops == active
            else:
                first = min(active, key=lambda h: h.finish)
                assert {h.dest for h in hops} == {first.dest}
                assert all(h.start < first.finish or h.start == first.start for h in hops)
                assert [h for h in active if h.dest == first.dest] == hops
            d.apply(st, hops[-1])


def test_cpsat_demonstration_replays_to_cpsat_makespan_or_better() -> None:
    """A job shop's CP-SAT schedule, replayed through the decision points, loses nothing."""
    from robosched.learning.transport.hop_experts import demonstrable, expert_episode

    p = random_jobshop(6, 4, np.random.default_rng(5), "js")
    ep = expert_episode(p, 0.05)
    assert ep is not None and ep.states and len(ep.states) == len(ep.choices)
    assert ep.makespan <= solve(p, "cpsat", time_limit=5, threads=1).objective
    assert not validate(p, ep.schedule)
    cell = load_problem(FIXED)
    assert not demonstrable(cell) and expert_episode(cell) is None


def test_features_are_finite_relative_and_size_free() -> None:
    """The same shop scaled in time gives the same rows (features are relative)."""
    p = random_jobshop(5, 4, np.random.default_rng(2), "a")
    from dataclasses import replace

    q = replace(p, jobs=tuple(replace(j, operations=tuple(replace(o, processing=3 * o.processing)
                                                        for o in j.operations)) for j in p.jobs))
    rows = []
    for inst in (p, q):
        d = Dispatcher(inst)
        st = d.start()
        rows.append(HopFeatures(d).rows(st, d.legal_hops(st, "active")))
    assert np.isfinite(rows[0]).all()
    np.testing.assert_allclose(rows[0], rows[1], atol=1e-6)


def test_network_is_permutation_equivariant_and_pads_cleanly() -> None:
    torch.manual_seed(0)
    net = HopNet(16, 1, 2).eval()
    x = torch.randn(7, N_FEATURES)
    perm = torch.randperm(7)
    with torch.no_grad():
        torch.testing.assert_close(net(x)[perm], net(x[perm]), atol=1e-5, rtol=1e-5)
        batch = torch.zeros(2, 9, N_FEATURES)
        batch[0, :7], batch[1, :3] = x, x[:3]
        pad = torch.ones(2, 9, dtype=torch.bool)
        pad[0, :7], pad[1, :3] = False, False
        s = net(batch, pad)
        torch.testing.assert_close(s[0, :7], net(x), atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(s[1, :3], net(x[:3]), atol=1e-5, rtol=1e-5)
        assert torch.isinf(s[1, 3:]).all()


def test_shipped_checkpoint_schedules_any_size_validly() -> None:
    """No padding, no cap: a Taillard 15x15 shop, the IFAC cell and a 20-job robot cell."""
    assert DEFAULT_CHECKPOINT.exists()
    for p in [read_jssp(TA01), load_problem(FIXED), *generate("transport", "cell-20j", 1, seed=3)]:
        r = solve(p, method="hopnet", time_limit=30)
        assert r.status.value == "feasible", r.message
        assert not validate(p, r.schedule)


def test_sampling_is_seeded_and_never_worse_than_greedy() -> None:
    p = read_jssp(TA01)
    greedy = solve(p, method="hopnet", time_limit=30)
    a = solve(p, method="hopnet", time_limit=30, samples=3, seed=5)
    b = solve(p, method="hopnet", time_limit=30, samples=3, seed=5)
    assert a.objective <= greedy.objective
    assert a.objective == b.objective and a.metrics["samples"] == 3


def test_handoff_is_never_worse_than_the_policy() -> None:
    p = load_problem(FIXED)
    first = solve(p, method="hopnet", time_limit=10)
    r = solve(p, method="hopnet+cpsat", time_limit=3)
    assert r.status.has_schedule and r.objective <= first.objective
    assert not validate(p, r.schedule)
    assert r.metrics["hint"].startswith("hopnet")


def test_bad_options_are_input_errors() -> None:
    p = load_problem(FIXED)
    with pytest.raises(InputError, match="samples"):
        solve(p, method="hopnet", samples=-1)
    with pytest.raises(InputError, match="temperature"):
        solve(p, method="hopnet", temperature=0)


def test_checkpoint_with_inconsistent_settings_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "h.pt"
    save(path, HopNet(16, 1, 2), {}, [])
    data = load_checkpoint(path)
    assert isinstance(model_from_checkpoint(data), HopNet)
    data["settings"]["heads"] = 3
    with pytest.raises(InputError, match="multiple"):
        model_from_checkpoint(data)
    data["settings"]["heads"], data["settings"]["features"] = 2, N_FEATURES + 1
    with pytest.raises(InputError, match="retrain"):
        model_from_checkpoint(data)


def test_hop_bound_covers_every_decision_point() -> None:
    for p in problems():
        d = Dispatcher(p)
        st = d.start()
        while not d.done(st):
            hops = decision_hops(d, st)
            assert len(hops) <= hop_bound(p)
            d.apply(st, hops[0])


def test_training_writes_a_loadable_checkpoint_that_is_no_worse_than_its_start(tmp_path: Path) -> None:
    out = tmp_path / "hop.pt"
    s = HopSettings(instances=4, val_instances=1, rounds=1, samples=2, imitation_epochs=1, epochs=1, hidden=16,
                    blocks=1, heads=2, mix=(("jobshop-5x4", 1.0), ("tiny", 1.0)))
    history = train(s, out)
    assert [h["phase"] for h in history] == ["imitation", "round1"]
    assert history[1]["elite_ratio"] <= 1.0
    p = read_jssp(TA01)
    r = solve(p, method="hopnet", checkpoint=str(out), time_limit=30)
    assert r.status.value == "feasible" and not validate(p, r.schedule)
    assert dispatch(p, RULES["mwkr"]).schedule is not None


def test_fast_scorer_matches_the_network() -> None:
    from robosched.learning.transport.hop_network import fast_scorer

    torch.manual_seed(3)
    net = HopNet(32, 2, 4).eval()
    score = fast_scorer(net)
    for n in (1, 2, 17):
        x = torch.randn(n, N_FEATURES)
        with torch.no_grad():
            np.testing.assert_allclose(score(x.numpy()), net(x).numpy(), atol=1e-5, rtol=1e-4)


def test_registered_hop_env_id_makes_the_env() -> None:
    import gymnasium

    from robosched.learning.transport import HOP_ENV_ID, register_env

    register_env()
    env = gymnasium.make(HOP_ENV_ID, preset="tiny")
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert info["action_mask"].sum() == obs.nodes.shape[0] >= 1
