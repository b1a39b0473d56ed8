"""The exact methods count model building towards their time limit.

Why: building a CP-SAT or Pyomo model is Python work that no solver limit bounds; at
1000 tasks x 50 robots the temporal MILP ran past 60 s at ``-t 1`` and CP-SAT's build
took 3-4 s. Each build takes an optional deadline, checked between its constraint
families and inside the large ones; a method's ``solve()`` turns a build that runs out
of time into ``unknown`` (never ``infeasible``). The wall-clock bounds are the allowance
(limit + max(10%, 1 s)) plus 3 s of slack for a loaded machine.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pyomo.environ as pyo
import pytest

from robosched.analysis.temporal import safe_horizon
from robosched.formulations.cpsat import coalition as coalition_cpsat
from robosched.formulations.cpsat import temporal_model
from robosched.formulations.cpsat import transport as transport_cpsat
from robosched.formulations.deadline import BuildTimeout, Deadline
from robosched.formulations.milp import coalition as coalition_milp
from robosched.formulations.milp import temporal as milp_temporal
from robosched.formulations.milp import transport as transport_milp
from robosched.formulations.milp.common import HAND_OFF_CHUNK, _hand_off, solve_pyomo
from robosched.generators.coalition import scaling_instance
from robosched.generators.temporal import sample
from robosched.problems import CoalitionProblem, TemporalProblem, TransportProblem
from robosched.result import Status
from robosched.solve import solve
from robosched.stn import TemporalSTN
from tests.helpers.timing import timed_solve


def allowance(limit: float) -> float:
    return limit + max(0.1 * limit, 1.0) + 3.0


@pytest.fixture(scope="module")
def big_temporal() -> TemporalProblem:
    """300 tasks, 20 robots: neither exact model builds in 0.05 s."""
    return sample(np.random.default_rng(3), 300, 20, "t300", scale=True)


def test_families_are_counted_and_the_deadline_checked_between_them() -> None:
    dl = Deadline(time.perf_counter() + 600)
    seen: list[str] = []

    def expire(b: list[str]) -> None:
        b.append("expire")
        dl.at = time.perf_counter() - 1

    with pytest.raises(BuildTimeout) as err:
        dl.run((("first", lambda b: b.append("first")), ("expire", expire), ("never", lambda b: b.append("x"))), seen)
    assert seen == ["first", "expire"]
    assert err.value.message == "time limit reached while building the model (2 of 3 constraint families built)"
    Deadline(None).run((("one", lambda b: b.append("one")),), seen)  # no deadline: never raises
    assert seen[-1] == "one"


def test_cpsat_build_stops_at_a_past_deadline(big_temporal: TemporalProblem) -> None:
    with pytest.raises(BuildTimeout) as err:
        temporal_model.build(big_temporal, deadline=time.perf_counter() - 1)
    assert err.value.total == len(temporal_model.FAMILIES)
    assert "constraint families built" in err.value.message


def test_cpsat_build_with_a_far_deadline_is_the_build_without_one(temporal_tiny: TemporalProblem) -> None:
    plain = temporal_model.build(temporal_tiny)
    timed = temporal_model.build(temporal_tiny, deadline=time.perf_counter() + 600)
    assert plain.baseline == timed.baseline
    assert str(plain.model.proto) == str(timed.model.proto)


def test_cpsat_model_fingerprint_sees_rows_and_domains_but_not_hints(temporal_tiny: TemporalProblem) -> None:
    built = temporal_model.build(temporal_tiny)
    assert not built.changed()
    built.model.add_hint(built.makespan, 100)
    built.model.minimize(sum(built.end.values()))
    assert not built.changed()  # hints and the objective change no schedule's feasibility
    built.model.add(built.start[temporal_tiny.tasks[0].id] >= 1)
    assert built.changed()


@pytest.mark.parametrize("method", ["cpsat", "milp"])
def test_an_exact_method_returns_unknown_when_its_build_runs_out(method: str, big_temporal: TemporalProblem) -> None:
    r, wall = timed_solve(big_temporal, method, 0.05, warm_up=True)  # imports outside the measured run
    assert wall <= allowance(0.05)
    assert r.status is Status.UNKNOWN
    assert r.schedule is None
    assert r.message.startswith("time limit reached"), r.message
    assert "build" in r.message


def _windows_edge_by_edge(problem: TemporalProblem, horizon: int) -> tuple[dict, dict, np.ndarray]:
    """The MILP's windows as they were computed before: one horizon edge at a time."""
    stn = TemporalSTN.from_problem(problem)
    ids = list(problem.task_ids)
    for t in ids:
        stn.add_constraint("origin", f"{t}:finish", horizon, "horizon")
    es = {t: int(np.ceil(stn.earliest(f"{t}:start") - 1e-9)) for t in ids}
    lf = {t: int(np.floor(stn.latest(f"{t}:finish") + 1e-9)) for t in ids}
    forced = np.array([[stn.distance(f"{b}:start", f"{a}:finish") <= 0 for b in ids] for a in ids])
    return es, lf, forced


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_milp_windows_in_one_pass_match_adding_the_horizon_edge_by_edge(seed: int) -> None:
    problem = sample(np.random.default_rng(seed), 25, 4, f"s{seed}")
    h = safe_horizon(problem)
    es, lf, forced = _windows_edge_by_edge(problem, h)
    _, w = milp_temporal._windows(problem, h)
    assert w.es == es and w.lf == lf
    assert (w.forced == forced).all()


