"""The critical-path local search on temporal schedules, and the ``gnn+ls`` method."""

from __future__ import annotations

import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosched.errors import InputError
from robosched.generators import rng_for
from robosched.generators import temporal as temporal_generator
from robosched.heuristics import temporal_local_search as ls
from robosched.problems import Proximity, TemporalProblem, TemporalTask, Wait
from robosched.problems.coalition import RobotFailure
from robosched.problems.schedule import Assignment, Schedule
from robosched.problems.temporal import Event, STNEdge
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import validate
from tests.helpers.bruteforce_temporal import solve_bruteforce
from tests.learning.test_temporal_gnn import completed_small_instance


def generated(n_tasks: int, n_robots: int, seed: int) -> TemporalProblem:
    return temporal_generator.sample(rng_for(seed, 0), n_tasks, n_robots, f"t{n_tasks}r{n_robots}s{seed}")


def makespan(schedule: Schedule) -> int:
    return max(a.end for a in schedule.assignments)


def test_decoding_a_schedule_by_start_time_never_makes_it_longer() -> None:
    """The claim the search starts from: every valid schedule's start order decodes to
    earliest times that are valid and no later, task by task."""
    checked = 0
    for seed in range(12):
        problem = generated(20, 3, seed=seed)
        first = solve(problem, "edf")
        if first.schedule is None:
            continue
        cp = ls.compile_problem(problem)
        order, robot = ls.initial_solution(cp, first.schedule)
        d = ls.decode(cp, order, robot)
        assert d is not None
        again = ls.to_schedule(cp, robot, d)
        assert validate(problem, again) == []
        given_start = {a.task: a.start for a in first.schedule.assignments}
        assert all(a.start <= given_start[a.task] for a in again.assignments)
        checked += 1
    assert checked >= 6


def edf_start(n_tasks: int, n_robots: int, seed: int) -> tuple[ls.CompiledProblem, list[int], list[int], ls.Decoded]:
    """EDF's schedule of a generated instance as the search's (order, robots) and decoding."""
    problem = generated(n_tasks, n_robots, seed=seed)
    first = solve(problem, "edf")
    assert first.schedule is not None
    cp = ls.compile_problem(problem)
    order, robot = ls.initial_solution(cp, first.schedule)
    base = ls.decode(cp, order, robot)
    assert base is not None
    return cp, order, robot, base


def test_resuming_from_a_snapshot_gives_the_full_decoding() -> None:
    cp, order, robot, base = edf_start(40, 4, seed=5)
    rng = random.Random(0)
    compared = 0
    for cand_order, cand_robot, same_until in ls._neighbours(cp, order, robot, base, rng):
        assert cand_order[:same_until] == order[:same_until]
        assert all(cand_robot[t] == robot[t] for t in order[:same_until])
        full = ls.decode(cp, cand_order, cand_robot)
        part = ls.decode(cp, cand_order, cand_robot, base=base, same_until=same_until)
        assert (full is None) == (part is None)
        if full is not None and part is not None:
            assert (full.key, full.start, full.finish) == (part.key, part.start, part.finish)
            compared += 1
    assert compared > 0


def test_the_cut_off_drops_exactly_the_candidates_that_do_not_beat_the_current_key() -> None:
    cp, order, robot, base = edf_start(30, 3, seed=8)
    for cand_order, cand_robot, same_until in ls._neighbours(cp, order, robot, base, random.Random(1)):
        full = ls.decode(cp, cand_order, cand_robot)
        cut = ls.decode(cp, cand_order, cand_robot, base=base, same_until=same_until, beat=base.key)
        assert (cut is not None) == (full is not None and full.key < base.key)


