"""Transport dispatch rules: generation schemes, MOR and FDD/MWKR, and agreement with
job_shop_lib's dispatcher on classic job shops."""

from __future__ import annotations

import random

import pytest

from robosched.errors import InputError
from robosched.heuristics.transport_dispatch import dispatch
from robosched.heuristics.transport_priority import RULES, default_scheme
from robosched.problems.transport import Job, Operation, Station, TransportProblem
from robosched.solve import solve
from robosched.validate import makespan, validate


def job_shop(routes: list[list[tuple[int, int]]], machines: int) -> TransportProblem:
    st = tuple(Station(f"M{m}") for m in range(machines))
    jobs = tuple(Job(f"J{j + 1}", tuple(Operation((f"M{m}",), p) for m, p in r)) for j, r in enumerate(routes))
    return TransportProblem(stations=st, jobs=jobs, name="js")


def random_job_shop(seed: int, n: int = 6, m: int = 4) -> TransportProblem:
    rng = random.Random(seed)
    routes = []
    for _ in range(n):
        order = list(range(m))
        rng.shuffle(order)
        routes.append([(mm, rng.randint(1, 20)) for mm in order])
    return job_shop(routes, m)


def start_of(schedule, job: str, op: int) -> int:
    return next(r.start for r in schedule.operations if r.job == job and r.operation == op)


def test_mor_prefers_the_job_with_more_operations() -> None:
    # both jobs want M0 at 0; J1 has more work (one long operation), J2 more operations
    p = job_shop([[(0, 9)], [(0, 1), (1, 1), (2, 1)]], 3)
    mor = solve(p, "priority", rule="mor").schedule
    mwkr = solve(p, "priority", rule="mwkr").schedule
    assert start_of(mor, "J2", 0) == 0 and start_of(mor, "J1", 0) == 1
    assert start_of(mwkr, "J1", 0) == 0 and start_of(mwkr, "J2", 0) == 9


def test_fdd_mwkr_differs_from_spt() -> None:
    # J1: FDD/MWKR = 2/12, J2: 1/2 -> J1 first; SPT takes J2's shorter operation first
    p = job_shop([[(0, 2), (1, 10)], [(0, 1), (1, 1)]], 2)
    fdd = solve(p, "priority", rule="fdd_mwkr")
    spt = solve(p, "priority", rule="spt")
    assert start_of(fdd.schedule, "J1", 0) == 0 and start_of(fdd.schedule, "J2", 0) == 2
    assert start_of(spt.schedule, "J2", 0) == 0 and start_of(spt.schedule, "J1", 0) == 1
    assert fdd.metrics["rule"] == "fdd_mwkr" and validate(p, fdd.schedule) == []


@pytest.mark.parametrize("seed", range(6))
def test_non_delay_schedules_leave_no_machine_idle_before_a_ready_operation(seed: int) -> None:
    """Non-delay: an operation starts later than its job is ready only while its machine
    is busy the whole time in between."""
    p = random_job_shop(seed)
    assert default_scheme(p) == "non-delay"
    for rule in RULES:
        res = solve(p, "priority", rule=rule)
        assert res.metrics["scheme"] == "non-delay" and validate(p, res.schedule) == []
        runs = res.schedule.operations
        for r in runs:
            ready = 0 if r.operation == 0 else next(
                x.end for x in runs if x.job == r.job and x.operation == r.operation - 1
            )
            busy = sorted((x.start, x.end) for x in runs if x.machine == r.machine and x.end <= r.start)
            t = ready
            for s, e in busy:
                if e > t and s <= t:
                    t = e
            assert t >= r.start, (rule, r)


def test_active_scheme_is_still_available_and_differs() -> None:
    differs = False
    for seed in range(6):
        p = random_job_shop(seed)
        a = dispatch(p, RULES["spt"], "active").schedule
        b = dispatch(p, RULES["spt"], "non-delay").schedule
        assert validate(p, a) == [] and validate(p, b) == []
        differs |= makespan(p, a) != makespan(p, b)
    assert differs


def test_unknown_scheme_is_an_input_error() -> None:
    p = random_job_shop(0)
    for method in ("priority", "fifo"):
        with pytest.raises(InputError) as err:
            solve(p, method, scheme="delayed")
        assert err.value.field == "scheme"


@pytest.mark.parametrize("name", ["ft06", "ft10", "la01", "la16", "orb01", "abz5", "swv01", "ta01"])
def test_rules_match_job_shop_lib(name: str) -> None:
    """SPT, MWKR and MOR give job_shop_lib's makespans exactly (its default dispatcher:
    dominated and non-immediate operations filtered out, i.e. non-delay)."""
    pytest.importorskip("job_shop_lib")
    from job_shop_lib.benchmarking import load_benchmark_instance
    from job_shop_lib.dispatching.rules import DispatchingRuleSolver

    inst = load_benchmark_instance(name)
    routes = [[(op.machines[0], op.duration) for op in ops] for ops in inst.jobs]
    p = job_shop(routes, inst.num_machines)
    pairs = {"spt": "shortest_processing_time", "mwkr": "most_work_remaining", "mor": "most_operations_remaining"}
    for ours, theirs in pairs.items():
        res = solve(p, "priority", rule=ours)
        assert validate(p, res.schedule) == []
        assert res.objective == DispatchingRuleSolver(theirs).solve(inst).makespan(), ours
