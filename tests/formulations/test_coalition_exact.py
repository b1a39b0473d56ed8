"""Coalition exact models (CP-SAT, MILP) and failure adaptation.

The two models are written independently (intervals + no-overlap vs big-M ordering), so
agreeing on the proven optimum of many generated instances, for each objective, is the
main evidence that both model the constraints the validator checks.
"""

from __future__ import annotations

import random

import pytest

from robosched.adapt import adapt, with_failure
from robosched.analysis.coalition import explain_infeasible, objective_scale
from robosched.errors import InputError
from robosched.formulations.cpsat import coalition as cpsat
from robosched.formulations.milp import coalition as milp
from robosched.problems.coalition import CoalitionProblem, CoalitionRobot, CoalitionTask, RobotFailure
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import metrics, validate

CAPS = ("mob", "man")


def generate(seed: int, objective: str = "weighted") -> CoalitionProblem:
    """3-4 robots, 5-7 tasks with payloads U(2, 24) over robots U(2, 20) (so some tasks
    need a subteam), ~25 % of tasks with a predecessor, a failure with p = 0.4."""
    rng = random.Random(seed)
    nr, nt = rng.randint(3, 4), rng.randint(5, 7)
    robots = [
        CoalitionRobot(f"r{i}", rng.choice([{"mob"}, {"man"}, {"mob", "man"}]), rng.randint(2, 20)) for i in range(nr)
    ]
    tasks: list[CoalitionTask] = []
    while len(tasks) < nt:
        t = CoalitionTask(f"t{len(tasks)}", rng.randint(1, 6), rng.choice([{"mob"}, {"man"}, {"mob", "man"}]), rng.randint(2, 24))
        try:
            CoalitionProblem(CAPS, robots, [t])
        except InputError:  # nobody can do it: draw again
            continue
        tasks.append(t)
    prec = [(f"t{rng.randrange(i)}", f"t{i}") for i in range(1, nt) if rng.random() < 0.25]
    fails = [RobotFailure(f"r{rng.randrange(nr)}", rng.randint(4, 12))] if rng.random() < 0.4 else []
    return CoalitionProblem(CAPS, robots, tasks, precedence=prec, failures=fails, objective=objective, name=f"gen{seed}")


SEEDS = list(range(24))


def _both(p: CoalitionProblem):
    a = solve(p, "cpsat", time_limit=10, threads=1)
    b = solve(p, "milp", time_limit=20, threads=1)
    return a, b


def _assert_agree(p: CoalitionProblem, a, b) -> None:
    assert a.status == b.status, (p.name, a.status, b.status, a.message, b.message)
    assert a.status in (Status.OPTIMAL, Status.INFEASIBLE), (p.name, a.status, a.message)
    if a.status is Status.OPTIMAL:
        assert a.objective == pytest.approx(b.objective, abs=1e-9), p.name
        assert a.bound == pytest.approx(a.objective) and b.bound == pytest.approx(b.objective)
        for r in (a, b):
            assert validate(p, r.schedule) == []
            m = metrics(p, r.schedule)
            assert m[p.objective] == pytest.approx(r.objective)
    else:
        assert a.message and b.message


def test_generated_instances_cover_teams_precedence_and_failures():
    probs = [generate(s) for s in SEEDS]
    assert sum(bool(p.failures) for p in probs) >= 5
    assert sum(bool(p.precedence) for p in probs) >= 8
    assert sum(any(len(tm) > 1 for t in p.tasks for tm in p.feasible_teams(t.id)) for p in probs) >= 15


@pytest.mark.parametrize("seed", SEEDS)
def test_cpsat_and_milp_agree_weighted(seed: int):
    p = generate(seed)
    _assert_agree(p, *_both(p))


@pytest.mark.parametrize("seed", SEEDS[:10])
def test_cpsat_and_milp_agree_makespan(seed: int):
    p = generate(seed, "makespan")
    _assert_agree(p, *_both(p))


@pytest.mark.parametrize("seed", SEEDS[10:16])
def test_cpsat_and_milp_agree_resource_cost(seed: int):
    p = generate(seed, "resource_cost")
    _assert_agree(p, *_both(p))


def test_optimal_schedules_use_subteams_somewhere():
    used = 0
    for s in SEEDS[:12]:
        r = solve(generate(s), "cpsat", time_limit=10, threads=1)
        if r.schedule is not None:
            used += any(len(a.robots) > 1 for a in r.schedule.assignments)
    assert used >= 6