def test_every_neighbour_keeps_the_waits_in_order() -> None:
    """The moves stay inside each task's wait window, so a neighbour is never dropped for
    breaking a precedence (that would waste the search's time silently)."""
    for seed in range(6):
        problem = generated(30, 3, seed=20 + seed)
        first = solve(problem, "edf")
        if first.schedule is None or not problem.waits:
            continue
        cp = ls.compile_problem(problem)
        order, robot = ls.initial_solution(cp, first.schedule)
        base = ls.decode(cp, order, robot)
        assert base is not None
        for cand_order, _, _ in ls._neighbours(cp, order, robot, base, random.Random(seed)):
            pos = {t: k for k, t in enumerate(cand_order)}
            assert all(pos[p] < pos[t] for t in range(len(cand_order)) for p, _ in cp.preds[t])
        for _ in range(30):
            o, _ = ls._perturbed(cp, order, robot, random.Random(seed))
            pos = {t: k for k, t in enumerate(o)}
            assert sorted(o) == list(range(len(o)))
            assert all(pos[p] < pos[t] for t in range(len(o)) for p, _ in cp.preds[t])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), n_tasks=st.integers(3, 6), n_robots=st.integers(1, 3))
def test_the_search_keeps_schedules_valid_and_never_beats_the_optimum(seed: int, n_tasks: int, n_robots: int) -> None:
    problem = generated(n_tasks, n_robots, seed=seed)
    start = solve(problem, "edf")
    if start.schedule is None:
        return
    out = ls.improve(problem, start.schedule, time_limit=2.0, patience=10, seed=seed)
    assert validate(problem, out.schedule) == []
    assert out.makespan == makespan(out.schedule) <= makespan(start.schedule)
    optimum = solve_bruteforce(problem).makespan
    assert optimum is not None and out.makespan >= optimum


def test_the_search_shortens_a_poor_schedule_on_a_medium_instance() -> None:
    """Not a timing claim: EDF's schedule of a 40-task instance has slack on its critical
    path that the moves remove."""
    improved = 0
    for seed in range(4):
        problem = generated(40, 5, seed=60 + seed)
        start = solve(problem, "edf")
        if start.schedule is None:
            continue
        out = ls.improve(problem, start.schedule, time_limit=5.0, patience=20)
        assert validate(problem, out.schedule) == []
        improved += out.makespan < makespan(start.schedule)
        times = [m for _, m in out.trace]
        assert times == sorted(times, reverse=True) and times[0] == makespan(start.schedule)
    assert improved >= 2


def test_a_deadline_is_never_given_up_for_a_shorter_makespan() -> None:
    """Two tasks on one robot: b has a tight deadline, so b must go first even though a
    first would leave the same makespan; the search must not swap them."""
    problem = TemporalProblem(
        robots=("r",),
        tasks=(TemporalTask("a", {"r": 3}), TemporalTask("b", {"r": 2}, deadline=2)),
        proximity=None,
    )
    start = Schedule((Assignment("b", ("r",), 0, 2), Assignment("a", ("r",), 2, 5)))
    out = ls.improve(problem, start, time_limit=1.0, patience=5)
    assert validate(problem, out.schedule) == []
    assert out.schedule.by_task()["b"].end <= 2


def test_proximity_is_kept_between_robots() -> None:
    """Two robots, two tasks at one location: the search may not run them at once."""
    problem = TemporalProblem(
        robots=("r1", "r2"),
        tasks=(TemporalTask("a", {"r1": 3, "r2": 3}, location=(1, 1)),
               TemporalTask("b", {"r1": 3, "r2": 3}, location=(1, 1))),
        proximity=Proximity(threshold=1),
    )
    start = Schedule((Assignment("a", ("r1",), 0, 3), Assignment("b", ("r1",), 3, 6)))
    out = ls.improve(problem, start, time_limit=1.0, patience=5)
    assert validate(problem, out.schedule) == [] and out.makespan == 6


def test_general_stn_edges_are_outside_the_decoder() -> None:
    tasks = (TemporalTask("a", {"r": 1}), TemporalTask("b", {"r": 1}))
    assert ls.supported(TemporalProblem(("r",), tasks, waits=(Wait("a", "b", 1),)))
    assert ls.supported(TemporalProblem(("r",), tasks, failures=(RobotFailure("r", 10),)))
    edge = STNEdge(Event("a", "start"), Event("b", "start"), 5)
    assert not ls.supported(TemporalProblem(("r",), tasks, stn_edges=(edge,)))
    with pytest.raises(ValueError):
        ls.compile_problem(TemporalProblem(("r",), tasks, stn_edges=(edge,)))


