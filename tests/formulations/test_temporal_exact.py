"""Exact temporal models: CP-SAT and MILP agree on proven optima, warm starts, infeasibility."""

from __future__ import annotations

import itertools
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from robosched.analysis.temporal import explain_infeasibility, greedy_cliques, safe_horizon
from robosched.errors import InputError
from robosched.formulations.cpsat import temporal as cpsat_temporal
from robosched.formulations.milp import temporal as milp_temporal
from robosched.generators.temporal import sample
from robosched.problems import Assignment, Event, Schedule, STNEdge, TemporalProblem, TemporalTask, Wait
from robosched.result import Status
from robosched.settings import SolveSettings
from robosched.solve import solve
from robosched.validate import validate
from tests.helpers.temporal import task, temporal

BENCH = Path(__file__).resolve().parents[2] / ".." / "shared" / "benchmarks" / "schedulenet-r5t17-00374"
FAST = {"threads": 1}


def local_instance(seed: int) -> TemporalProblem:
    """A ScheduleNet-style instance (8-12 tasks, 2-3 robots), with releases, STN edges and
    some robots unable to do some tasks added, so every constraint type is exercised."""
    rng = np.random.default_rng(seed)
    n, r = int(rng.integers(8, 13)), int(rng.integers(2, 4))
    p = sample(rng, n, r, f"local-{seed}")
    tasks = []
    for t in p.tasks:
        durations = dict(t.durations)
        if len(durations) > 1 and rng.random() < 0.2:
            durations.pop(str(rng.integers(0, r)), None)
        release = int(rng.integers(1, 12)) if rng.random() < 0.2 else None
        deadline = t.deadline
        if deadline is not None and deadline < (release or 0) + min(durations.values()):
            deadline = None
        tasks.append(replace(t, durations=durations, release=release, deadline=deadline))
    ids = [t.id for t in tasks]
    edges = []
    for _ in range(int(rng.integers(0, 3))):
        a, b = rng.choice(ids, size=2, replace=False)
        kind = rng.integers(0, 3)
        if kind == 0:  # b starts within 15 of a's start
            edges.append(STNEdge(Event(str(a), "start"), Event(str(b), "start"), 15))
        elif kind == 1:  # b finishes at least 2 after a starts
            edges.append(STNEdge(Event(str(b), "finish"), Event(str(a), "start"), -2))
        else:  # b starts no earlier than 3 (an STN release)
            edges.append(STNEdge(Event(str(b), "start"), Event(None), -3))
    return TemporalProblem(p.robots, tuple(tasks), p.waits, tuple(edges), p.proximity, p.name)


def read_00374() -> TemporalProblem:
    if not BENCH.exists():
        pytest.skip(f"benchmark instance not found at {BENCH} (../shared/benchmarks is absent)")
    from robosched.importers.schedulenet import read_schedulenet

    return read_schedulenet(BENCH / "00374")


# ---------------------------------------------------------------------------- agreement
@pytest.mark.parametrize("seed", range(22))
def test_cpsat_and_milp_agree_on_the_proven_optimum(seed: int) -> None:
    p = local_instance(seed)
    a = solve(p, "cpsat", time_limit=20, **FAST)
    b = solve(p, "milp", time_limit=30, **FAST)
    assert a.status in (Status.OPTIMAL, Status.INFEASIBLE), a.message
    assert b.status == a.status, (a.status, b.status, b.message)
    if a.status is Status.OPTIMAL:
        assert a.objective == b.objective == a.bound == b.bound
        for r in (a, b):
            assert validate(p, r.schedule) == []
            assert max(x.end for x in r.schedule.assignments) == r.objective
            assert r.trace and r.trace[-1].objective == r.objective
    else:
        assert a.schedule is None and b.schedule is None and a.bound is None
    assert a.solver_status and b.solver_status


def test_00374_is_proven_optimal_by_cpsat_and_milp() -> None:
    p = read_00374()
    r = solve(p, "cpsat", time_limit=30, threads=2)
    assert r.status is Status.OPTIMAL
    assert r.objective == r.bound == 34  # Gurobi (900 s, 14 threads) stopped at 35 with bound 23
    assert r.gap == 0
    assert validate(p, r.schedule) == []
    m = solve(p, "milp", time_limit=60, threads=1)
    assert m.status is Status.OPTIMAL and m.objective == 34


