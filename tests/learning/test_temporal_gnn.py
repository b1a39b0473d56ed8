"""The temporal RoboGNN scheduler: state, network, rollout, checkpoint, training, methods."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosched.errors import InputError
from robosched.generators import generate, rng_for
from robosched.generators import temporal as temporal_generator
from robosched.learning.temporal import policy
from robosched.learning.temporal.experts import Expert, decompose, expert_dataset
from robosched.learning.temporal.network import RoboGNN, collate
from robosched.learning.temporal.rollout import greedy_rollout, rollout
from robosched.learning.temporal.state import NODE_FEATURES, ScheduleState
from robosched.learning.temporal.train import TrainSettings, load_checkpoint, train
from robosched.problems import Proximity, TemporalProblem, TemporalTask
from robosched.problems.schedule import Assignment, Schedule
from robosched.result import Result, Status
from robosched.solve import solve
from robosched.validate import validate
from tests.helpers.temporal import task, temporal


def generated(n_tasks: int, n_robots: int, seed: int) -> TemporalProblem:
    return temporal_generator.sample(rng_for(seed, 0), n_tasks, n_robots, f"t{n_tasks}r{n_robots}s{seed}")


def completed_small_instance() -> tuple[TemporalProblem, Result]:
    """The first of 20 small generated instances the shipped policy completes, and its
    ``gnn`` result: the hand-off tests need a GNN stage that has a schedule."""
    for seed in range(20):
        problem = generated(16, 2, seed=100 + seed)
        first = solve(problem, "gnn")
        if first.status is Status.FEASIBLE:
            return problem, first
    pytest.fail("the shipped policy solved none of 20 small instances")


@pytest.fixture(scope="module")
def random_model() -> RoboGNN:
    torch.manual_seed(0)
    return RoboGNN()


def test_same_weights_score_instances_of_any_size(random_model: RoboGNN) -> None:
    for n, r in ((10, 2), (30, 5)):
        state = ScheduleState(generated(n, r, seed=3))
        g = state.graph()
        assert g.x.shape == (r, 2 * n + 1, NODE_FEATURES)
        q = random_model(collate([g]))
        assert q.shape == (len(g.pairs),) and torch.isfinite(q).all()


def test_batching_does_not_change_q_values(random_model: RoboGNN) -> None:
    g1 = ScheduleState(generated(10, 2, seed=1)).graph()
    g2 = ScheduleState(generated(14, 4, seed=2)).graph()
    with torch.no_grad():
        q1, q2 = random_model(collate([g1])), random_model(collate([g2]))
        both = random_model(collate([g1, g2]))
    torch.testing.assert_close(both, torch.cat([q1, q2]), rtol=1e-4, atol=1e-4)


def test_robot_features_change_the_scores(random_model: RoboGNN) -> None:
    """Robot-specific features matter: the same task scores differently on two robots."""
    state = ScheduleState(generated(12, 3, seed=5))
    state.commit(0, 0)
    g = state.graph()
    with torch.no_grad():
        q = random_model(collate([g])).numpy()
    by_task: dict[int, list[float]] = {}
    for (t, _r), v in zip(g.pairs, q):
        by_task.setdefault(int(t), []).append(float(v))
    assert any(len(v) > 1 and max(v) - min(v) > 1e-6 for v in by_task.values())


def _brute_force_valid(state: ScheduleState, t: int, r: int) -> bool:
    """Appending via the STN's own incremental updates (no shortcut formula)."""
    if state.robot_of[t] >= 0 or not state.can[t, r]:
        return False
    d = float(state.durations[t, r])
    ev = state.stn.events
    s, f = ev[state.s_idx[t]], ev[state.f_idx[t]]
    cons = [(s, f, d), (f, s, -d)]
    before = [state.last[r]] if state.last[r] >= 0 else []
    before += list(np.flatnonzero(state.conflict[t] & (state.robot_of >= 0)))
    cons += [(s, ev[state.f_idx[c]], 0.0) for c in before]
    return state.stn.copy().add_constraints(cons)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(4, 12), r=st.integers(1, 4), steps=st.integers(0, 6))