def test_a_failing_robot_ends_its_tasks_by_the_failure() -> None:
    """r1 is fast but fails at 4: it can take one of the two 3-long tasks, not both. The
    greedy start puts both on it (it finishes each first); the search moves one to r2."""
    problem = TemporalProblem(
        robots=("r1", "r2"),
        tasks=(TemporalTask("a", {"r1": 3, "r2": 5}), TemporalTask("b", {"r1": 3, "r2": 5})),
        proximity=None,
        failures=(RobotFailure("r1", 4),),
    )
    out = ls.repair(problem, time_limit=1.0, patience=5)
    assert out.schedule is not None and validate(problem, out.schedule) == [] and out.makespan == 5
    on = {a.task: a.robots[0] for a in out.schedule.assignments}
    assert sorted(on.values()) == ["r1", "r2"]
    bad = Schedule((Assignment("a", ("r1",), 0, 3), Assignment("b", ("r2",), 0, 5)))
    assert ls.improve(problem, bad, time_limit=1.0, patience=5).makespan == 5


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), fail_at=st.integers(1, 30))
def test_schedules_with_a_robot_failure_stay_valid(seed: int, fail_at: int) -> None:
    base = generated(5, 2, seed=seed)
    problem = TemporalProblem(base.robots, base.tasks, base.waits, (), base.proximity, base.name,
                              failures=(RobotFailure(base.robots[0], fail_at),))
    optimum = solve_bruteforce(problem).makespan
    out = ls.repair(problem, time_limit=1.0, patience=20, seed=seed)
    if out.schedule is not None:
        assert validate(problem, out.schedule) == []
        assert optimum is not None and out.makespan >= optimum


# ---------------------------------------------------------------- the gnn+ls method
def test_gnn_ls_is_never_worse_than_gnn_and_its_trace_runs_down() -> None:
    problem, first = completed_small_instance()
    result = solve(problem, "gnn+ls", time_limit=5)
    assert result.status is Status.FEASIBLE and validate(problem, result.schedule) == []
    assert result.objective <= first.objective
    assert result.metrics["gnn_makespan"] == first.objective
    assert result.trace[0].stage == "gnn"
    values = [p.objective for p in result.trace]
    assert values == sorted(values, reverse=True) and values[-1] == result.objective
    times = [p.time for p in result.trace]
    assert times == sorted(times)


def test_gnn_ls_keeps_the_gnn_schedule_where_the_decoder_does_not_apply() -> None:
    problem, _ = completed_small_instance()
    loose = STNEdge(Event(None, "start"), Event(problem.tasks[0].id, "start"), 10**6)
    with_edge = TemporalProblem(problem.robots, problem.tasks, problem.waits, (loose,), problem.proximity,
                                problem.name)
    result = solve(with_edge, "gnn+ls", time_limit=5)
    if result.schedule is None:  # the GNN may read the extra edge differently; then it fails alone
        assert result.status is not Status.FEASIBLE
        return
    assert "does not cover" in result.message
    assert validate(with_edge, result.schedule) == []


def test_gnn_ls_options_are_checked() -> None:
    problem, _ = completed_small_instance()
    with pytest.raises(InputError, match="patience"):
        solve(problem, "gnn+ls", patience=0)
    with pytest.raises(InputError, match="has no option handoff"):
        solve(problem, "gnn+ls", handoff="hint")