# ---------------------------------------------------------------------------- warm starts
def test_cpsat_accepts_a_schedule_as_complete_feasible_hint_and_keeps_it() -> None:
    p = read_00374()
    best = solve(p, "cpsat", time_limit=30, threads=1)
    lines: list[str] = []
    r = cpsat_temporal.solve(p, SolveSettings(time_limit=5, warm_start=best.schedule, threads=1), log_callback=lines.append)
    log = "\n".join(lines)
    assert "The solution hint is complete and is feasible" in log
    first = next(t for t in r.trace if t.objective is not None)
    assert first.objective <= best.objective
    assert r.objective <= best.objective and r.status is Status.OPTIMAL


def test_hint_covers_every_variable() -> None:
    p = local_instance(3)
    built = cpsat_temporal.build(p)
    best = solve(p, "cpsat", time_limit=10, **FAST)
    assert built.hint(best.schedule) == len(p.tasks)
    proto = built.model.proto
    n_vars = len(proto.variables)
    assert sorted(proto.solution_hint.vars) == list(range(n_vars))
    built.hint(best.schedule)  # re-hinting clears the old hint first
    assert len(built.model.proto.solution_hint.vars) == n_vars


def test_milp_warm_start_is_a_complete_start_and_returns_it() -> None:
    p = read_00374()
    best = solve(p, "cpsat", time_limit=30, threads=1)
    m = milp_temporal.build(p, horizon=int(best.objective))
    assert milp_temporal.set_start(m, p, best.schedule)
    unset = [v.name for v in m.component_data_objects(ctype=__import__("pyomo.environ").environ.Var) if v.value is None]
    assert unset == []
    r = solve(p, "milp", time_limit=20, threads=1, warm_start=best.schedule)
    assert r.objective is not None and r.objective <= best.objective
    first = next(t for t in r.trace if t.objective is not None)
    assert first.objective <= best.objective


def test_invalid_warm_start_does_not_narrow_the_horizon() -> None:
    p = local_instance(5)
    opt = solve(p, "cpsat", time_limit=10, **FAST)
    assert opt.status is Status.OPTIMAL
    # a "schedule" that is too short to be valid (everything at time 0 on robot 0)
    bogus = Schedule(tuple(replace(a, start=0, end=1) for a in opt.schedule.assignments))
    assert validate(p, bogus)
    for method in ("cpsat", "milp"):
        r = solve(p, method, time_limit=20, warm_start=bogus, **FAST)
        assert r.status is Status.OPTIMAL and r.objective == opt.objective


# ---------------------------------------------------------------------------- infeasibility
def _chain_problem(deadline: int) -> TemporalProblem:
    return temporal(
        (task("a", {"0": 4, "1": 5}), task("b", {"0": 3}), task("c", {"1": 2}, deadline=deadline)),
        waits=[("a", "b", 1), ("b", "c", 2)],
    )


def test_deadline_below_chain_finish_is_explained() -> None:
    p = _chain_problem(deadline=11)  # earliest finish of c: 4 + 1 + 3 + 2 + 2 = 12
    for method in ("cpsat", "milp"):
        r = solve(p, method, time_limit=5, **FAST)
        assert r.status is Status.INFEASIBLE
        assert "deadline 11 of task 'c'" in r.message and "a -> b -> c" in r.message and "12" in r.message
        assert r.schedule is None
    assert solve(_chain_problem(deadline=12), "cpsat", time_limit=5, **FAST).objective == 12


def test_negative_stn_cycle_is_named() -> None:
    # a must finish within 3 of b's start, but b waits 5 after a finishes
    p = temporal(
        (task("a", {"0": 2}), task("b", {"1": 2})),
        waits=[("a", "b", 5)],
        edges=[STNEdge(Event("a", "finish"), Event("b", "start"), 3)],
    )
    reason = explain_infeasibility(p)
    assert reason is not None and "negative cycle" in reason
    assert "wait a->b >= 5" in reason and "stn b:start - a:finish <= 3" in reason
    r = solve(p, "cpsat", time_limit=5, **FAST)
    assert r.status is Status.INFEASIBLE and "wait a->b >= 5" in r.message