def test_valid_mask_is_exactly_the_consistent_appends(seed: int, n: int, r: int, steps: int) -> None:
    state = ScheduleState(generated(n, r, seed), lookahead=False)
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        mask = state.valid_mask()
        if not mask.any():
            break
        t, j = map(int, np.argwhere(mask)[rng.integers(mask.sum())])
        state.commit(t, j)
    mask = state.valid_mask()
    D = state.stn.distances
    un = np.flatnonzero(state.robot_of < 0)
    for t, j in itertools.product(un, range(r)):
        # the mask also waits for strict start predecessors; apart from that it is exact
        ready = not any(D[state.s_idx[t], state.s_idx[u]] < 0 for u in un if u != t)
        assert mask[t, j] == (ready and _brute_force_valid(state, t, j)), (t, j)
    # the lookahead only removes pairs
    state.lookahead = True
    assert not (state.valid_mask() & ~mask).any()


def test_lookahead_prunes_a_sure_dead_end() -> None:
    # A (deadline 5) and B are close: after B, A could only start at 5 and end at 10
    problem = temporal(
        (task("B", 5, location=(1, 1)), task("A", 5, deadline=5, location=(1, 2))), proximity=Proximity(1.0)
    )
    plain = ScheduleState(problem, lookahead=False).valid_mask()
    pruned = ScheduleState(problem).valid_mask()
    assert plain[0].all() and not pruned[0].any()  # B first is consistent now, doomed later
    assert pruned[1].all()
    out = greedy_rollout(problem, _FirstPair())
    assert out.schedule is not None and validate(problem, out.schedule) == []


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(3, 14), r=st.integers(1, 4))
def test_rollout_schedules_always_pass_the_validator(random_model: RoboGNN, seed: int, n: int, r: int) -> None:
    problem = generated(n, r, seed)
    out = greedy_rollout(problem, random_model)
    if out.schedule is None:
        assert out.message
    else:
        assert validate(problem, out.schedule) == []
        assert out.makespan == max(a.end for a in out.schedule.assignments)


class _FirstPair(torch.nn.Module):
    """A stand-in policy that always prefers the first valid pair (lowest task index)."""

    def forward(self, batch) -> torch.Tensor:  # type: ignore[no-untyped-def]
        return -torch.arange(batch.act_s.shape[0], dtype=torch.float32)


def test_dead_end_is_reported_not_an_infeasible_schedule() -> None:
    # two close tasks that must both end by 5: consistent as an STN, impossible to order
    problem = temporal(
        (task("A", 5, deadline=5, location=(1, 1)), task("B", 5, deadline=5, location=(1, 1))), proximity=Proximity(1.0)
    )
    out = greedy_rollout(problem, _FirstPair())
    assert out.schedule is None and "dead end" in out.message and "A" in out.message
    res = solve(problem, "gnn")
    assert res.status is Status.UNKNOWN and res.schedule is None and "dead end" in res.message


@pytest.mark.parametrize(("n", "r", "seed"), [(5, 2, 40), (8, 2, 4), (10, 2, 158)])
def test_backtracking_completes_where_greedy_dead_ends(n: int, r: int, seed: int) -> None:
    # instances (found by search) on which the first-pair policy's greedy rollout dead-ends
    problem = generated(n, r, seed)
    greedy = greedy_rollout(problem, _FirstPair())
    assert greedy.schedule is None and "dead end" in greedy.message and greedy.backtracks == 0
    out = rollout(problem, _FirstPair())
    assert out.schedule is not None and out.backtracks >= 1 and out.commits > n
    assert validate(problem, out.schedule) == []
    assert out.makespan == max(a.end for a in out.schedule.assignments)


def test_shipped_policy_recovers_dead_ends_on_medium_r5() -> None:
    recovered = 0
    for problem in generate("temporal", "medium-r5", 10, seed=2026):
        # generous limits: this is about backtracking, and a loaded machine must not turn a
        # slow rollout into a "dead end"
        greedy = solve(problem, "gnn", time_limit=120, max_backtracks=0, checkpoint="default")
        assert greedy.metrics["backtracks"] == 0
        if greedy.status is Status.FEASIBLE:
            continue
        assert greedy.status is Status.UNKNOWN and "dead end" in greedy.message
        res = solve(problem, "gnn", time_limit=120, checkpoint="default")
        if res.status is Status.FEASIBLE:
            assert validate(problem, res.schedule) == [] and res.metrics["backtracks"] >= 1
            recovered += 1
        else:
            assert res.status is Status.UNKNOWN and "max_backtracks" in res.message
    assert recovered >= 1


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n=st.integers(3, 12), r=st.integers(1, 4), budget=st.integers(1, 12))
def test_backtracking_never_returns_an_invalid_schedule(seed: int, n: int, r: int, budget: int) -> None:
    problem = generated(n, r, seed)
    greedy = greedy_rollout(problem, _FirstPair())
    out = rollout(problem, _FirstPair(), max_backtracks=budget)
    if out.schedule is None:
        assert out.message and out.backtracks <= budget and greedy.schedule is None
    else:
        assert validate(problem, out.schedule) == []
    if greedy.schedule is not None:  # no dead end: the search is exactly the greedy rollout
        assert out.backtracks == 0 and out.schedule == greedy.schedule