def test_gnn_ls_falls_back_to_the_policys_sampled_rollouts_at_a_dead_end(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where the deterministic rollout dead-ends (simulated here), the sampled rollouts of
    the same policy are asked, within their share of the limit, and their schedule gives
    the search its start, and the result says so. The sampled rollouts stand in with the
    policy's own schedule, so the test reads the hand-off's choice whatever the machine's
    load (their search is tested in tests/learning/test_temporal_sampling.py)."""
    from robosched.learning.temporal import policy
    from robosched.learning.temporal.pipelines import ls
    from robosched.result import Result

    problem, completed = completed_small_instance()
    budgets: list[float] = []

    def dead_end(p: TemporalProblem, *_: object, **__: object) -> Result:
        return Result(status=Status.UNKNOWN, method="gnn", kind="temporal", instance=p.name, message="dead end")

    def sampled(p: TemporalProblem, *, time_limit: float, **_: object) -> Result:
        budgets.append(time_limit)
        return completed

    monkeypatch.setattr(policy, "solve", dead_end)
    monkeypatch.setattr(policy, "solve_sampled", sampled)
    result = solve(problem, "gnn+ls", time_limit=5)
    assert result.status is Status.FEASIBLE and validate(problem, result.schedule) == []
    assert result.metrics["start"] == "gnn-sampled"
    assert len(budgets) == 1 and 0.05 < budgets[0] <= 5 * ls.FALLBACK_SHARE
    assert result.objective <= completed.objective


def test_gnn_cpsat_can_polish_the_gnn_schedule_before_cpsat() -> None:
    problem, first = completed_small_instance()
    result = solve(problem, "gnn+cpsat", time_limit=5, polish=True)
    assert result.status.has_schedule and validate(problem, result.schedule) == []
    assert result.metrics["gnn_makespan"] == first.objective
    assert result.objective <= result.metrics["polished_makespan"] <= first.objective
    stages = [p.stage for p in result.trace]
    assert stages[0] == "gnn" and set(stages) <= {"gnn", "ls", "cpsat"}
    assert stages.index("cpsat") > max((k for k, s in enumerate(stages) if s == "ls"), default=0)
    with pytest.raises(InputError, match="polish"):
        solve(problem, "gnn+cpsat", polish="yes")
    short = solve(problem, "gnn+cpsat", time_limit=5, polish=True, polish_share=0.01)
    assert short.status.has_schedule and validate(problem, short.schedule) == []
    assert short.objective <= short.metrics["polished_makespan"] <= first.objective
    assert short.metrics["polish_share"] == 0.01 and result.metrics["polish_share"] == 0.1  # the hint's default
    for bad in (0, 1.5, True, "0.1"):
        with pytest.raises(InputError, match="polish_share"):
            solve(problem, "gnn+cpsat", polish_share=bad)


def test_repair_finds_schedules_from_scratch_and_never_beats_the_optimum() -> None:
    """The greedy start may miss deadlines; the lateness in the key drives the same moves
    to a schedule. On tiny instances the brute force says which are feasible."""
    feasible = found = 0
    for seed in range(16):
        problem = generated(5, 2, seed=300 + seed)
        optimum = solve_bruteforce(problem).makespan
        out = ls.repair(problem, time_limit=2.0, patience=20, seed=seed)
        if optimum is None:
            assert out.schedule is None  # nothing can meet every deadline
            continue
        feasible += 1
        if out.schedule is not None:
            found += 1
            assert validate(problem, out.schedule) == []
            assert out.makespan == makespan(out.schedule) >= optimum
    assert feasible >= 8 and found == feasible


def test_repair_meets_a_deadline_that_the_greedy_start_misses() -> None:
    """One robot. y (deadline 3) waits for x (no deadline), and z has deadline 4. Earliest
    deadline first among the ready tasks runs z, then x, then y, which ends at 4, late;
    the search puts x and y first."""
    problem = TemporalProblem(
        robots=("r",),
        tasks=(TemporalTask("z", {"r": 2}, deadline=4), TemporalTask("x", {"r": 1}),
               TemporalTask("y", {"r": 1}, deadline=3)),
        waits=(Wait("x", "y", 0),),
        proximity=None,
    )
    cp = ls.compile_problem(problem)
    order, robot = ls.greedy_start(cp)
    assert [cp.ids[t] for t in order] == ["z", "x", "y"]
    start = ls.decode(cp, order, robot)
    assert start is not None and start.late == 1
    out = ls.repair(problem, time_limit=1.0, patience=5)
    assert out.schedule is not None and validate(problem, out.schedule) == [] and out.makespan == 4


def test_gnn_ls_repairs_a_greedy_start_when_no_rollout_completes(monkeypatch: pytest.MonkeyPatch) -> None:
    from robosched.learning.temporal import policy
    from robosched.result import Result

    problem, _ = completed_small_instance()

    def dead_end(p: TemporalProblem, *_: object, **__: object) -> Result:
        return Result(status=Status.UNKNOWN, method="gnn", kind="temporal", instance=p.name, message="dead end")

    monkeypatch.setattr(policy, "solve", dead_end)
    monkeypatch.setattr(policy, "solve_sampled", dead_end)
    result = solve(problem, "gnn+ls", time_limit=5)
    assert result.status is Status.FEASIBLE and validate(problem, result.schedule) == []
    assert result.metrics["start"] == "repair" and result.trace and result.trace[0].stage == "ls"


def test_gnn_cpsat_polishes_by_default_from_lns_size(monkeypatch: pytest.MonkeyPatch) -> None:
    """The polish is the default from ``cpsat_temporal.LNS_FROM_TASKS`` tasks where CP-SAT's
    LNS follows the hint (one worker) or under the bound hand-off (``pipeline.scale_defaults``),
    not below it; the network is ``gnn``'s default
    for the size (the distilled one from ``policy.FAST_FROM_TASKS`` tasks on); the
    caller's choice wins."""
    from robosched.learning.temporal import policy
    from robosched.learning.temporal.pipelines import cpsat as pipeline

    problem, _ = completed_small_instance()
    assert len(problem.tasks) < policy.FAST_FROM_TASKS
    small = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1)
    assert "polished_makespan" not in small.metrics and "ls" not in {p.stage for p in small.trace}
    assert small.metrics["checkpoint"] == "default"
    monkeypatch.setattr(pipeline.cpsat_temporal, "LNS_FROM_TASKS", len(problem.tasks))
    monkeypatch.setattr(policy, "FAST_FROM_TASKS", len(problem.tasks))
    large = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1)
    assert "polished_makespan" in large.metrics and validate(problem, large.schedule) == []
    assert large.metrics["checkpoint"] == "fast"  # the narrow network from FAST_FROM_TASKS tasks on
    named = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1, checkpoint="default")
    assert named.metrics["checkpoint"] == "default"
    off = solve(problem, "gnn+cpsat", time_limit=2.0, threads=1, polish=False)
    assert "polished_makespan" not in off.metrics
    two = solve(problem, "gnn+cpsat", time_limit=2.0, threads=2)  # the hint on 2 workers: CP-SAT's portfolio
    assert "polished_makespan" not in two.metrics and two.metrics["handoff"] == "hint"
    monkeypatch.setattr(pipeline, "BOUND_FROM_TASKS_PER_ROBOT", 1)
    bound = solve(problem, "gnn+cpsat", time_limit=2.0, threads=2)  # the bound hand-off: polished on any workers
    assert "polished_makespan" in bound.metrics and bound.metrics["handoff"] == "bound"


def test_gnn_cpsat_starts_from_a_repaired_schedule_when_the_rollout_dead_ends(monkeypatch: pytest.MonkeyPatch) -> None:
    """Where the polish is on (here: the threshold lowered to this instance) and the
    rollout dead-ends, CP-SAT is hinted with the search's repair of a greedy start rather
    than running cold; the result says so."""
    from robosched.learning.temporal import policy
    from robosched.learning.temporal.pipelines import cpsat as pipeline
    from robosched.result import Result

    problem, _ = completed_small_instance()

    def dead_end(p: TemporalProblem, *_: object, **__: object) -> Result:
        return Result(status=Status.UNKNOWN, method="gnn", kind="temporal", instance=p.name, message="dead end")

    monkeypatch.setattr(policy, "solve", dead_end)
    monkeypatch.setattr(pipeline.cpsat_temporal, "LNS_FROM_TASKS", len(problem.tasks))
    result = solve(problem, "gnn+cpsat", time_limit=3.0, threads=1)
    assert result.status.has_schedule and validate(problem, result.schedule) == []
    assert result.metrics["start"] == "repair" and "repair" in result.message
    assert result.trace[0].stage == "ls" and result.objective <= result.trace[0].objective
