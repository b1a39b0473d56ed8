"""The transport Gymnasium env on the dispatcher's core, the DQN and its methods."""

from __future__ import annotations

import json

import gymnasium
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

from robosched.generators import generate
from robosched.heuristics.transport_dispatch import dispatch
from robosched.io import load_problem
from robosched.learning.transport import ENV_ID, register_env
from robosched.learning.transport.env import TransportEnv
from robosched.learning.transport.network import (
    DEFAULT_CHECKPOINT,
    QNet,
    load_checkpoint,
    masked,
    model_from_checkpoint,
    save,
)
from robosched.learning.transport.train import rules
from robosched.solve import solve
from robosched.validate import makespan, validate

FIXED = "instances/transport/ifac-fixed.json"


def test_check_env_passes() -> None:
    check_env(TransportEnv(load_problem(FIXED)), skip_render_check=True)
    check_env(TransportEnv(preset="ifac-random"), skip_render_check=True)


def test_registered_id_makes_the_env() -> None:
    register_env()
    env = gymnasium.make(ENV_ID, preset="tiny")
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert info["action_mask"].sum() >= 1


@pytest.mark.parametrize("name", ["fifo", "mwkr", "spt", "lwkr", "mor", "fdd_mwkr"])
def test_rule_replayed_through_env_is_the_rule(name: str) -> None:
    """One core: a rule's picks played as env actions give the rule's own schedule."""
    rule = rules()[name]
    for p in [load_problem(FIXED), *generate("transport", "ifac-random", 3, seed=5)]:
        env = TransportEnv(p)
        env.reset()
        term = trunc = False
        while not (term or trunc):
            pick = min(env.legal, key=lambda h: (*rule(h), h.start, h.job_index, h.robot or ""))
            _, _, term, trunc, _ = env.step(env.hop_action(pick))
        assert env.solved()
        assert makespan(p, env.schedule()) == makespan(p, dispatch(p, rule).schedule)


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10_000), preset=st.sampled_from(["ifac-random", "bilge-ulusoy-random", "tiny"]), play=st.integers(0, 2**31))
def test_random_legal_episodes_give_valid_schedules(seed: int, preset: str, play: int) -> None:
    p = generate("transport", preset, 1, seed=seed)[0]
    env = TransportEnv(p)
    rng = np.random.default_rng(play)
    obs, info = env.reset(seed=seed)
    term = trunc = False
    total = 0.0
    while not (term or trunc):
        assert env.observation_space.contains(obs)
        obs, r, term, trunc, info = env.step(int(rng.choice(np.flatnonzero(info["action_mask"]))))
        total += r
    assert term and not trunc and env.solved()
    assert validate(p, env.schedule()) == []
    assert 1.0 <= r <= 11.08 + 1e-9  # the last placement plus Table 1's global reward


def test_illegal_actions_are_penalised_and_change_nothing() -> None:
    env = TransportEnv(load_problem(FIXED))
    _, info = env.reset()
    illegal = int(np.flatnonzero(info["action_mask"] == 0)[0])
    before = env.state.moves[:]
    _, r, term, _, info2 = env.step(illegal)
    assert r in (-2.5, -1.25) and not term and env.state.moves == before
    assert (info2["action_mask"] == info["action_mask"]).all()
    assert TransportEnv(load_problem(FIXED), wait=False).reset()[1]["action_mask"][-1] == 0


def test_wait_starts_nothing_before_the_next_event() -> None:
    """The paper's wait on the event clock: nothing is committed, every hop offered after it
    starts no earlier than the next event, and the episode still ends valid."""
    env = TransportEnv(load_problem(FIXED))
    env.reset()
    *_, info = env.step(env.hop_action(env.legal[0]))
    assert info["action_mask"][-1] == 1
    nxt = env.core.next_event(env.state)
    now = min(h.start for h in env.legal)
    before = (env.state.moves[:], env.state.runs[:])
    _, r, term, _, info = env.step(env.action_space.n - 1)
    assert r == pytest.approx(-0.05) and not term and nxt is not None and nxt > now
    assert (env.state.moves, env.state.runs) == before
    assert min(h.start for h in env.core.all_hops(env.state)) >= nxt
    while not env.solved():
        *_, trunc, info = env.step(int(np.flatnonzero(info["action_mask"][:-1])[0]))
        assert not trunc
    assert validate(env.problem, env.schedule()) == []


def test_wait_is_masked_once_nothing_is_pending() -> None:
    """Waiting with no pending event would change nothing: masked, and -1.25 if played."""
    env = TransportEnv(generate("transport", "tiny", 1, seed=0)[0])
    env.reset()
    env.core.wait(env.state)
    while env.core.next_event(env.state) is not None:
        env.core.wait(env.state)
    env._refresh()
    assert env.action_mask()[-1] == 0
    assert env.step(env.action_space.n - 1)[1] == -1.25


def _net(seed: int = 0, arch: str = "shared") -> QNet:
    torch.manual_seed(seed)
    return QNet(hidden=16, arch=arch)


@pytest.mark.parametrize("arch", ["shared", "mlp"])
def test_masked_actions_are_never_chosen(arch: str) -> None:
    """Even an untrained net with a huge Q on illegal actions plays only legal ones."""
    net = _net(arch=arch)
    with torch.no_grad():
        if arch == "mlp":
            net.net[-1].bias[-1] = 1e6  # wait, always masked
        else:
            net.wait.bias.fill_(1e6)  # wait: legal only while an event is pending, at most once per operation
            net.job[-1].bias[1] = 1e3  # buffer actions, mostly masked
    for p in generate("transport", "ifac-random", 3, seed=11):
        env = TransportEnv(p)
        obs, info = env.reset()
        term = trunc = False
        while not (term or trunc):
            q = masked(net(torch.from_numpy(obs)), torch.from_numpy(info["action_mask"]))
            a = int(torch.argmax(q))
            assert info["action_mask"][a] == 1
            obs, r, term, trunc, info = env.step(a)
            assert r > 0 or (a == env.action_space.n - 1 and r == pytest.approx(-0.05))
        assert not trunc and validate(p, env.schedule()) == []