def test_weighted_objective_is_scaled_exactly():
    p = CoalitionProblem(
        ("c",),
        [CoalitionRobot("a", {"c"}, 10), CoalitionRobot("b", {"c"}, 7)],
        [CoalitionTask("x", 3, {"c"}, 6), CoalitionTask("y", 2, {"c"}, 12), CoalitionTask("z", 4, {"c"}, 5)],
        resource_weight=0.35,
    )
    sc = objective_scale(p)
    assert (sc.ms, sc.rc, sc.divisor) == (20, 7, 20)
    a, b = _both(p)
    _assert_agree(p, a, b)
    m = metrics(p, a.schedule)
    assert a.objective == pytest.approx(m["makespan"] + 0.35 * m["resource_cost"], abs=1e-12)


def test_cpsat_hint_is_complete_and_feasible():
    p = generate(3)
    opt = solve(p, "cpsat", time_limit=10, threads=1)
    cm = cpsat.build(p)
    assert cpsat.add_hint(cm, opt.schedule) == []
    lines: list[str] = []
    r = cpsat.solve_model(cm, time_limit=10, threads=1, log_callback=lines.append)
    assert any("solution hint is complete and is feasible" in line for line in lines), "\n".join(lines[:40])
    assert next(p for p in r.trace if p.stage == "solution").objective == pytest.approx(opt.objective)


def test_hint_from_non_minimal_team_is_still_complete():
    """A schedule row with a helper robot (not a minimal team) maps to the minimal team inside."""
    from dataclasses import replace as dc_replace

    p = generate(5)
    opt = solve(p, "cpsat", time_limit=10, threads=1)
    rows = list(opt.schedule.assignments)
    single = next(i for i, a in enumerate(rows) if len(a.robots) == 1)
    # add a robot that is idle during that row, making a valid but non-minimal team
    busy = {r for a in rows if a.start < rows[single].end and rows[single].start < a.end for r in a.robots}
    free = [r.id for r in p.robots if r.id not in busy and r.id not in {f.robot for f in p.failures}]
    if not free or p.max_team_size < 2:
        pytest.skip("no idle robot to add in this instance")
    rows[single] = dc_replace(rows[single], robots=(*rows[single].robots, free[0]))
    cm = cpsat.build(p)
    assert cpsat.add_hint(cm, dc_replace(opt.schedule, assignments=tuple(rows))) == []
    lines: list[str] = []
    cpsat.solve_model(cm, time_limit=5, threads=1, log_callback=lines.append)
    assert any("solution hint is complete and is feasible" in line for line in lines)


@pytest.mark.parametrize("method", ["cpsat", "milp"])
def test_warm_start_from_optimum_is_at_least_as_good(method: str):
    p = generate(9)
    opt = solve(p, "cpsat", time_limit=10, threads=1)
    r = solve(p, method, time_limit=2, threads=1, warm_start=opt.schedule)
    assert r.status.has_schedule and r.objective <= opt.objective + 1e-9
    if method == "cpsat":
        assert next(p for p in r.trace if p.stage == "solution").objective <= opt.objective + 1e-9


# Table II of the DBGM paper: robots with payloads [14, 14, 12, 5, 5, 10]; the subteam of
# two with the least payload for each required payload (robot numbers 1-based).
TABLE_II = {16: (12, 5), 18: (14, 5), 20: (12, 10), 22: (12, 10), 24: (14, 10), 26: (14, 12), 28: (14, 14)}
PAYLOADS = [14, 14, 12, 5, 5, 10]


def _table2_robots() -> list[CoalitionRobot]:
    return [CoalitionRobot(str(i + 1), {"carry"}, w) for i, w in enumerate(PAYLOADS)]


@pytest.mark.parametrize("need", sorted(TABLE_II))
def test_table_ii_subteams(need: int):
    p = CoalitionProblem(("carry",), _table2_robots(), [CoalitionTask("box", 3, {"carry"}, need)])
    for method in ("cpsat", "milp"):
        r = solve(p, method, time_limit=5, threads=1)
        team = r.schedule.assignments[0].robots
        assert sorted((PAYLOADS[int(x) - 1] for x in team), reverse=True) == sorted(TABLE_II[need], reverse=True)


