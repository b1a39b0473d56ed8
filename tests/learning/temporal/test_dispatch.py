"""The learned dispatcher (method ``dispatch``): its checkpoint, rollouts, size-agnostic
scores, time limit and bad checkpoints."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from robosched.errors import InputError
from robosched.generators import generate
from robosched.heuristics.temporal_list import TemporalListScheduler
from robosched.learning.temporal import dispatch_policy
from robosched.learning.temporal.dispatch_features import N_FEATURES, Tracker, features, select, static_info
from robosched.learning.temporal.dispatch_network import NumpyNet, build
from robosched.learning.temporal.dispatch_train import decision_steps
from robosched.problems.temporal import Proximity
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import validate
from tests.helpers.temporal import task, temporal


def test_the_shipped_checkpoint_loads_small() -> None:
    net, info = dispatch_policy.load_model()
    assert isinstance(net, NumpyNet) and info["format"] == "robosched-temporal-dispatch"
    assert dispatch_policy.CHECKPOINT.stat().st_size < 1 << 20
    assert net.w1.shape == (N_FEATURES, info["settings"]["hidden"])


@pytest.mark.parametrize(("preset", "count"), [("small", 4), ("xl", 1)])
def test_rollouts_give_validated_schedules(preset: str, count: int) -> None:
    results = [solve(p, "dispatch", time_limit=30.0) for p in generate("temporal", preset, count, seed=11)]
    for p, r in zip(generate("temporal", preset, count, seed=11), results, strict=True):
        assert r.status in (Status.FEASIBLE, Status.UNKNOWN), r.message
        if r.schedule is not None:
            assert validate(p, r.schedule) == [] and r.objective == max(a.end for a in r.schedule.assignments)
    assert any(r.schedule is not None for r in results)


def test_numpy_scores_match_the_torch_network() -> None:
    import torch

    torch.manual_seed(3)
    model = build(hidden=8)
    p = generate("temporal", "medium", 1, seed=2)[0]
    sched = TemporalListScheduler(p)
    static = static_info(sched)
    cands = sched.table()
    rows = select(cands)
    b = features(cands, rows, static, Tracker(sched, static))
    q = model(torch.from_numpy(b.x), torch.from_numpy(b.task_group), torch.from_numpy(b.robot_group),
              torch.zeros(len(b.x), dtype=torch.long), 1).detach().numpy()
    assert np.allclose(NumpyNet(model.state_dict()).scores(b.x, b.task_group, b.robot_group), q, atol=1e-5)


def _first_scores(problem, window: int) -> np.ndarray:
    net, _ = dispatch_policy.load_model()
    sched = TemporalListScheduler(problem)
    static = static_info(sched)
    cands = sched.table()
    b = features(cands, select(cands, window), static, Tracker(sched, static))
    return net.scores(b.x, b.task_group, b.robot_group)


def test_scores_do_not_depend_on_the_instance_size() -> None:
    """The same six tasks, alone or among 1,000 later, unrelated ones of the same durations:
    the same rows, so the same scores (nothing in a row grows with n)."""
    local = [task(f"a{i}", {"0": 3, "1": 3 + i % 3}, location=(float(3 * i), 0.0), deadline=30 + i) for i in range(6)]
    far = [task(f"b{i}", {"0": 3, "1": 4}, location=(float(i % 40), 100.0 + i // 40), release=500) for i in range(1000)]
    rule = Proximity(1.0)
    small = _first_scores(temporal(local, proximity=rule), window=6)
    large = _first_scores(temporal(local + far, proximity=rule), window=6)
    assert len(small) == 12 and np.allclose(small, large)


def test_expert_replay_labels_every_step_and_rebuilds_the_schedule() -> None:
    p = generate("temporal", "xl-r10", 1, seed=4)[0]
    r = solve(p, "priority", time_limit=10.0)
    assert r.schedule is not None
    steps, misses = decision_steps(p, r.schedule)
    assert len(steps) + misses >= 150 and misses <= len(steps) // 10
    assert all(len(s.labels) >= 1 and len(s.x) > 1 for s in steps)


def test_the_time_limit_is_kept_with_many_samples() -> None:
    p = generate("temporal", "xl-r10", 1, seed=5)[0]
    r = solve(p, "dispatch", time_limit=0.5, samples=10_000)
    assert r.runtime_s <= 0.5 + 1.0
    assert r.status in (Status.FEASIBLE, Status.UNKNOWN)


def test_bad_checkpoints_give_one_clear_error(tmp_path: Path) -> None:
    p = generate("temporal", "small", 1, seed=1)[0]
    with pytest.raises(InputError, match="no checkpoint at"):
        solve(p, "dispatch", checkpoint=str(tmp_path / "missing.pt"))
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="not a readable torch checkpoint"):
        solve(p, "dispatch", checkpoint=str(junk))
    gnn = Path(dispatch_policy.CHECKPOINT).with_name("temporal_gnn_fast.pt")
    with pytest.raises(InputError, match="not a robosched temporal dispatcher checkpoint"):
        solve(p, "dispatch", checkpoint=str(gnn))
    with pytest.raises(InputError):
        solve(p, "dispatch", window=0)