@pytest.mark.parametrize(("preset", "index"), [("small-r5", 8), ("medium-r5", 4)])
def test_backtracking_from_sparse_snapshots_takes_the_same_path(monkeypatch, preset: str, index: int) -> None:
    """The rollout keeps a full state only every ``SNAPSHOT_EVERY`` decision points and
    re-commits the live path's pairs from there on a backtrack. With a snapshot at every
    point (the old scheme), every few, or one only, and with few decision points kept,
    the search takes the same path: the same pairs, backtracks and commits. small-r5-0008
    spends all 20 backtracks; medium-r5-0004 recovers with one that jumps back 14 pairs."""
    from robosched.learning.temporal import rollout as rollout_module

    problem = generate("temporal", preset, index + 1, seed=5150)[index]
    model, _ = policy.load_model(policy.default_checkpoint(problem))
    runs = {}
    for every in (1, 3, 8, 10_000):
        for kept in (64, 5):
            monkeypatch.setattr(rollout_module, "SNAPSHOT_EVERY", every)
            monkeypatch.setattr(rollout_module, "KEPT_DECISIONS", kept)
            out = rollout(problem, model)
            runs[(every, kept)] = (out.order, out.backtracks, out.commits, out.makespan, out.message)
            if out.schedule is not None:
                assert validate(problem, out.schedule) == []
    reference = runs[(1, 64)]
    assert reference[1] >= 1  # the instance does backtrack
    for key, run in runs.items():
        assert run[1:] == runs[(1, key[1])][1:] and run[0] == runs[(1, key[1])][0], key
    assert runs[(8, 64)] == reference


def test_exhausted_search_and_time_limit_are_reported() -> None:
    # A and B close, both due by 5: every order dead-ends, the search runs out of pairs
    problem = temporal(
        (task("A", 5, deadline=5, location=(1, 1)), task("B", 5, deadline=5, location=(1, 1))), proximity=Proximity(1.0)
    )
    out = rollout(problem, _FirstPair(), max_backtracks=50)
    assert out.schedule is None and "dead end" in out.message and "tried every valid pair" in out.message
    hard = generated(8, 3, 115)  # the first-pair policy needs 7 backtracks here
    assert rollout(hard, _FirstPair()).schedule is not None
    few = rollout(hard, _FirstPair(), max_backtracks=1)
    assert few.schedule is None and few.backtracks == 1 and "max_backtracks=1" in few.message
    late = rollout(hard, _FirstPair(), time_limit=0.0)
    assert late.schedule is None and "time limit" in late.message
    with pytest.raises(InputError) as err:
        solve(problem, "gnn", max_backtracks=-1)
    assert err.value.field == "max_backtracks"


def test_inconsistent_temporal_constraints_are_infeasible() -> None:
    problem = temporal((task("1", 4), task("2", 3, deadline=6)), waits=[("1", "2", 1)])
    res = solve(problem, "gnn")
    assert res.status is Status.INFEASIBLE and "wait" in res.message


def test_decompose_replays_the_expert_with_returns() -> None:
    problem = temporal(
        (
            task("1", {"0": 3, "1": 4}, location=(1, 1)),
            task("2", 2, location=(1, 2)),
            task("3", {"0": 5, "1": 1}, location=(3, 3)),
        ),
        waits=[("1", "3", 1)],
        proximity=Proximity(1.0),
    )
    expert = Schedule(
        (Assignment("1", ("0",), 0, 3), Assignment("2", ("1",), 3, 5), Assignment("3", ("1",), 5, 6))
    )
    assert validate(problem, expert) == []
    samples = decompose(problem, expert, gamma=1.0)
    assert len(samples) == 3
    chosen = [tuple(s.graph.pairs[s.expert]) for s in samples]
    assert chosen == [(0, 0), (1, 1), (2, 1)]
    assert samples[0].ret == pytest.approx(-6.0)  # undiscounted return = -final makespan
    assert [s.ret for s in samples] == sorted(s.ret for s in samples)


