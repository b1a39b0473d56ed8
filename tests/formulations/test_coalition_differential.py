"""Coalition: CP-SAT, MILP and an independent brute force agree on tiny random instances.

CP-SAT and MILP share ``analysis/coalition.py`` (team lists, objective scale,
re-timing), so agreeing with each other is not enough; ``tests/helpers/bruteforce_coalition.py``
computes the optimum from the raw instance fields only (and is itself checked against
plain enumeration of every team and every start below). The heuristics (rand, grp,
priority) may never beat the optimum, and every returned schedule passes the validator.
Case counts are recorded with ``hypothesis.event`` (``pytest --hypothesis-show-statistics``).
"""

from __future__ import annotations

import math

from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from robosched.errors import InputError
from robosched.problems.coalition import CoalitionProblem, CoalitionRobot, CoalitionTask, RobotFailure
from robosched.result import Status
from robosched.solve import solve
from robosched.validate import objective_value, validate
from tests.helpers.bruteforce_coalition import exhaustive, optimum

CAPS = ("a", "b", "c")
WEIGHTS = (0, 0.1, 0.25, 0.5, 1, 2)
TOL = 1e-6


@st.composite
def instances(draw: st.DrawFn, max_tasks: int = 5, max_duration: int = 5) -> CoalitionProblem:
    """2-4 robots, 3-``max_tasks`` tasks, random capabilities, payloads, precedence (a DAG
    along the task order), failures (sometimes at 0) and objective. A task no team can do
    is shrunk to a random robot's capabilities and payload, so every draw is an instance."""
    n_caps = draw(st.integers(1, 3))
    caps = CAPS[:n_caps]
    subset = st.frozensets(st.sampled_from(caps), max_size=n_caps)
    n_robots = draw(st.integers(2, 4))
    robots = [CoalitionRobot(f"R{i}", draw(subset), draw(st.integers(0, 8))) for i in range(n_robots)]
    team_size = draw(st.integers(1, 3))
    n_tasks = draw(st.integers(3, max_tasks))
    tasks = []
    for i in range(n_tasks):
        task = CoalitionTask(f"T{i}", draw(st.integers(0, max_duration)), draw(subset), draw(st.integers(0, 10)))
        if not _doable(caps, robots, task, team_size):  # shrink it to what one robot can do
            r = draw(st.sampled_from(robots))
            task = CoalitionTask(task.id, task.duration, r.capabilities, min(task.payload, r.payload))
        tasks.append(task)
    pairs = [(f"T{i}", f"T{j}") for i in range(n_tasks) for j in range(i + 1, n_tasks)]
    precedence = draw(st.lists(st.sampled_from(pairs), unique=True, max_size=3)) if pairs else []
    failed = draw(st.lists(st.sampled_from([r.id for r in robots]), unique=True, max_size=2))
    failures = [RobotFailure(r, draw(st.integers(0, 12))) for r in failed]
    objective = draw(st.sampled_from(["makespan", "resource_cost", "weighted"]))
    weight = draw(st.sampled_from(WEIGHTS))
    try:  # the fields in CoalitionProblem's order
        return CoalitionProblem(caps, robots, tasks, precedence, team_size, failures, objective, weight, name="diff")
    except InputError:  # cannot happen (every task is doable by construction), but be explicit
        assume(False)
        raise


def _doable(caps: tuple[str, ...], robots: list[CoalitionRobot], task: CoalitionTask, team_size: int) -> bool:
    try:
        CoalitionProblem(caps, robots, [task], max_team_size=team_size)
    except InputError:
        return False
    return True


