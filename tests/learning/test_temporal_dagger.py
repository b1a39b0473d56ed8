"""DAgger for the temporal RoboGNN: visited states, CP-SAT completions of a frozen prefix,
their replay as rollout actions, and the training rounds."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from robosched.cli.train_temporal import parse_sizes
from robosched.errors import InputError
from robosched.generators import generate
from robosched.learning.temporal import dagger, policy
from robosched.learning.temporal.experts import decompose, expert_dataset
from robosched.learning.temporal.network import RoboGNN
from robosched.learning.temporal.rollout import greedy_rollout, rollout
from robosched.learning.temporal.state import ScheduleState
from robosched.learning.temporal.train import TrainSettings, load_checkpoint, train
from robosched.validate import validate


@pytest.fixture(scope="module")
def shipped():  # type: ignore[no-untyped-def]
    model, _ = policy.load_model()
    return model


@pytest.mark.parametrize("preset", ["small-r5", "medium-r5"])
def test_completion_keeps_the_prefix_and_replays_as_rollout_actions(shipped, preset: str) -> None:  # type: ignore[no-untyped-def]
    for problem in generate("temporal", preset, 5, seed=31):
        out = rollout(problem, shipped)  # the final order of a backtracking search is a valid append order too
        if out.schedule is not None:
            break
    else:
        pytest.fail(f"the shipped policy completed none of 5 {preset} instances")
    assert len(out.order) == len(problem.tasks)
    k = len(out.order) // 2
    prefix = out.order[:k]
    done = dagger.complete_prefix(problem, prefix, hint=out.schedule, expert_time=1.0)
    assert done is not None and validate(problem, done) == []
    # the hint (the policy's own completion) is feasible, so the expert is never worse
    assert max(a.end for a in done.assignments) <= out.makespan
    rows = done.by_task()
    tasks, robots = list(problem.task_ids), list(problem.robots)
    for t, r in prefix:  # every prefix task keeps its robot ...
        assert rows[tasks[t]].robots == (robots[r],)
    for r in range(len(robots)):  # ... and each robot's prefix order
        mine = [tasks[t] for t, rr in prefix if rr == r]
        starts = [rows[t].start for t in mine]
        assert starts == sorted(starts)
    samples = decompose(problem, done, prefix=prefix)  # strict: raises if a step is not valid
    assert len(samples) == len(problem.tasks) - k
    assert all(0 <= s.expert < len(s.graph.pairs) for s in samples)


def test_a_prefix_without_completion_gives_no_label() -> None:
    # two tasks, one robot; B's deadline leaves no room after A: appending A first dooms B
    from robosched.problems import TemporalProblem, TemporalTask

    p = TemporalProblem(
        robots=("r",),
        tasks=(TemporalTask("A", {"r": 5}), TemporalTask("B", {"r": 3}, deadline=4)),
        name="doomed",
    )
    assert dagger.complete_prefix(p, [(0, 0)], expert_time=0.5) is None
    labelled = dagger.label_states([dagger.VisitedState(p, ((0, 0),), None)], 0.5, workers=1)
    assert labelled == []


def test_visited_states_are_prefixes_of_the_policy_rollout(shipped) -> None:  # type: ignore[no-untyped-def]
    problems = generate("temporal", "small", 4, seed=5)
    states = dagger.visited_states(problems, shipped, 3, np.random.default_rng(0))
    assert states
    for s in states:
        full = greedy_rollout(s.problem, shipped).order
        assert 1 <= len(s.prefix) <= len(full) and full[: len(s.prefix)] == s.prefix
        state = ScheduleState(s.problem)
        for t, r in s.prefix:  # a visited prefix is a sequence of valid appends
            assert state.valid_mask()[t, r]
            state.commit(t, r)
    per = {}
    for s in states:
        per[s.problem.name] = per.get(s.problem.name, 0) + 1
    assert max(per.values()) <= 3


def test_non_strict_decompose_drops_a_schedule_the_rollout_cannot_replay() -> None:
    from robosched.problems import TemporalProblem, TemporalTask, Wait
    from robosched.problems.schedule import Assignment, Schedule

    p = TemporalProblem(
        robots=("r", "q"),
        tasks=(TemporalTask("A", {"r": 2, "q": 2}), TemporalTask("B", {"r": 2, "q": 2})),
        waits=(Wait(first="A", second="B", wait=1),),
        name="wait",
    )
    good = Schedule((Assignment("A", ("r",), 0, 2), Assignment("B", ("q",), 3, 5)))
    assert len(decompose(p, good)) == 2
    # B before A breaks the wait: B is not a valid first append (it must wait for A)
    bad = Schedule((Assignment("B", ("q",), 0, 2), Assignment("A", ("r",), 1, 3)))
    with pytest.raises(ValueError, match="not a valid rollout action"):
        decompose(p, bad)
    assert decompose(p, bad, strict=False) == []


def test_one_dagger_round_adds_labelled_states(tmp_path) -> None:
    experts = expert_dataset(4, seed=11, cache_dir=tmp_path / "cache", time_limit=1.0, workers=1)
    extra = generate("temporal", "small-r2", 2, seed=12)
    s = TrainSettings(epochs=1, seed=1, batch_size=8, dagger_rounds=1, dagger_states=2, dagger_epochs=1, workers=1,
                      dagger_expert_time=0.5)
    model, history = train(experts, tmp_path / "d.pt", s, show_progress=False, dagger_problems=extra)
    assert isinstance(model, RoboGNN) and len(history) == 2  # one imitation epoch, one DAgger epoch
    info = load_checkpoint(tmp_path / "d.pt")["settings"]["extra"]
    rnd = info["dagger_round_1"]
    assert rnd["states"] >= rnd["labelled"] > 0 and rnd["samples_added"] > 0
    assert info["dagger_instances"] == 2
    assert all(torch.isfinite(p).all() for p in model.parameters())


@pytest.mark.parametrize(("text", "message"), [
    ("medium", "expected PRESET:COUNT"),
    ("medium:0", "expected PRESET:COUNT"),
    ("huge:3", "unknown temporal preset"),
])
def test_bad_size_lists_name_the_option(text: str, message: str) -> None:
    with pytest.raises(InputError, match=message) as err:
        parse_sizes(text, "--dagger-sizes")
    assert err.value.field == "--dagger-sizes"


def test_size_lists_parse() -> None:
    assert parse_sizes("medium:120, medium-r10:40", "f") == [("medium", 120), ("medium-r10", 40)]
    assert parse_sizes("", "f") == []


def test_labels_come_back_from_worker_processes(shipped) -> None:  # type: ignore[no-untyped-def]
    problems = generate("temporal", "small", 2, seed=8)
    states = dagger.visited_states(problems, shipped, 2, np.random.default_rng(1))
    one = dagger.label_states(states, 0.5, workers=1)
    two = dagger.label_states(states, 0.5, workers=2)  # spawned processes: the jobs must pickle
    assert one and [s.prefix for s, _ in one] == [s.prefix for s, _ in two]
    assert [c.to_dict() for _, c in one] == [c.to_dict() for _, c in two]  # deterministic time limit


def test_choice_loss_rewards_ranking_the_expert_first() -> None:
    from robosched.learning.temporal.train import choice_loss

    # two states: 3 pairs (expert 0) and 2 pairs (expert 1)
    good = torch.tensor([10.0, 0.0, 0.0, 0.0, 10.0])
    bad = torch.tensor([0.0, 10.0, 0.0, 10.0, 0.0])
    assert choice_loss(good, [3, 2], [0, 1]) < 1e-3
    assert choice_loss(bad, [3, 2], [0, 1]) > 9.0
    even = torch.zeros(5, requires_grad=True)
    loss = choice_loss(even, [3, 2], [0, 1])
    assert abs(float(loss.detach()) - (np.log(3) + np.log(2)) / 2) < 1e-6
    loss.backward()  # the expert's Q is pushed up, the others down
    assert even.grad[0] < 0 and even.grad[1] > 0 and even.grad[4] < 0 and even.grad[3] > 0


def test_decompose_keeps_the_first_samples_with_whole_returns() -> None:
    expert = expert_dataset(1, seed=21, cache_dir=".robosched-cache/test-experts", workers=1, time_limit=1.0)[0]
    full = decompose(expert.problem, expert.schedule)
    head = decompose(expert.problem, expert.schedule, keep=3)
    assert len(head) == 3 and [s.ret for s in head] == [s.ret for s in full[:3]]
    assert [s.expert for s in head] == [s.expert for s in full[:3]]


def _replay(problem, rows, first=None):  # type: ignore[no-untyped-def]
    state = ScheduleState(problem)
    pos = {t: i for i, t in enumerate(state.task_ids)}
    rpos = {r: j for j, r in enumerate(state.robots)}
    order = sorted(rows, key=lambda a: (a.start, a.end, pos[a.task]))
    if first is not None:
        order.remove(first)
        order.insert(0, first)
    for a in order:
        t, r = pos[a.task], rpos[a.robots[0]]
        assert state.valid_mask()[t, r]
        state.commit(t, r)
    return state.schedule().to_dict()["assignments"]


def test_equivalent_expert_pairs_give_the_same_schedule() -> None:
    experts = expert_dataset(6, seed=41, cache_dir=".robosched-cache/test-experts", workers=1, time_limit=1.0)
    checked = 0
    for e in experts:
        rows = list(e.schedule.assignments)
        ref = _replay(e.problem, rows)
        samples = decompose(e.problem, e.schedule)
        first = samples[0]  # the initial state: several tasks start at 0 on different robots
        assert not first.equivalent or first.expert in first.equivalent
        for k in first.equivalent:
            t, r = first.graph.pairs[k]
            alt = next(a for a in rows if a.task == e.problem.task_ids[t])
            assert alt.robots[0] == e.problem.robots[r] and alt.start == min(a.start for a in rows)
            assert _replay(e.problem, rows, first=alt) == ref  # any of them first: the same schedule
            checked += 1
    assert checked > len(experts)  # ties are common: ~1/3 of the states of small experts


def test_losses_do_not_push_down_equivalent_pairs() -> None:
    from robosched.learning.temporal.train import choice_loss, imitation_loss

    q = torch.tensor([0.0, 10.0, -10.0])  # one state; the expert is row 0, row 1 is equivalent
    assert choice_loss(q, [3], [0]) > 9.0  # without ties row 1 looks like a wrong winner
    assert choice_loss(q, [3], [0], [(0, 1)]) < 1e-3  # with them the set holds the mass
    s = TrainSettings()
    ret = torch.tensor([0.0])
    _, _, alt_single = imitation_loss(q, [3], [0], ret, s)
    _, _, alt_ties = imitation_loss(q, [3], [0], ret, s, [(0, 1)])
    assert alt_single > 0 and alt_ties == 0.0