def test_robot_and_proximity_infeasibility_is_proved_by_both_models() -> None:
    # the STN alone is fine, but two tasks in the same cell cannot both finish by 3
    p = TemporalProblem(
        robots=("0", "1"),
        tasks=(
            TemporalTask("a", {"0": 2, "1": 2}, deadline=3, location=(1, 1)),
            TemporalTask("b", {"0": 2, "1": 2}, deadline=3, location=(1, 2)),
        ),
    )
    assert explain_infeasibility(p) is None
    for method in ("cpsat", "milp"):
        r = solve(p, method, time_limit=10, **FAST)
        assert r.status is Status.INFEASIBLE, (method, r.message)
        assert r.bound is None and r.schedule is None
    assert "deadlines cannot all be met together: a <= 3, b <= 3" in solve(p, "cpsat", time_limit=10, **FAST).message


def test_deadline_core_is_small_and_only_claimed_when_it_explains() -> None:
    tasks = [TemporalTask(str(i), {"0": 2, "1": 2}, deadline=3 if i < 3 else None, location=(1.0, 1.0)) for i in range(5)]
    tasks[2] = TemporalTask("2", {"0": 2, "1": 2}, deadline=40, location=(1.0, 1.0))  # a harmless deadline
    p = TemporalProblem(("0", "1"), tuple(tasks))
    core = cpsat_temporal.deadline_core(p)
    assert core == ["0", "1"]
    # infeasible without any deadline (two tasks in one cell forced to start together): no claim
    q = TemporalProblem(
        ("0", "1"),
        (TemporalTask("a", {"0": 2}, deadline=30, location=(1, 1)), TemporalTask("b", {"1": 2}, location=(1, 1))),
        stn_edges=(STNEdge(Event("a", "start"), Event("b", "start"), 0), STNEdge(Event("b", "start"), Event("a", "start"), 0)),
    )
    assert cpsat_temporal.deadline_core(q) is None
    r = solve(q, "cpsat", time_limit=10, **FAST)
    assert r.status is Status.INFEASIBLE and "deadline" not in r.message


# ---------------------------------------------------------------------------- API, options
def test_custom_constraint_on_the_built_model() -> None:
    p = read_00374()
    base = solve(p, "cpsat", time_limit=20, threads=1)
    used = {a.robots[0] for a in base.schedule.assignments}
    banned = sorted(used)[0]
    built = cpsat_temporal.build(p)
    for t in p.tasks:
        built.model.add(built.presence[t.id, banned] == 0)  # robot `banned` is out of order
    r = cpsat_temporal.solve_model(built, time_limit=20, threads=1)
    assert r.status is Status.OPTIMAL
    assert all(a.robots[0] != banned for a in r.schedule.assignments)
    assert validate(p, r.schedule) == []
    assert r.objective >= base.objective

    m = milp_temporal.build(p)
    for t in p.tasks:
        m.x[t.id, banned].fix(0)
    rm = milp_temporal.solve_model(m, p, time_limit=60, threads=1)
    assert rm.status is Status.OPTIMAL and rm.objective == r.objective
    assert all(a.robots[0] != banned for a in rm.schedule.assignments)


def test_solver_options_pass_through_and_bad_ones_are_named() -> None:
    p = local_instance(1)
    r = solve(p, "cpsat", time_limit=10, threads=1, relative_gap_limit=0.9)
    assert r.status in (Status.OPTIMAL, Status.FEASIBLE)
    if r.status is Status.FEASIBLE:
        assert r.solver_status == "OPTIMAL" and "gap" in r.message
    with pytest.raises(InputError, match="not_a_param"):
        solve(p, "cpsat", time_limit=1, not_a_param=3)
    with pytest.raises(InputError, match="solver"):
        solve(p, "milp", time_limit=1, solver="no-such-solver")


def test_time_limited_run_keeps_the_bound() -> None:
    rng = np.random.default_rng(7)
    p = sample(rng, 45, 5, "medium")
    r = solve(p, "cpsat", time_limit=0.3, threads=1)
    assert r.status in (Status.OPTIMAL, Status.FEASIBLE, Status.UNKNOWN, Status.INFEASIBLE)
    if r.status is not Status.INFEASIBLE:
        assert r.bound is not None and r.bound > 0
    if r.status is Status.FEASIBLE:
        assert r.objective >= r.bound and "time limit" in r.message
        assert r.gap is not None