def test_shipped_checkpoint_loads_safely_and_records_settings() -> None:
    data = torch.load(policy.CHECKPOINT, map_location="cpu", weights_only=True)
    assert data["format"] == "robosched-temporal-gnn" and data["version"] >= 1
    s = data["settings"]
    assert (s["hidden"], s["heads"], s["q_o"], s["alt_weight"]) == (64, 8, 5.0, 0.9)
    assert s["extra"]["train_instances"] > 0 and data["history"]
    assert policy.CHECKPOINT.stat().st_size < 5 * 2**20


def test_gnn_method_on_a_fresh_load() -> None:
    from robosched.learning.checkpoint_io import cached_model

    cached_model.cache_clear()
    problem = generated(18, 3, seed=11)
    res = solve(problem, "gnn")
    assert res.method == "gnn" and res.kind == "temporal"
    if res.status is Status.FEASIBLE:
        assert validate(problem, res.schedule) == [] and res.objective == res.metrics["makespan"]
        assert res.trace and res.trace[0].stage == "gnn"
    else:
        assert res.status is Status.UNKNOWN and res.message


def test_gnn_plus_cpsat_trace_has_both_stages() -> None:
    problem, _ = completed_small_instance()
    res = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1)
    assert res.status.has_schedule and validate(problem, res.schedule) == []
    stages = [p.stage for p in res.trace]
    assert stages[0] == "gnn" and "cpsat" in stages
    times = [p.time for p in res.trace]
    assert times == sorted(times)
    assert res.objective <= res.trace[0].objective


def test_gnn_plus_milp_starts_highs_from_the_gnn_schedule() -> None:
    """The GNN's schedule is the MILP's incumbent from the start; the result is
    never worse than it and its trace begins with the GNN point."""
    problem, gnn = completed_small_instance()
    res = solve(problem, "gnn+milp", time_limit=5.0, threads=1)
    assert res.method == "gnn+milp" and res.status.has_schedule and validate(problem, res.schedule) == []
    assert res.trace[0].stage == "gnn" and res.objective <= gnn.objective
    assert res.metrics["gnn_objective"] == gnn.objective and res.bound is not None and res.bound <= res.objective


def test_training_one_epoch_on_three_instances_is_deterministic(tmp_path) -> None:
    experts = expert_dataset(3, seed=7, cache_dir=tmp_path / "cache", time_limit=1.0, workers=1)
    assert experts and all(isinstance(e, Expert) for e in experts)
    assert len(list((tmp_path / "cache").rglob("*.json"))) == 3  # cached on disk
    s = TrainSettings(epochs=1, seed=3, batch_size=4)
    m1, h1 = train(experts, tmp_path / "a.pt", s, show_progress=False)
    m2, _ = train(experts, tmp_path / "b.pt", TrainSettings(epochs=1, seed=3, batch_size=4), show_progress=False)
    for (k, v1), v2 in zip(m1.state_dict().items(), m2.state_dict().values()):
        torch.testing.assert_close(v1, v2, rtol=0, atol=0, msg=k)
    assert (tmp_path / "a.png").stat().st_size > 0
    data = load_checkpoint(tmp_path / "a.pt")
    assert data["settings"]["seed"] == 3 and len(data["history"]) == 1 == len(h1)
    assert np.isfinite(h1[0]["loss"])


def test_cli_train_temporal(tmp_path) -> None:
    import typer
    from typer.testing import CliRunner

    from robosched.cli.train import register

    app = typer.Typer()

    @app.command()
    def other() -> None:  # a second command keeps typer from collapsing the group
        pass

    register(app)
    out = tmp_path / "m.pt"
    args = ["train", "temporal", "--instances", "3", "--epochs", "1", "--out", str(out)]
    args += ["--cache", str(tmp_path / "c"), "--workers", "1", "--expert-time", "1"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert out.exists() and out.with_suffix(".png").exists()
    assert load_checkpoint(out)["settings"]["extra"]["instances"] == 3


@pytest.mark.parametrize("handoff", ["hint", "bound", "cut", "hint-cut"])
def test_gnn_plus_cpsat_handoffs_return_valid_schedules(handoff: str) -> None:
    problem, first = completed_small_instance()
    res = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1, handoff=handoff)
    assert res.status.has_schedule and validate(problem, res.schedule) == []
    assert res.trace[0].stage == "gnn" and "cpsat" in [p.stage for p in res.trace]
    assert res.objective <= first.objective
    assert res.bound is None or res.bound <= res.objective


