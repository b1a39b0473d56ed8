"""``gnn -O samples=N``: sampled rollouts (Gumbel noise on Q), the best kept; and the
network's input width (checkpoints trained on fewer node features still load)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from robosched.errors import InputError
from robosched.generators import generate
from robosched.learning.temporal import policy
from robosched.learning.temporal.network import FastScorer, RoboGNN, collate
from robosched.learning.temporal.rollout import rollout
from robosched.learning.temporal.state import LEGACY_NODE_FEATURES, NODE_FEATURES, ScheduleState
from robosched.settings import SolveSettings
from robosched.validate import validate


def test_samples_are_never_worse_and_deterministic_per_seed() -> None:
    for p in generate("temporal", "small-r5", 3, seed=77):
        base = policy.solve(p, SolveSettings(threads=1))
        more = policy.solve(p, SolveSettings(threads=1, seed=5), samples=4, noise=0.3)
        again = policy.solve(p, SolveSettings(threads=1, seed=5), samples=4, noise=0.3)
        assert more.status.has_schedule and validate(p, more.schedule) == []
        if base.objective is not None:
            assert more.objective <= base.objective
        assert more.objective == again.objective and more.metrics["best_sample"] == again.metrics["best_sample"]
        assert more.metrics["samples"] == 4
        objectives = [t.objective for t in more.trace]
        assert objectives == sorted(objectives, reverse=True)  # each trace point improves


def test_noise_changes_the_rollout_and_zero_noise_is_the_policy() -> None:
    p = generate("temporal", "medium-r5", 1, seed=78)[0]
    model, _ = policy.load_model()
    plain = rollout(p, model)
    assert rollout(p, model, noise=0.0, rng=np.random.default_rng(1)).order == plain.order
    noisy = [rollout(p, model, noise=5.0, rng=np.random.default_rng(s)).order for s in range(3)]
    assert any(o != plain.order for o in noisy)


@pytest.mark.parametrize(("option", "value"), [("samples", -1), ("samples", 1.5), ("noise", 0), ("noise", "x")])
def test_bad_sampling_options_are_bad_input(option: str, value: object) -> None:
    p = generate("temporal", "small-r2", 1, seed=79)[0]
    with pytest.raises(InputError) as err:
        policy.solve(p, SolveSettings(), **{option: value})
    assert err.value.field == option


def test_a_network_on_the_legacy_features_reads_only_those() -> None:
    p = generate("temporal", "small-r5", 1, seed=80)[0]
    g = ScheduleState(p).graph()
    assert g.x.shape[2] == NODE_FEATURES > LEGACY_NODE_FEATURES
    torch.manual_seed(0)
    legacy = RoboGNN(node_dim=LEGACY_NODE_FEATURES).eval()
    with torch.inference_mode():
        q = legacy(collate([g]))
        changed = type(g)(x=g.x.copy(), src=g.src, dst=g.dst, w=g.w, pairs=g.pairs)
        changed.x[:, :, LEGACY_NODE_FEATURES:] = 123.0  # the new features do not reach it
        torch.testing.assert_close(legacy(collate([changed])), q, rtol=0, atol=0)
        torch.testing.assert_close(FastScorer(legacy)(g), q, rtol=1e-5, atol=1e-4)
        current = RoboGNN().eval()
        torch.testing.assert_close(FastScorer(current)(g), current(collate([g])), rtol=1e-5, atol=1e-4)


def test_congestion_features_count_unscheduled_close_tasks() -> None:
    p = generate("temporal", "small-r5", 1, seed=81)[0]
    state = ScheduleState(p)
    g = state.graph()
    t = int(np.argmax(state.conflict.sum(axis=1)))
    assert g.x[0, state.s_idx[t], 23] == pytest.approx(min(5.0, state.conflict[t].sum() / 10.0))
    mask = state.valid_mask()
    tt, rr = np.argwhere(mask)[0]
    state.commit(int(tt), int(rr))
    g2 = state.graph()
    assert g2.x[0, state.s_idx[tt], 23] == 0.0  # scheduled: no congestion feature