def _exact(problem: CoalitionProblem, method: str):
    result = solve(problem, method, time_limit=10, threads=1)
    assert result.status in (Status.OPTIMAL, Status.INFEASIBLE), (method, result.status, result.message)
    if result.status is Status.OPTIMAL:
        assert result.schedule is not None and validate(problem, result.schedule) == []
        assert math.isclose(result.objective, objective_value(problem, result.schedule), abs_tol=TOL)
        assert math.isclose(result.bound, result.objective, abs_tol=TOL)
    return result


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(instances())
def test_cpsat_milp_and_brute_force_agree_and_heuristics_never_beat_it(problem: CoalitionProblem) -> None:
    best = optimum(problem)
    event(f"objective {problem.objective}")
    event("infeasible" if best is None else "feasible")
    if best is not None:
        assert validate(problem, best.schedule) == [], "the brute force's own schedule must be valid"
        assert math.isclose(objective_value(problem, best.schedule), float(best.value), abs_tol=TOL)
    for method in ("cpsat", "milp"):
        result = _exact(problem, method)
        if best is None:
            assert result.status is Status.INFEASIBLE, (method, result.objective, result.schedule)
        else:
            assert result.status is Status.OPTIMAL, (method, result.message)
            assert math.isclose(result.objective, float(best.value), abs_tol=TOL), (method, result.objective, best)
    for method in ("rand", "grp", "priority"):
        result = solve(problem, method, threads=1)
        if result.schedule is not None:
            assert best is not None, f"{method} scheduled an instance the brute force proves infeasible"
            assert validate(problem, result.schedule) == []
            assert result.objective >= float(best.value) - TOL, (method, result.objective, best.value)
            event(f"{method}: {'optimal' if result.objective <= float(best.value) + TOL else 'above optimum'}")
        elif result.status is Status.INFEASIBLE:
            assert best is None, f"{method} says infeasible but the brute force found {best.value}"
            event(f"{method}: infeasible")
        else:
            assert result.status is Status.UNKNOWN and "got stuck" in result.message, (method, result.message)
            event(f"{method}: stuck")


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(instances(max_tasks=3, max_duration=3))
def test_brute_force_equals_plain_enumeration(problem: CoalitionProblem) -> None:
    """The branch and bound's dominance arguments (minimal teams, serial generation with
    insertion) checked against every covering team and every start on a grid."""
    best = optimum(problem)
    plain = exhaustive(problem)
    assert (best is None) == (plain is None)
    if best is not None:
        assert best.value == plain


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.filter_too_much, HealthCheck.too_slow])
@given(instances(max_tasks=4), st.data())
def test_adapt_cpsat_and_milp_agree_with_the_validator(problem: CoalitionProblem, data: st.DataObject) -> None:
    """Failure adaptation of a plan whose rows may list helper robots beyond a minimal
    team (valid, and priced by every listed robot): both back-ends give the same optimum,
    equal to the validator's objective of their schedule."""
    from dataclasses import replace

    from robosched.adapt import adapt, with_failure

    best = optimum(problem)
    assume(best is not None)
    rows = list(best.schedule.assignments)
    helped = False
    for i in range(len(rows)):  # try a helper on every row; keep it where the plan stays valid
        helper = data.draw(st.sampled_from([r.id for r in problem.robots]))
        if helper not in rows[i].robots:
            trial = [*rows[:i], replace(rows[i], robots=(*rows[i].robots, helper)), *rows[i + 1 :]]
            if not validate(problem, replace(best.schedule, assignments=tuple(trial))):
                rows, helped = trial, True
    event("plan with a helper robot" if helped else "plan without helper")
    plan = replace(best.schedule, assignments=tuple(rows))
    at = data.draw(st.integers(0, max(a.end for a in rows) + 1))
    failure = RobotFailure(data.draw(st.sampled_from([r.id for r in problem.robots])), at)
    failed = with_failure(problem, failure)
    results = [adapt(problem, plan, failure, method=m, time_limit=10, threads=1) for m in ("cpsat", "milp")]
    statuses = {r.status for r in results}
    assert statuses <= {Status.OPTIMAL, Status.INFEASIBLE} and len(statuses) == 1, [r.message for r in results]
    event(f"adapt: {results[0].status}")
    if results[0].status is Status.OPTIMAL:
        for r in results:
            assert r.schedule is not None and validate(failed, r.schedule) == []
            assert math.isclose(r.objective, objective_value(failed, r.schedule), abs_tol=TOL), r.method
            assert math.isclose(r.bound, r.objective, abs_tol=TOL), r.method
        assert math.isclose(results[0].objective, results[1].objective, abs_tol=TOL)