def _table2_problem() -> CoalitionProblem:
    # Robot 2 is already down, so task A (13) has one single-robot option: robot 1.
    tasks = [
        CoalitionTask("A", 4, {"carry"}, 13),
        CoalitionTask("B", 3, {"carry"}, 9),
        CoalitionTask("C", 2, {"carry"}, 4),
        CoalitionTask("D", 3, {"carry"}, 11),
        CoalitionTask("E", 2, {"carry"}, 18),
    ]
    return CoalitionProblem(
        ("carry",), _table2_robots(), tasks, precedence=(("B", "D"),), failures=(RobotFailure("2", 0),), name="table2"
    )


@pytest.mark.parametrize("method", ["cpsat", "milp"])
def test_failure_adaptation_forms_a_subteam(method: str):
    p = _table2_problem()
    plan = solve(p, "cpsat", time_limit=10, threads=1)
    a = plan.schedule.by_task()["A"]
    assert a.robots == ("1",)
    failure = RobotFailure("1", a.start + 1)
    r = adapt(p, plan.schedule, failure, method=method, time_limit=10, threads=1)
    assert r.status is Status.OPTIMAL, r.message
    new = with_failure(p, failure)
    assert validate(new, r.schedule) == []
    rows = r.schedule.by_task()
    # A was running on the failed robot: restarted after the failure by a subteam,
    # since no remaining robot (12, 5, 5, 10) carries 13 alone.
    assert "A" in r.schedule.metadata["restarted"]
    assert rows["A"].start >= failure.time and len(rows["A"].robots) == 2 and "1" not in rows["A"].robots
    for tid, old in plan.schedule.by_task().items():
        if old.end <= failure.time or (old.start < failure.time and "1" not in old.robots):
            assert rows[tid] == old  # finished or running elsewhere: unchanged
        else:
            assert rows[tid].start >= failure.time
            assert "1" not in rows[tid].robots


def test_adaptation_methods_agree():
    p = _table2_problem()
    plan = solve(p, "milp", time_limit=10, threads=1)
    failure = RobotFailure("3", 1)
    a = adapt(p, plan.schedule, failure, method="cpsat", time_limit=10, threads=1)
    b = adapt(p, plan.schedule, failure, method="milp", time_limit=10, threads=1)
    assert a.status is b.status is Status.OPTIMAL
    assert a.objective == pytest.approx(b.objective)


def test_adaptation_infeasible_when_no_team_remains():
    p = CoalitionProblem(
        CAPS,
        [CoalitionRobot("m1", {"man"}, 10), CoalitionRobot("g1", {"mob"}, 10), CoalitionRobot("g2", {"mob"}, 10)],
        [CoalitionTask("lift", 3, {"man"}, 5), CoalitionTask("drive", 2, {"mob"}, 5), CoalitionTask("lift2", 3, {"man"}, 5)],
    )
    plan = solve(p, "cpsat", time_limit=5, threads=1)
    for method in ("cpsat", "milp"):
        r = adapt(p, plan.schedule, RobotFailure("m1", 1), method=method, time_limit=5, threads=1)
        assert r.status is Status.INFEASIBLE and "lift" in r.message and r.schedule is None


def test_infeasible_when_all_capable_robots_fail_at_zero():
    p = CoalitionProblem(
        CAPS,
        [CoalitionRobot("a", {"man"}, 10), CoalitionRobot("b", {"man"}, 8), CoalitionRobot("c", {"mob"}, 20)],
        [CoalitionTask("x", 2, {"man"}, 6), CoalitionTask("y", 3, {"mob"}, 4)],
        failures=(RobotFailure("a", 0), RobotFailure("b", 0)),
    )
    for method in ("cpsat", "milp"):
        r = solve(p, method, time_limit=5, threads=1)
        assert r.status is Status.INFEASIBLE
        assert "'x'" in r.message and "fails" in r.message
    # The models prove it on their own too (without the cheap explanation first).
    assert cpsat.solve_model(cpsat.build(p), time_limit=5, threads=1).status is Status.INFEASIBLE
    assert milp.solve_model(milp.build(p), time_limit=5, threads=1).status is Status.INFEASIBLE


