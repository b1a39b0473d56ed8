"""DBGM, the learned coalition scheduler: validity by construction, masks, matching,
determinism, checkpoints, the CP-SAT hand-off, failure adaptation and training."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosched.adapt import adapt, with_failure
from robosched.analysis.coalition import objective_value
from robosched.generators import generate
from robosched.learning import checkpoint_io
from robosched.learning.coalition import policy
from robosched.learning.coalition.network import DBGMNet, FastScorer, collate
from robosched.learning.coalition.rollout import DBGMPolicy, greedy_match, hungarian_match, rollout
from robosched.learning.coalition.state import Static, masked_rewards
from robosched.learning.coalition.train import (
    CHECKPOINT_FORMAT,
    TrainSettings,
    decompose,
    load_checkpoint,
    model_from_checkpoint,
    save,
    train,
)
from robosched.problems import CoalitionProblem, RobotFailure
from robosched.solve import solve
from robosched.validate import validate

ROOT = Path(__file__).resolve().parents[2]
FAILURE_INSTANCE = ROOT / "instances" / "coalition" / "failure-0000.json"


def model() -> DBGMNet:
    return policy.load_model()[0]


def with_random_failure(p: CoalitionProblem, robot: int, time: int) -> CoalitionProblem:
    """``p`` with robot ``robot`` failing at ``time`` (or at its own earlier failure)."""
    return with_failure(p, RobotFailure(p.robots[robot % len(p.robots)].id, time))


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 10_000),
    preset=st.sampled_from(["tiny", "tiny", "failure", "6r-18t"]),
    fail=st.one_of(st.none(), st.tuples(st.integers(0, 9), st.integers(0, 30))),
    matching=st.sampled_from(["greedy", "hungarian"]),
    subteams=st.sampled_from(["needed", "always"]),
)
def test_every_dbgm_schedule_passes_the_validator(seed, preset, fail, matching, subteams) -> None:
    p = generate("coalition", preset, 1, seed=seed)[0]
    if fail is not None:
        p = with_random_failure(p, *fail)
    out, _ = rollout(p, model(), matching=matching, subteams=subteams)
    if out.schedule is not None:
        assert validate(p, out.schedule) == []
        assert {a.task for a in out.schedule.assignments} == {t.id for t in p.tasks}
    else:
        assert out.message


def test_precedence_and_subteams_are_respected_on_the_failure_preset() -> None:
    for p in generate("coalition", "failure", 3, seed=5):
        r = solve(p, "dbgm")
        assert r.status.has_schedule and validate(p, r.schedule) == []
        end = {a.task: a.end for a in r.schedule.assignments}
        start = {a.task: a.start for a in r.schedule.assignments}
        assert all(end[a] <= start[b] for a, b in p.precedence)
        heavy = [t.id for t in p.tasks if t.payload > max(x.payload for x in p.robots)]
        assert heavy and all(len(a.robots) >= 2 for a in r.schedule.assignments if a.task in heavy)


def test_masks_never_allow_an_incapable_team() -> None:
    p = generate("coalition", "6r-18t", 1, seed=3)[0]
    s = Static(p)
    teams = [(r.id,) for r in p.robots] + [tuple(r.id for r in p.robots[:2])]
    ids = [t.id for t in p.tasks]
    mc = s.capability_mask(teams, ids)
    for i, team in enumerate(teams):
        for j, tid in enumerate(ids):
            assert mc[i, j] == p.team_covers(team, tid)
    # an incapable pair slipped into the candidates gets -inf, a capable ready one does not
    bad = next((tid, team) for tid in ids for team in teams[:-1] if not p.team_covers(team, tid))
    good = next((tid, team) for tid in ids for team in teams[:-1] if p.team_covers(team, tid) and not s.preds[tid])
    dec = s.decision(0.0, {}, {}, {}, [bad, good])
    r = masked_rewards(s, dec, np.zeros(2), 0.0, {})
    assert r[0] == -np.inf and np.isfinite(r[1])
    # dependency mask: a successor is masked until its predecessor finished
    if p.precedence:
        a, b = p.precedence[0]
        dep = s.dependency_mask(0.0, {})
        assert not dep[s.index[b]]
        assert s.dependency_mask(5.0, {a: 5.0})[s.index[b]] == all(q == a for q in s.preds[b])
    # every pair the rollout was offered was capable
    for t in (0.0, 3.0):
        assert all(p.team_covers(team, tid) for tid, team in s.offered(t, {}, {}, {}))


def test_matchings_pick_disjoint_pairs() -> None:
    pairs = [("a", ("R1",)), ("a", ("R2",)), ("b", ("R1", "R2")), ("b", ("R3",)), ("c", ("R3",))]
    rewards = np.array([5.0, 1.0, 4.0, 3.0, -np.inf])
    for match in (greedy_match, hungarian_match):
        chosen = match(rewards, pairs)
        tasks = [pairs[k][0] for k in chosen]
        robots = [r for k in chosen for r in pairs[k][1]]
        assert len(tasks) == len(set(tasks)) and len(robots) == len(set(robots))
        assert all(np.isfinite(rewards[k]) for k in chosen)
    assert greedy_match(rewards, pairs) == [0, 3]
    assert sorted(hungarian_match(rewards, pairs)) == [0, 3]


@pytest.mark.parametrize("matching", ["greedy", "hungarian"])
def test_greedy_and_hungarian_both_valid_and_deterministic(matching: str) -> None:
    for p in generate("coalition", "6r-18t", 3, seed=11):
        a = solve(p, "dbgm", matching=matching)
        b = solve(p, "dbgm", matching=matching)
        assert a.status.has_schedule and validate(p, a.schedule) == []
        assert a.schedule.assignments == b.schedule.assignments
        assert a.objective == pytest.approx(objective_value(p, a.schedule))


def test_portfolio_keeps_the_best_variant() -> None:
    for p in generate("coalition", "6r-18t", 2, seed=21):
        one = solve(p, "dbgm")
        best = solve(p, "dbgm", portfolio=True)
        assert validate(p, best.schedule) == [] and best.objective <= one.objective + 1e-9
        assert best.metrics["portfolio"] is True


def test_sampled_rollouts_are_seeded_and_never_worse() -> None:
    p = generate("coalition", "6r-18t", 1, seed=23)[0]
    plain = solve(p, "dbgm", samples=0)
    assert plain.metrics["rollouts"] == 1
    auto = solve(p, "dbgm")  # the default: about 600 task placements of sampling
    assert auto.metrics["rollouts"] == 1 + policy.auto_samples(18) == 32
    assert auto.objective <= plain.objective + 1e-9
    assert [policy.auto_samples(n) for n in (18, 100, 300, 600, 5000)] == [31, 5, 1, 0, 0]
    a = solve(p, "dbgm", samples=8, seed=3)
    b = solve(p, "dbgm", samples=8, seed=3)
    assert validate(p, a.schedule) == [] and a.objective <= plain.objective + 1e-9
    assert a.schedule.assignments == b.schedule.assignments and a.metrics["rollouts"] == 9
    from robosched.errors import InputError

    for bad in ({"samples": -1}, {"samples": 1.5}, {"samples": "many"}, {"noise": 0}):
        with pytest.raises(InputError):
            solve(p, "dbgm", **bad)


def test_unknown_option_is_refused() -> None:
    from robosched.errors import InputError

    p = generate("coalition", "tiny", 1, seed=0)[0]
    with pytest.raises(InputError):
        solve(p, "dbgm", matching="best")


def test_fast_scorer_equals_the_network() -> None:
    p = generate("coalition", "6r-18t", 1, seed=2)[0]
    r = solve(p, "grp")  # any valid schedule gives decision times (CP-SAT's may not come in time on a busy machine)
    m = model()
    f = FastScorer(m)
    for smp in decompose(p, r.schedule, TrainSettings())[:6]:
        d = smp.decision
        with torch.no_grad():
            want = m(collate([d])).numpy()
        assert np.allclose(f(d, FastScorer.adjacency(len(d.x), d.src, d.dst)), want, atol=1e-5)


def test_checkpoint_round_trip_with_weights_only(tmp_path: Path) -> None:
    torch.manual_seed(0)
    net = DBGMNet()
    path = tmp_path / "m.pt"
    save(path, net, TrainSettings(epochs=1), [{"epoch": 1, "loss": 1.0}])
    data = torch.load(path, weights_only=True)  # plain tensors and dicts only
    assert data["format"] == CHECKPOINT_FORMAT and data["version"] >= 1 and "robosched_version" in data
    assert data["settings"]["lam"] == 0.1 and data["settings"]["beta"] == 0.01
    back = model_from_checkpoint(load_checkpoint(path))
    p = generate("coalition", "6r-18t", 1, seed=4)[0]
    a, _ = rollout(p, net)
    b, _ = rollout(p, back)
    assert a.schedule.assignments == b.schedule.assignments
    bad = tmp_path / "other.pt"
    checkpoint_io.save_checkpoint(bad, "something-else", 1, net.state_dict(), {}, [])
    from robosched.errors import InputError

    with pytest.raises(InputError):
        load_checkpoint(bad)


def test_shipped_checkpoint_records_settings_and_validation() -> None:
    import json

    data = load_checkpoint(policy.CHECKPOINT)
    s = data["settings"]
    assert s["lam"] == pytest.approx(0.1) or "lam" in s
    assert s["extra"]["train_instances"] > 0 and data["history"]
    meta = json.loads(policy.CHECKPOINT.with_suffix(".json").read_text())
    assert "validation" in meta and "settings" in meta


def test_dbgm_cpsat_never_worse_and_traces_both_stages() -> None:
    p = generate("coalition", "6r-18t", 1, seed=7)[0]
    # one rollout (never cut short): the default search stops at dbgm+cpsat's share of the limit
    first = solve(p, "dbgm", samples=0)
    both = solve(p, "dbgm+cpsat", time_limit=5, threads=1, samples=0)
    assert both.status.has_schedule and validate(p, both.schedule) == []
    assert both.objective <= first.objective + 1e-9
    stages = [x.stage for x in both.trace]
    assert stages[0] == "dbgm" and "cpsat" in stages
    assert both.trace[0].objective == pytest.approx(first.objective)
    assert both.metrics["dbgm_objective"] == pytest.approx(first.objective)


def test_adapt_with_dbgm_gives_a_validator_clean_plan() -> None:
    from robosched.io import load_problem

    p = load_problem(FAILURE_INSTANCE)
    plan = solve(p, "dbgm").schedule
    replanned = 0
    for robot, at in (("R5", 9), ("R3", 6), ("R6", 0), ("R4", 3), ("R1", 4)):
        failure = RobotFailure(robot, at)
        r = adapt(p, plan, failure, method="dbgm")
        new = with_failure(p, failure)
        if r.status.name == "INFEASIBLE":  # proven: some task needs the failed robot after the failure
            assert "no robot or subteam" in r.message
            continue
        replanned += 1
        assert r.status.has_schedule, r.message
        assert validate(new, r.schedule) == []
        meta = r.schedule.metadata
        by = {a.task: a for a in r.schedule.assignments}
        old = plan.by_task()
        for tid in meta["frozen"]:  # kept tasks keep their robots and times
            assert (by[tid].start, by[tid].robots) == (old[tid].start, old[tid].robots)
        for tid in meta["replanned"]:
            assert by[tid].start >= at
        assert r.method == "adapt:dbgm"
    assert replanned >= 3


def test_adapt_cli_accepts_dbgm(tmp_path: Path) -> None:
    plan, adapted = tmp_path / "plan.json", tmp_path / "adapted.json"
    run = [sys.executable, "-m", "robosched.cli"]
    assert subprocess.run([*run, "solve", str(FAILURE_INSTANCE), "-m", "dbgm", "-o", str(plan)],
                          capture_output=True, check=False).returncode == 0
    out = subprocess.run(
        [*run, "adapt", str(FAILURE_INSTANCE), str(plan), "--robot", "R5", "--at", "9", "-m", "dbgm", "-o",
         str(adapted)], capture_output=True, text=True, check=False,
    )
    assert out.returncode == 0, out.stderr
    from robosched.io import load_problem, load_schedule

    schedule, _ = load_schedule(adapted)
    assert validate(with_failure(load_problem(FAILURE_INSTANCE), RobotFailure("R5", 9)), schedule) == []


def test_decompose_marks_the_expert_pairs() -> None:
    p = generate("coalition", "6r-18t", 1, seed=9)[0]
    r = solve(p, "cpsat", time_limit=5, threads=1)
    samples = decompose(p, r.schedule, TrainSettings(wait=False))
    starts = {a.start for a in r.schedule.assignments}
    assert len(samples) == len(starts)
    assert sum(int(s.expert.sum()) for s in samples) == len(p.tasks)
    for s in samples:
        assert (s.target[s.expert] > 0).all() and (s.target[~s.expert] == 0).all()
    replayed = decompose(p, r.schedule, TrainSettings(teacher="core", wait=False))
    assert sum(int(s.expert.sum()) for s in replayed) == len(p.tasks)
    # waiting: every task is an expert pair where it starts, and earlier wherever it was
    # ready and its team still busy (a reservation, at an expert team with availability > 0)
    waiting = decompose(p, r.schedule, TrainSettings(wait=True))
    started = [(s.decision.pairs[k], s.decision.team_x[k, 6]) for s in waiting for k in np.flatnonzero(s.expert)]
    assert sorted({pair[0] for pair, busy in started if busy == 0}) == sorted(t.id for t in p.tasks)
    assert all(busy > 0 for pair, busy in started if busy != 0)
    assert len(started) >= len(p.tasks)


class _ExpertReplay(DBGMPolicy):
    """Matches exactly the pairs of a given (left-shifted) schedule that are due by now."""

    def __init__(self, problem: CoalitionProblem, schedule, wait: bool) -> None:
        super().__init__(problem, model(), wait=wait)
        self.plan = [(a.start, a.task, tuple(a.robots)) for a in schedule.assignments]

    def _match(self, options):
        due = [(task, team) for start, task, team in sorted(self.plan) if start <= self.t and task not in self.started]
        offered = {(o.task, o.team) for o in options}
        return due if self.wait else [p for p in due if p in offered] or [(options[0].task, options[0].team)]


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_waiting_core_replays_the_expert_exactly(seed: int) -> None:
    """With waits the event core can follow a CP-SAT schedule exactly (left-shifted, so
    never worse); without, it cannot leave a robot idle and often ends worse."""
    from robosched.heuristics.coalition_list import run
    from robosched.learning.coalition.train import left_shifted

    p = generate("coalition", "6r-18t", 1, seed=seed)[0]
    expert = left_shifted(p, solve(p, "cpsat", time_limit=5, threads=1).schedule)
    out = run(p, _ExpertReplay(p, expert, wait=True))
    assert out.schedule is not None and validate(p, out.schedule) == []
    assert sorted((a.task, a.start) for a in out.schedule.assignments) == sorted(
        (a.task, a.start) for a in expert.assignments
    )
    non_delay = run(p, _ExpertReplay(p, expert, wait=False))
    assert objective_value(p, non_delay.schedule) >= objective_value(p, expert) - 1e-9


def test_a_policy_that_waits_with_no_robot_busy_is_stuck_not_looping() -> None:
    from robosched.heuristics.coalition_list import run

    p = generate("coalition", "tiny", 1, seed=0)[0]
    out = run(p, lambda options: None)
    assert out.schedule is None and "waited" in out.message


def test_dagger_labels_complete_the_policy_prefix() -> None:
    """DAgger's expert keeps the policy's prefix, finishes the rest validly, never worse
    than the policy's own completion (its hint), and the samples cover only the rest."""
    from robosched.learning.coalition import dagger
    from robosched.learning.coalition.experts import CoalitionExpert

    p = generate("coalition", "6r-18t", 1, seed=21)[0]
    expert = CoalitionExpert(p, solve(p, "cpsat", time_limit=5, threads=1).schedule, 0.0, True)
    states = dagger.visited_states([expert], model(), 3, np.random.default_rng(0))
    assert 1 <= len(states) <= 3 and all(s.time > 0 for s in states)
    labelled = dagger.label_states(states, expert_time=0.5, workers=1)
    assert len(labelled) == len(states)
    for state, completion in labelled:
        assert validate(p, completion) == []
        rows = {a.task: (tuple(a.robots), a.start) for a in completion.assignments}
        assert all(rows[t] == kept for t, kept in state.frozen.items())
        assert all(start >= state.time for t, (_, start) in rows.items() if t not in state.frozen)
        assert objective_value(p, completion) <= objective_value(p, state.policy_schedule) + 1e-9
        samples = decompose(p, completion, TrainSettings(wait=True), prefix={t: s for t, (_, s) in state.frozen.items()},
                            since=state.time)
        started = {s.decision.pairs[k][0] for s in samples for k in np.flatnonzero(s.expert)
                   if s.decision.team_x[k, 6] == 0}
        assert started == {t.id for t in p.tasks} - set(state.frozen)