def test_helpers() -> None:
    assert greedy_cliques(list("abcd"), [("a", "b"), ("b", "c"), ("a", "c"), ("c", "d")]) == [("a", "b", "c"), ("c", "d")]
    p = _chain_problem(deadline=40)
    assert safe_horizon(p) >= 12
    with pytest.raises(InputError, match="horizon"):
        cpsat_temporal.build(p, horizon=-1)


# ---------------------------------------------------------------------------- brute force
def brute_force_optimum(p: TemporalProblem) -> int | None:
    """Exhaustive: every robot choice x every start order; earliest times of the STN.

    Any feasible schedule, sorted by start, orders its clashing pairs like some
    permutation, and that STN's earliest solution is no longer: so this is the optimum.
    """
    from robosched.stn import TemporalSTN

    ids = list(p.task_ids)
    prox = {frozenset(x) for x in p.conflicting_pairs()}
    best = None
    for robots in itertools.product(*(sorted(p.task(t).durations) for t in ids)):
        assign = dict(zip(ids, robots))
        base = TemporalSTN.from_problem(p, assign)
        if not base.is_consistent():
            continue
        for perm in itertools.permutations(ids):
            stn = base.copy()
            ok = True
            for i, a in enumerate(perm):
                for b in perm[i + 1 :]:
                    if (assign[a] == assign[b] or frozenset((a, b)) in prox) and not stn.add_precedence(a, b):
                        ok = False
                        break
                if not ok:
                    break
            if ok:
                times = stn.earliest_times()
                ms = round(max(times[f"{t}:finish"] for t in ids))
                best = ms if best is None else min(best, ms)
    return best


@pytest.mark.parametrize("seed", range(12))
def test_both_models_match_brute_force_on_tiny_instances(seed: int) -> None:
    rng = np.random.default_rng(1000 + seed)
    n = int(rng.integers(3, 6))
    tasks = []
    for i in range(n):
        durations = {r: int(rng.integers(1, 6)) for r in ("0", "1") if rng.random() < 0.8} or {"0": 2}
        release = int(rng.integers(0, 5)) if rng.random() < 0.3 else None
        lo = (release or 0) + min(durations.values())
        deadline = int(rng.integers(lo, lo + 10)) if rng.random() < 0.4 else None
        tasks.append(TemporalTask(str(i), durations, deadline, release, (float(rng.integers(1, 3)), 1.0)))
    waits = [Wait(str(i), str(j), int(rng.integers(0, 4))) for i in range(n) for j in range(i + 1, n) if rng.random() < 0.2]
    edges = []
    if rng.random() < 0.5:
        edges.append(STNEdge(Event("0", "start"), Event(str(n - 1), "finish"), int(rng.integers(3, 15))))
    p = TemporalProblem(("0", "1"), tuple(tasks), tuple(waits), tuple(edges))
    expected = brute_force_optimum(p)
    for method in ("cpsat", "milp"):
        r = solve(p, method, time_limit=10, **FAST)
        if expected is None:
            assert r.status is Status.INFEASIBLE, (method, r)
        else:
            assert r.status is Status.OPTIMAL and r.objective == expected, (method, r.objective, expected)


def test_docstring_examples_of_custom_objectives_run() -> None:
    """The module docstrings' examples: a side constraint and makespan + total finish time."""
    import pyomo.environ as pyo

    p = read_00374()
    m = cpsat_temporal.build(p)
    m.model.add(m.start["7"] >= 10).only_enforce_if(m.presence["7", "2"])
    m.model.minimize(10 * m.makespan + sum(m.end.values()))
    r = cpsat_temporal.solve_model(m, time_limit=20, threads=1)
    assert r.status in (Status.OPTIMAL, Status.FEASIBLE)
    rows = r.schedule.by_task()
    assert rows["7"].robots != ("2",) or rows["7"].start >= 10
    ms = max(a.end for a in r.schedule.assignments)
    assert r.objective == 10 * ms + sum(a.end for a in r.schedule.assignments)
    assert validate(p, r.schedule) == []

    mm = milp_temporal.build(p)
    mm.x["7", "2"].fix(0)
    mm.makespan_obj.deactivate()
    mm.custom = pyo.Objective(expr=10 * mm.Cmax + sum(mm.e[t] for t in mm.TASKS))
    rm = milp_temporal.solve_model(mm, p, time_limit=10, threads=1, mip_rel_gap=0.1)
    assert rm.schedule is not None and rm.schedule.by_task()["7"].robots != ("2",)
    assert validate(p, rm.schedule) == []