def test_infeasible_by_load_before_failure():
    p = CoalitionProblem(
        CAPS,
        [CoalitionRobot("a", {"man"}, 10), CoalitionRobot("c", {"mob"}, 20)],
        [CoalitionTask("x", 2, {"man"}, 6), CoalitionTask("w", 3, {"man"}, 6), CoalitionTask("y", 3, {"mob"}, 4)],
        failures=(RobotFailure("a", 4),),
    )
    assert "fails at 4" in (explain_infeasible(p) or "")
    assert cpsat.solve_model(cpsat.build(p), time_limit=5, threads=1).status is Status.INFEASIBLE
    assert milp.solve_model(milp.build(p), time_limit=5, threads=1).status is Status.INFEASIBLE


def test_custom_constraint_through_the_builders():
    """Users add constraints to the built models: robot R may not do task T, where the
    optimum had R on T and another team could do T."""
    import pyomo.environ as pyo

    p = generate(2)
    base = solve(p, "cpsat", time_limit=10, threads=1)
    task, robot = next(
        (a.task, r)
        for a in base.schedule.assignments
        for r in a.robots
        if any(r not in tm for tm in p.feasible_teams(a.task))
    )
    cm = cpsat.build(p)
    cm.model.add(cm.busy[(task, robot)] == 0)
    r = cpsat.solve_model(cm, time_limit=10, threads=1)
    assert r.status is Status.OPTIMAL and validate(p, r.schedule) == []
    assert robot not in r.schedule.by_task()[task].robots and r.objective >= base.objective
    m = milp.build(p)
    m.forbid = pyo.Constraint(expr=sum(m.z[task, k] for k, tm in enumerate(m.teams[task]) if robot in tm) == 0)
    q = milp.solve_model(m, time_limit=10, threads=1)
    assert q.status is Status.OPTIMAL and q.objective == pytest.approx(r.objective)
    assert robot not in q.schedule.by_task()[task].robots


def test_bad_options_raise_input_error():
    p = generate(1)
    with pytest.raises(InputError) as e:
        solve(p, "cpsat", time_limit=1, threads=1, not_a_parameter=3)
    assert e.value.field == "not_a_parameter"
    with pytest.raises(InputError) as e:
        solve(p, "milp", time_limit=1, threads=1, solver="no_such_solver_xyz")
    assert e.value.field == "solver"
    plan = solve(p, "cpsat", time_limit=5, threads=1)
    with pytest.raises(InputError):
        adapt(p, plan.schedule, RobotFailure("nobody", 1))
    bad = type(plan.schedule)(assignments=plan.schedule.assignments[1:])
    with pytest.raises(InputError) as e:
        adapt(p, bad, RobotFailure(p.robots[0].id, 1))
    assert e.value.field == "schedule"


def test_tiny_preset_agrees():
    from robosched.generators import generate as gen_preset

    for p in gen_preset("coalition", "tiny", 4, seed=0):
        _assert_agree(p, *_both(p))


def test_adaptation_on_the_failure_preset():
    """The generator's Table II set-up, planned without the failure, then R1 fails."""
    from dataclasses import replace as dc_replace

    from robosched.generators import generate as gen_preset

    outcomes = {}
    for p in gen_preset("coalition", "failure", 3, seed=0):
        failure = p.failures[0]
        base = dc_replace(p, failures=())
        plan = solve(base, "cpsat", time_limit=10, threads=1)
        r = adapt(base, plan.schedule, failure, time_limit=10, threads=1)
        outcomes[p.name] = r.status
        if r.status is Status.INFEASIBLE:
            # only R1 + R2 carry 28; if that task had not finished by the failure, no team is left
            assert "payload 28" in r.message
            continue
        assert r.status is Status.OPTIMAL
        assert validate(p, r.schedule) == []  # p is the base problem with exactly this failure
        assert all(failure.robot not in a.robots or a.end <= failure.time for a in r.schedule.assignments)
        assert sum(len(a.robots) == 2 for a in r.schedule.assignments) >= 7  # the 16..28 tasks need pairs
        # the adapted plan cannot beat planning for the failure from the start
        assert r.objective >= solve(p, "cpsat", time_limit=10, threads=1).objective - 1e-9
    assert Status.OPTIMAL in outcomes.values()


def test_stopped_without_schedule_is_unknown_with_bound():
    p = generate(3)
    r = solve(p, "cpsat", time_limit=5, threads=1, stop_after_presolve=True)
    assert r.status is Status.UNKNOWN and r.schedule is None and r.objective is None
    assert r.bound is not None and r.solver_status == "UNKNOWN" and r.message