def test_gnn_plus_cpsat_cut_proves_an_optimal_gnn_schedule_optimal() -> None:
    # one robot, no waits: every complete schedule without idle time is optimal (makespan 7)
    problem = TemporalProblem(
        robots=("r1",), tasks=(TemporalTask("a", {"r1": 3}), TemporalTask("b", {"r1": 4})), name="one-robot"
    )
    res = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1, handoff="cut")
    assert res.status is Status.OPTIMAL and res.objective == 7 == res.bound
    assert validate(problem, res.schedule) == []


def test_gnn_plus_cpsat_rejects_an_unknown_handoff() -> None:
    with pytest.raises(InputError, match="handoff"):
        solve(generated(10, 2, seed=1), "gnn+cpsat", time_limit=1.0, threads=1, handoff="magic")


# Schedules of the shipped checkpoint (re-frozen when it was retrained with DAgger; task:robot@start,
# robots by index). A speed-up must not change a single choice; re-freeze only when the
# checkpoint itself is retrained.
FROZEN_GNN_SCHEDULES = {
    ("small-r2", 0): "2:0@0 14:1@0 19:1@3 17:0@9 4:1@11 1:0@12 7:1@15 11:0@15 9:0@23 5:1@24 3:1@28 6:0@28 "
                     "15:0@34 10:1@35 18:0@41 8:1@43 16:0@46 13:1@53 12:1@54",
    ("small-r5", 0): "1:1@0 3:2@0 16:4@0 2:3@1 9:2@3 11:1@4 19:2@5 14:2@6 8:0@8 10:3@10 18:1@12 4:0@14 "
                     "12:4@14 13:3@14 6:0@18 17:2@19 5:3@20 15:1@26 7:0@33",
    ("small-r5", 1): "4:4@0 10:2@0 11:3@0 15:0@0 6:4@1 12:2@2 14:1@2 1:1@9 2:4@9 3:0@9 18:2@9 13:2@10 "
                     "7:2@14 8:1@14 17:0@15 16:4@18 19:3@18 9:4@23 5:2@31",
}


@pytest.mark.parametrize(("preset", "index"), sorted(FROZEN_GNN_SCHEDULES))
def test_shipped_policy_schedules_are_frozen(preset: str, index: int) -> None:
    problem = generate("temporal", preset, index + 1, seed=2026)[index]
    model, _ = policy.load_model()
    out = rollout(problem, model, threads=1)
    assert out.schedule is not None
    got = " ".join(f"{a.task}:{a.robots[0]}@{a.start}" for a in out.schedule.assignments)
    assert got == FROZEN_GNN_SCHEDULES[(preset, index)]


def test_fast_scorer_equals_the_training_forward(random_model: RoboGNN) -> None:
    """The compiled inference path gives the training forward's Q values (to float32
    rounding: its sums run in another order) and so the same greedy choice."""
    from robosched.learning.temporal.network import FastScorer

    shipped, _ = policy.load_model()
    for model in (random_model, shipped):
        scorer = FastScorer(model)
        problem = generate("temporal", "small-r5", 1, seed=11)[0]
        state = ScheduleState(problem)
        with torch.inference_mode():
            for _ in range(6):
                g = state.graph()
                q = model(collate([g]))
                fast = scorer(g)
                torch.testing.assert_close(fast, q, rtol=1e-5, atol=1e-4)
                assert int(torch.argmax(fast)) == int(torch.argmax(q))
                t, r = g.pairs[int(torch.argmax(q))]
                state.commit(int(t), int(r))


def test_gnn_plus_cpsat_interleaves_cpsat_after_a_complete_hint_on_large_instances(monkeypatch) -> None:
    """From ``cpsat_temporal.LNS_FROM_TASKS`` tasks on, CP-SAT improves the GNN's complete hint with
    its interleaved (LNS) search, and says so; below it, and when the caller chooses, the
    tree search stays. Either way the result is valid and never worse than the GNN's."""
    from robosched.learning.temporal.pipelines import cpsat as pipeline

    problem, first = completed_small_instance()
    seen: list[object] = []
    real = pipeline.cpsat_temporal.solve

    def spy(*args, **kwargs):  # type: ignore[no-untyped-def]
        seen.append(kwargs.get("interleave_search"))
        return real(*args, **kwargs)

    monkeypatch.setattr(pipeline.cpsat_temporal, "solve", spy)
    small = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1)
    assert small.metrics["cpsat_search"] == "tree" and seen == [None]
    monkeypatch.setattr(pipeline.cpsat_temporal, "LNS_FROM_TASKS", len(problem.tasks))
    large = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1, handoff="hint")  # the default there: "bound"
    # one worker: CP-SAT's LNS neighbourhoods alone first (cpsat_temporal.LNS_SHARE)
    assert large.metrics["cpsat_search"] in ("LNS alone", "LNS alone, then interleaved") and seen[-1] is True
    assert large.status.has_schedule and validate(problem, large.schedule) == []
    assert large.objective <= first.objective
    mixed = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1, handoff="hint", lns_share=0)
    assert mixed.metrics["cpsat_search"] == "interleaved"
    assert mixed.status.has_schedule and validate(problem, mixed.schedule) == []
    chosen = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1, handoff="hint", interleave_search=False)
    assert chosen.metrics["cpsat_search"] == "tree" and seen[-1] is False