def test_milp_start_heuristic_option() -> None:
    p = read_00374()
    r = solve(p, "milp", time_limit=30, threads=1, start_heuristic="tercio")
    assert r.status is Status.OPTIMAL and r.objective == 34
    with pytest.raises(InputError, match="method"):
        solve(p, "milp", time_limit=5, threads=1, start_heuristic="no-such-method")


def test_gurobi_reference_schedule_is_feasible_here_and_not_better() -> None:
    """ScheduleNet's Gurobi output (robot sequences + global start order), re-timed by the
    STN, passes our validator with makespan 35: the same semantics, and 34 < 35 is real."""
    from robosched.stn import TemporalSTN

    p = read_00374()
    ref = BENCH / "gurobi"
    robot, seqs = {}, {}
    for r in p.robots:
        seqs[r] = (ref / f"00374_{r}.txt").read_text().split()
        robot.update(dict.fromkeys(seqs[r], r))
    pos = {t: i for i, t in enumerate((ref / "00374_w.txt").read_text().split())}
    stn = TemporalSTN.from_problem(p, robot)
    for seq in seqs.values():
        assert all(stn.add_precedence(a, b) for a, b in itertools.pairwise(seq))
    for a, b in p.conflicting_pairs():
        first, second = (a, b) if pos[a] < pos[b] else (b, a)
        assert stn.add_precedence(first, second)
    times = stn.earliest_times()
    rows = [Assignment(t, (robot[t],), round(times[f"{t}:start"]), round(times[f"{t}:finish"])) for t in p.task_ids]
    sched = Schedule(tuple(rows))
    assert validate(p, sched) == []
    assert max(a.end for a in rows) == 35


def test_zero_length_tasks_do_not_hide_inside_others() -> None:
    """A zero-duration task inside another on its robot (or in proximity) is a clash."""
    p = TemporalProblem(
        robots=("0",),
        tasks=(
            TemporalTask("long", {"0": 6}),
            TemporalTask("point", {"0": 0}, release=2, deadline=4),
            TemporalTask("near", {"0": 0}, release=1, location=(1, 1)),
            TemporalTask("other", {"0": 0}, location=(1, 2)),
        ),
        waits=(Wait("other", "near", 0),),
    )
    results = [solve(p, m, time_limit=10, **FAST) for m in ("cpsat", "milp")]
    assert [r.status for r in results] == [Status.OPTIMAL, Status.OPTIMAL]
    assert results[0].objective == results[1].objective == 8  # point at 2, long in [2, 8) (touching is fine)
    best = results[0].schedule
    built = cpsat_temporal.build(p)
    built.hint(best)
    assert len(built.model.proto.solution_hint.vars) == len(built.model.proto.variables)
    inside = TemporalProblem(
        robots=("0",),
        tasks=(TemporalTask("long", {"0": 6}, deadline=6), TemporalTask("point", {"0": 0}, release=3, deadline=3)),
    )
    for m in ("cpsat", "milp"):  # the point at 3 would sit inside [0, 6): impossible
        assert solve(inside, m, time_limit=10, **FAST).status is Status.INFEASIBLE


def test_repair_times_keeps_robots_and_order_and_is_no_longer() -> None:
    p = read_00374()
    best = solve(p, "cpsat", time_limit=20, threads=1)
    rows = best.schedule.by_task()
    robot = {t: rows[t].robots[0] for t in p.task_ids}
    fuzzy = {t: rows[t].start + 0.4 for t in p.task_ids}  # off-lattice times, same order
    fixed = milp_temporal.repair_times(p, robot, fuzzy)
    assert fixed is not None and validate(p, fixed) == []
    assert {a.task: a.robots[0] for a in fixed.assignments} == robot
    assert max(a.end for a in fixed.assignments) <= best.objective
