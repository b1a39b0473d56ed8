"""The dispatcher's compiled rollout path decides exactly as its numpy reference.

Why: the kernels (:mod:`robosched.learning.temporal.dispatch_kernels`) replace ``select``,
``features`` and the network's pooling for speed only; the training path and the
definitions stay the numpy ones. If a kernel drifted by one float32 bit, the greedy
rollout could take another pair and the shipped checkpoint would schedule differently
from how it was validated.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from robosched.generators import generate
from robosched.generators.temporal import sample
from robosched.heuristics.temporal_list import TemporalListScheduler, problem_stn
from robosched.learning.temporal import dispatch_policy
from robosched.learning.temporal.dispatch_features import Tracker, fast_batch, features, select, static_info
from robosched.learning.temporal.dispatch_kernels import group_max, other_task_best
from robosched.learning.temporal.dispatch_network import group_max_numpy
from robosched.learning.temporal.dispatch_policy import other_task_best_numpy
from robosched.problems import TemporalProblem


@pytest.fixture(scope="module")
def instances() -> list[TemporalProblem]:
    """Small and xl instances (every ready task in the table), and one of 600 tasks (the
    core's window of 64 tasks, the dispatcher's window of 24 among them)."""
    return [*generate("temporal", "small", 3, seed=11), generate("temporal", "xl", 1, seed=11)[0],
            sample(np.random.default_rng(7), 600, 30, "w600", scale=True)]


@pytest.mark.parametrize("noise", [0.0, 1.0])
def test_the_kernels_give_the_reference_decisions(instances: list[TemporalProblem], noise: float) -> None:
    net, _ = dispatch_policy.load_model()
    for p in instances:
        base = problem_stn(p)
        runs = [dispatch_policy.rollout(p, net, base=base, noise=noise, rng=np.random.default_rng(5), reference=ref)
                for ref in (True, False)]
        slow, fast = runs
        assert fast.outcome.schedule == slow.outcome.schedule and fast.outcome.message == slow.outcome.message
        assert fast.decisions == slow.decisions
        assert len(fast.decisions) == fast.outcome.steps  # one decision per appended pair, none refused


def test_fast_batches_equal_the_reference_bitwise(instances: list[TemporalProblem]) -> None:
    """Every step of a greedy run (appending the reference's first pair): the same rows,
    groups and float32 features, windows wider and narrower than the ready set."""
    p = instances[-1]
    sched = TemporalListScheduler(p)
    static = static_info(sched)
    tracker = Tracker(sched, static)
    for step in range(len(p.tasks)):
        cands = sched.table()
        tracker.sync()
        for window, per_task in ((24, 6), (5, 2), (200, 1)):
            want = features(cands, select(cands, window, per_task), static, tracker)
            got = fast_batch(cands, static, tracker, window, per_task)
            assert np.array_equal(got.rows, want.rows), step
            assert np.array_equal(got.x, want.x) and got.x.dtype == want.x.dtype, step
            assert np.array_equal(got.task_group, want.task_group)
            assert np.array_equal(got.robot_group, want.robot_group)
        k = int(np.lexsort((cands.deadline, cands.est_finish))[0])
        if not sched.try_append(sched.candidate(cands, k)) or step > 150:
            break
    assert step > 100


@pytest.mark.parametrize("pool, regret", [(group_max, other_task_best), (group_max_numpy, other_task_best_numpy)],
                         ids=["kernels", "numpy"])
def test_pooling_and_regret_match_their_definitions(pool, regret) -> None:
    rng = np.random.default_rng(0)
    groups = np.sort(rng.integers(0, 6, 40))
    groups = np.unique(groups, return_inverse=True)[1]
    robot = rng.integers(0, 5, 40)
    h = rng.integers(-3, 3, (40, 4)).astype(np.float32)  # many ties
    task_max, robot_max = pool(h, groups, robot)
    assert task_max.dtype == robot_max.dtype == np.float32
    for i in range(40):
        assert np.array_equal(task_max[i], h[groups == groups[i]].max(axis=0))
        assert np.array_equal(robot_max[i], h[robot == robot[i]].max(axis=0))
    score = rng.integers(0, 4, 40).astype(float)
    best = regret(score, groups)
    for i in range(40):
        assert best[i] == score[groups != groups[i]].max()
    assert regret(np.array([1.0, 2.0]), np.array([0, 0]))[0] == -np.inf


def test_the_rollout_takes_the_kernels_from_a_size() -> None:
    small, = generate("temporal", "small", 1, seed=11)
    assert not dispatch_policy.compiled_pays(small)
    assert dispatch_policy.compiled_pays(SimpleNamespace(tasks=range(3000), robots=range(60)))  # only sizes read