def _many_rows(n: int) -> pyo.ConcreteModel:
    m = pyo.ConcreteModel()
    m.I = pyo.RangeSet(0, n - 1)
    m.x = pyo.Var(m.I, bounds=(0, 10))
    m.c = pyo.Constraint(m.I, rule=lambda m, i: m.x[i] + (m.x[i + 1] if i + 1 < n else 0) >= 1 + i % 3)
    m.obj = pyo.Objective(expr=sum(m.x[i] for i in m.I))
    return m


def test_the_hand_off_to_highs_stops_at_the_time_limit() -> None:
    out = solve_pyomo(_many_rows(3 * HAND_OFF_CHUNK), time_limit=1e-9, min_time=0.5)
    assert out.status is Status.UNKNOWN
    assert not out.has_solution
    assert out.message.startswith("time limit reached while handing the model to HiGHS (0 of")


def test_the_chunked_hand_off_gives_highs_the_same_model() -> None:
    from pyomo.contrib.appsi.solvers import Highs

    m = _many_rows(2 * HAND_OFF_CHUNK + 7)
    plain, chunked = Highs(), Highs()
    plain.set_instance(m)
    assert _hand_off(chunked, m, time.perf_counter() + 600) is None
    a, b = plain._solver_model.getLp(), chunked._solver_model.getLp()
    for field in ("col_cost_", "col_lower_", "col_upper_", "row_lower_", "row_upper_"):
        assert list(getattr(a, field)) == list(getattr(b, field)), field
    assert list(a.a_matrix_.index_) == list(b.a_matrix_.index_)
    assert list(a.a_matrix_.value_) == list(b.a_matrix_.value_)
    assert all(c.active for c in m.component_objects(pyo.Constraint))  # the model is as it was
    assert m.obj.active


@pytest.fixture(scope="module")
def big_coalition() -> CoalitionProblem:
    """200 tasks, 10 robots: 336,000 disjunction rows in the MILP."""
    return scaling_instance(np.random.default_rng(32), 10, 200, 3, "coalition-200")


@pytest.mark.parametrize("build", [coalition_cpsat.build, coalition_milp.build])
def test_coalition_builds_stop_at_a_past_deadline(build: Any, coalition_tiny: CoalitionProblem) -> None:
    with pytest.raises(BuildTimeout) as err:
        build(coalition_tiny, deadline=time.perf_counter() - 1)
    assert err.value.message.startswith("time limit reached while building the model (0 of")
    build(coalition_tiny, deadline=time.perf_counter() + 600)  # a far deadline: the whole model


@pytest.mark.parametrize("method", ["cpsat", "milp"])
def test_coalition_exact_methods_return_within_the_limit(method: str, big_coalition: CoalitionProblem) -> None:
    r, wall = timed_solve(big_coalition, method, 0.3)
    assert wall <= allowance(0.3)
    assert r.status in (Status.UNKNOWN, Status.FEASIBLE)  # never a false infeasible
    if r.status is Status.UNKNOWN and r.solver_status == "BUILD_TIMEOUT":
        assert r.message.startswith("time limit reached while building the model")