@pytest.mark.parametrize("arch", ["shared", "mlp"])
def test_checkpoint_round_trip_weights_only(tmp_path, arch: str) -> None:
    net = _net(1, arch)
    path = tmp_path / "q.pt"
    save(path, net, {"seed": 1}, [{"episode": 0}])
    data = torch.load(path, map_location="cpu", weights_only=True)
    assert data["format"] == "robosched-transport-dqn"
    back = model_from_checkpoint(load_checkpoint(path))
    x = torch.rand(3, net.in_features)
    assert back.arch == arch and torch.equal(back(x), net(x))
    assert torch.allclose(back(x[0]), net(x)[0], atol=1e-6)  # one observation or a batch


def test_train_command_writes_checkpoint_and_curve(tmp_path) -> None:
    from robosched.cli.train_transport import train_transport

    out = tmp_path / "tiny.pt"
    history = train_transport(
        "tiny", 4, out, count=2, val=1, seed=3, show_progress=False, imitation_epochs=2, hidden=16,
        dagger_rounds=1, dagger_instances=1, dagger_epochs=1, val_every=2,
    )
    assert out.exists() and out.with_suffix(".png").stat().st_size > 0
    summary = json.loads(out.with_suffix(".json").read_text())
    assert summary["validation"]["solved"] == 1.0
    assert any(h.get("phase") == "dqn" for h in history)
    again = train_transport(
        "tiny", 4, tmp_path / "again.pt", count=2, val=1, seed=3, show_progress=False, imitation_epochs=2,
        hidden=16, dagger_rounds=1, dagger_instances=1, dagger_epochs=1, val_every=2,
    )
    a, b = load_checkpoint(out)["state_dict"], load_checkpoint(tmp_path / "again.pt")["state_dict"]
    assert all(torch.equal(a[k], b[k]) for k in a)  # deterministic per seed
    assert [h.get("val_makespan") for h in history] == [h.get("val_makespan") for h in again]


@pytest.mark.skipif(not DEFAULT_CHECKPOINT.exists(), reason="no shipped transport checkpoint")
def test_dqn_and_dqn_cpsat_via_solve_on_the_fixed_cell() -> None:
    p = load_problem(FIXED)
    dqn = solve(p, "dqn", threads=1)
    assert dqn.schedule is not None and validate(p, dqn.schedule) == []
    both = solve(p, "dqn+cpsat", time_limit=3.0, threads=1)
    assert both.schedule is not None and validate(p, both.schedule) == []
    assert both.objective <= dqn.objective
    stages = [t.stage for t in both.trace]
    assert stages[0] == "dqn" and len(stages) >= 1


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000), rule=st.sampled_from(["fifo", "mwkr", "spt", "fdd_mwkr"]))
def test_dispatcher_without_buffers_never_parks_and_never_sticks(seed: int, rule: str) -> None:
    """``Dispatcher(buffers=False)`` plans the blocking cell as if it had no buffers (the
    schedules CP-SAT's default model can hold) and its deadlock avoidance still holds."""
    from robosched.heuristics.transport_dispatch import Dispatcher

    p = generate("transport", "ifac-random", 1, seed=seed)[0]
    out = Dispatcher(p, buffers=False).run(rules()[rule])
    assert out.schedule is not None, out.message
    assert validate(p, out.schedule) == []
    assert not {m.destination for m in out.schedule.moves} & {b.id for b in p.buffers}


@pytest.mark.skipif(not DEFAULT_CHECKPOINT.exists(), reason="no shipped transport checkpoint")
def test_dqn_cpsat_hints_a_buffer_free_rollout_when_the_dqn_parks_jobs() -> None:
    from robosched.learning.transport.pipelines import no_buffer_hint, uses_buffers

    for p in generate("transport", "ifac-random", 3, seed=777):
        hint, note = no_buffer_hint(p, None)
        assert hint is not None and not uses_buffers(p, hint) and note.startswith("dqn without buffers")
        assert validate(p, hint) == []
        r = solve(p, "dqn+cpsat", time_limit=2.0, threads=1)
        dqn = solve(p, "dqn", threads=1)
        assert r.objective <= dqn.objective and validate(p, r.schedule) == []
        if uses_buffers(p, dqn.schedule):
            assert r.metrics["hint"].startswith("dqn without buffers")


def test_pilot_values_cover_the_legal_actions_and_the_target_ranks_them() -> None:
    """The value target is 0 for the pilot's own action, negative (in units of the longest
    operation) for the worse ones and NaN where the action is illegal."""
    from robosched.learning.transport.train import pilot_action, pilot_values, value_target

    env = TransportEnv(load_problem(FIXED))
    env.reset()
    env.step(env.hop_action(env.legal[0]))
    values = pilot_values(env)
    legal = set(np.flatnonzero(env.action_mask()))
    assert set(values) == legal
    target = value_target(values, 50.0)
    best = pilot_action(env)
    assert target[best] == 0.0 and values[best] == min(values.values())
    assert all(target[a] <= 0 for a in legal)
    assert all(np.isnan(target[a]) for a in range(env.action_space.n) if a not in legal)
    worst = max(values, key=values.get)
    assert target[worst] == pytest.approx(-(values[worst] - values[best]) / 50.0)