def test_gnn_plus_cpsat_hands_over_a_bound_on_large_instances(monkeypatch) -> None:
    """From ``cpsat_temporal.LNS_FROM_TASKS`` tasks, where each robot has
    ``BOUND_FROM_TASKS_PER_ROBOT`` tasks, the default hand-off gives CP-SAT no hint but
    the (polished) GNN makespan as its horizon, and the rollout scores every
    ``pipeline.SCALE_REFRESH`` decisions; elsewhere the hint and a score per decision.
    The caller's choice wins; the result is valid and never worse than the GNN's."""
    from robosched.learning.temporal import policy
    from robosched.learning.temporal.pipelines import cpsat as pipeline

    problem, _ = completed_small_instance()
    calls: list[dict[str, object]] = []
    rollouts: list[object] = []
    real_cpsat, real_gnn = pipeline.cpsat_temporal.solve, policy.solve

    def cpsat_spy(problem, settings, **kwargs):  # type: ignore[no-untyped-def]
        calls.append({**kwargs, "warm_start": settings.warm_start})
        return real_cpsat(problem, settings, **kwargs)

    def gnn_spy(*args, **kwargs):  # type: ignore[no-untyped-def]
        rollouts.append(kwargs.get("refresh"))
        return real_gnn(*args, **kwargs)

    monkeypatch.setattr(pipeline.cpsat_temporal, "solve", cpsat_spy)
    monkeypatch.setattr(pipeline.policy, "solve", gnn_spy)
    small = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1)
    assert (small.metrics["handoff"], small.metrics["refresh"]) == ("hint", 1) and rollouts == [1]
    assert calls[-1]["warm_start"] is not None and "horizon" not in calls[-1]
    monkeypatch.setattr(pipeline.cpsat_temporal, "LNS_FROM_TASKS", len(problem.tasks))
    per_robot = len(problem.tasks) / len(problem.robots)
    monkeypatch.setattr(pipeline, "BOUND_FROM_TASKS_PER_ROBOT", per_robot + 1)  # many robots per task
    assert pipeline.scale_defaults(problem, 1) == ("hint", 1, True)  # polished, CP-SAT's LNS follows the hint
    assert pipeline.scale_defaults(problem, 2) == ("hint", 1, False)  # CP-SAT's portfolio follows the hint
    monkeypatch.setattr(pipeline, "BOUND_FROM_TASKS_PER_ROBOT", per_robot)
    assert pipeline.scale_defaults(problem, 1) == (pipeline.SCALE_HANDOFF, pipeline.SCALE_REFRESH, True) == ("bound", 4, True)
    assert pipeline.scale_defaults(problem, 2) == ("bound", 4, True)
    large = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1)
    assert (large.metrics["handoff"], large.metrics["refresh"]) == ("bound", 4) and rollouts[-1] == 4
    assert large.metrics["polish_share"] == pipeline.BOUND_POLISH_SHARE  # a short polish under the bound
    incumbent = large.metrics.get("polished_makespan", large.metrics["gnn_makespan"])
    assert calls[-1]["warm_start"] is None and calls[-1]["horizon"] == int(incumbent)
    assert large.status.has_schedule and validate(problem, large.schedule) == []
    assert large.objective <= incumbent <= large.metrics["gnn_makespan"]
    assert large.trace[0].stage == "gnn" and large.trace[0].objective == large.metrics["gnn_makespan"]
    chosen = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1, handoff="hint", refresh=2)
    assert (chosen.metrics["handoff"], chosen.metrics["refresh"]) == ("hint", 2) and rollouts[-1] == 2
    assert calls[-1]["warm_start"] is not None and "horizon" not in calls[-1]