def test_training_loss_decreases_on_a_tiny_run(tmp_path: Path) -> None:
    from robosched.learning.coalition.experts import expert_dataset

    experts = expert_dataset(3, seed=0, cache_dir=tmp_path / "cache", preset="tiny", time_limit=0.2, workers=1)
    assert experts
    s = TrainSettings(epochs=6, batch_size=4, seed=1)
    _, history = train(experts, tmp_path / "m.pt", s, show_progress=False)
    assert history[-1]["loss"] < history[0]["loss"]
    assert (tmp_path / "m.png").exists() and (tmp_path / "m.pt").exists()
    _, again = train(experts, tmp_path / "m2.pt", TrainSettings(epochs=6, batch_size=4, seed=1), show_progress=False)
    assert [h["loss"] for h in again] == [h["loss"] for h in history]  # deterministic per seed


@pytest.mark.slow
def test_dbgm_beats_grp_on_6r_18t() -> None:
    ps = generate("coalition", "6r-18t", 20, seed=777)
    dbgm = np.mean([solve(p, "dbgm").objective for p in ps])
    grp = np.mean([solve(p, "grp").objective for p in ps])
    assert dbgm < grp


def test_train_coalition_command_writes_checkpoint_and_curve(tmp_path: Path) -> None:
    from robosched import cli

    out = tmp_path / "m.pt"
    with pytest.raises(SystemExit) as exc:
        cli.main(["train", "coalition", "--instances", "3", "--epochs", "2", "--expert-time", "0.2", "--workers", "1",
                  "--dagger-rounds", "1", "--dagger-states", "2", "--dagger-epochs", "1",
                  "--cache", str(tmp_path / "cache"), "--out", str(out)])
    assert exc.value.code in (0, None)
    data = load_checkpoint(out)
    extra = data["settings"]["extra"]
    assert extra["instances"] == 3 and len(data["history"]) == 3  # 2 epochs of imitation, 1 of DAgger
    assert 1 <= extra["dagger_round_1"]["labelled"] <= 6 and extra["dagger_round_1"]["samples_added"] > 0
    assert out.with_suffix(".png").exists()
    model_from_checkpoint(data)


def test_train_coalition_refuses_an_unknown_preset(tmp_path: Path) -> None:
    from robosched import cli

    with pytest.raises(SystemExit) as exc:
        cli.main(["train", "coalition", "--instances", "2", "--preset", "6r-18t,nope", "--cache", str(tmp_path / "c"),
                  "--out", str(tmp_path / "m.pt")])
    assert exc.value.code == 2 and not (tmp_path / "m.pt").exists()


@pytest.mark.parametrize("value", ["inf", "0"])
def test_train_coalition_refuses_a_bad_expert_time(value: str, tmp_path: Path) -> None:
    from robosched import cli

    with pytest.raises(SystemExit) as exc:
        cli.main(["train", "coalition", "--instances", "1", "--expert-time", value, "--out", str(tmp_path / "m.pt")])
    assert exc.value.code == 2
    assert not (tmp_path / "m.pt").exists()