@pytest.mark.parametrize(
    ("build", "instance", "seconds", "says"),
    [
        # 300 x 20: tens of thousands of pairwise rows, more than 20 us each can build in 0.2 s
        (milp_temporal.build, "big_temporal", 0.2, "rows take at least"),
        (coalition_milp.build, "big_coalition", 1.0, "disjunction rows take at least"),
    ],
    ids=["temporal", "coalition"],
)
def test_milp_gives_up_at_once_where_its_rows_cannot_fit(
    build: Any, instance: str, seconds: float, says: str, request: pytest.FixtureRequest
) -> None:
    """The MILP estimates its rows' build time and stops before building what cannot fit."""
    problem = request.getfixturevalue(instance)
    # a small instance of the same kind first: the first build in a process pays for lazy
    # imports (the STN's shortest paths), which alone once took more than the 0.2 s
    small = (sample(np.random.default_rng(0), 6, 2, "t6") if isinstance(problem, TemporalProblem)
             else scaling_instance(np.random.default_rng(0), 2, 4, 2, "c4"))
    build(small)
    t0 = time.perf_counter()
    with pytest.raises(BuildTimeout) as err:
        build(problem, deadline=time.perf_counter() + seconds)
    assert time.perf_counter() - t0 < seconds + 3.0
    assert says in err.value.message


@pytest.fixture(scope="module")
def big_transport() -> TransportProblem:
    """The IFAC cell with its job set ten times over (50 jobs): 150,000 CP-SAT variables."""
    from robosched.generators import generate
    from robosched.io import problem_from_dict, problem_to_dict

    d = problem_to_dict(generate("transport", "ifac-random", 1, seed=32)[0])
    d["jobs"] = [{**j, "id": f"{j['id']}-{k}"} for k in range(10) for j in d["jobs"]]
    d["name"] = "transport-large"
    problem = problem_from_dict(d)
    assert isinstance(problem, TransportProblem)
    return problem


@pytest.mark.parametrize("build", [transport_cpsat.build, transport_milp.build])
def test_transport_builds_stop_at_a_past_deadline(build: Any, big_transport: TransportProblem) -> None:
    with pytest.raises(BuildTimeout) as err:
        build(big_transport, deadline=time.perf_counter() - 1)
    assert err.value.message.startswith("time limit reached while building the model (0 of")


@pytest.mark.parametrize("method", ["cpsat", "milp"])
def test_transport_exact_methods_return_the_serial_plan_when_the_build_runs_out(
    method: str, big_transport: TransportProblem
) -> None:
    r, wall = timed_solve(big_transport, method, 0.3)
    assert wall <= allowance(0.3)
    assert r.status is Status.FEASIBLE  # the serial plan is always valid
    assert r.source == "fallback"
    assert r.message.startswith("time limit reached while building the model"), r.message
    assert r.message.endswith("returning the serial plan")


def test_milp_lns_keeps_its_input_when_the_model_does_not_build_in_time(big_temporal: TemporalProblem) -> None:
    from robosched.formulations.milp import temporal_lns

    start = solve(big_temporal, "edf", time_limit=60).schedule
    assert start is not None
    t0 = time.perf_counter()
    out = temporal_lns.improve(big_temporal, start, time_limit=0.2)
    assert time.perf_counter() - t0 <= allowance(0.2)
    assert out.schedule is start and out.rounds == 0


@pytest.mark.parametrize("backend", ["replan_cpsat", "replan_milp"])
def test_coalition_replans_count_their_build_towards_the_limit(backend: str, big_coalition: CoalitionProblem) -> None:
    from robosched.formulations import coalition_adapt

    job = coalition_adapt.replan_job(big_coalition, {}, [t.id for t in big_coalition.tasks], 0, None)
    t0 = time.perf_counter()
    r = getattr(coalition_adapt, backend)(job, time_limit=0.01)
    assert time.perf_counter() - t0 <= allowance(0.01)
    assert r.status is Status.UNKNOWN
    assert r.message.startswith("time limit reached"), r.message
