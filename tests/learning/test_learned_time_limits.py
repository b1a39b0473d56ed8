"""Learned methods and their hand-offs return within their time limit (the issue's
allowance, limit + max(10%, 1 s), plus slack for a loaded machine).

Why: the GNN's state (its STN's all-pairs distances, 13 s at 5000 tasks) was built
without a deadline, each hand-off gave its solver stage at least 0.05 s whatever was
left, and dbgm's checkpoint check imported torch._dynamo (1.5-6.5 s). Now every stage
checks the deadline, a solver stage is not started with less than
:data:`~robosched.learning.handoff.EXACT_MIN_S` left, and a run the limit cut short is
``unknown`` with :data:`~robosched.heuristics.common.TIME_LIMIT_MESSAGE` (running out of
time proves nothing, so never ``infeasible``, and no dead end is claimed).
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from robosched.generators import generate
from robosched.generators.temporal import sample
from robosched.heuristics.common import TIME_LIMIT_MESSAGE
from robosched.learning.temporal.state import ScheduleState
from robosched.problems import TemporalProblem
from robosched.result import Status
from robosched.solve import solve


def bound(limit: float) -> float:
    """The issue's allowance plus 3 s of slack for a loaded machine."""
    return limit + max(0.1 * limit, 1.0) + 3.0


FRESH_DBGM = r"""
import json, sys, time
from robosched.generators import generate
from robosched.solve import resolve, solve
problem = generate("coalition", "6r-18t", 1, seed=32)[0]
resolve("coalition", "dbgm")  # torch is imported with the method, as ortools is with cpsat
t0 = time.perf_counter()
r = solve(problem, "dbgm", time_limit=1.0)
print(json.dumps({"wall": time.perf_counter() - t0, "status": r.status.value,
                  "dynamo": "torch._dynamo" in sys.modules}))
"""


def test_dbgm_loads_its_checkpoint_within_a_one_second_limit() -> None:
    """The checkpoint's shape check built the network on torch's meta device, whose
    ``normal_`` kernel imports torch._dynamo and sympy on first use (1.5-6.5 s): a fresh
    process's ``dbgm -t 1`` on 18 tasks ran out of time before the rollout began."""
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", FRESH_DBGM], capture_output=True, text=True, timeout=300, check=True)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert not res["dynamo"]
    assert res["status"] == "feasible"
    assert res["wall"] <= bound(1.0)


@pytest.fixture(scope="module")
def big_temporal() -> TemporalProblem:
    """300 tasks, 20 robots: its STN alone takes longer than the limits below."""
    return sample(np.random.default_rng(3), 300, 20, "t300", scale=True)


def test_the_gnn_state_stops_building_at_its_deadline(big_temporal: TemporalProblem) -> None:
    with pytest.raises(TimeoutError):
        ScheduleState(big_temporal, deadline=time.perf_counter() - 1)
    assert ScheduleState(big_temporal, deadline=time.perf_counter() + 600).consistent


@pytest.mark.parametrize("method", ["gnn", "gnn+cpsat", "gnn+ls", "gnn+milp"])
def test_gnn_methods_out_of_time_say_so(method: str, big_temporal: TemporalProblem) -> None:
    """At 0.05 s the rollout cannot finish 300 tasks: ``unknown`` with the time-limit
    message (no dead end), and no solver or search stage begun with nothing left."""
    solve(big_temporal, method, time_limit=0.01)  # imports and caches outside the measured run
    t0 = time.perf_counter()
    r = solve(big_temporal, method, time_limit=0.05)
    assert time.perf_counter() - t0 <= bound(0.05)
    assert r.status is Status.UNKNOWN and r.schedule is None
    assert r.message.startswith(TIME_LIMIT_MESSAGE), r.message
    assert "dead end" not in r.message
    if method != "gnn":
        assert "not started" in r.message


def test_dbgm_cpsat_gives_cpsat_only_what_is_left() -> None:
    problem = generate("coalition", "6r-18t", 1, seed=32)[0]
    solve(problem, "dbgm", time_limit=1)  # the checkpoint, loaded once per process
    r = solve(problem, "dbgm+cpsat", time_limit=0.02)
    assert r.status in (Status.FEASIBLE, Status.UNKNOWN)
    assert "cpsat not started" in r.message
    if r.status is Status.UNKNOWN:
        assert r.message.startswith(TIME_LIMIT_MESSAGE)
    t0 = time.perf_counter()
    r = solve(problem, "dbgm+cpsat", time_limit=1)
    assert time.perf_counter() - t0 <= bound(1)
    assert r.status.has_schedule
    assert r.metrics["dbgm_s"] <= 0.5 + 0.5  # its share of the limit (DBGM_SHARE), and a sample's overrun


def test_dqn_rollout_stops_at_its_deadline(transport_tiny) -> None:
    from robosched.learning.transport import policy
    from robosched.learning.transport.network import load_model

    net, _ = load_model(None)
    assert policy.rollout(net, transport_tiny, deadline=time.perf_counter() - 1) == (None, None, TIME_LIMIT_MESSAGE)
    assert policy.rollout(net, transport_tiny, deadline=time.perf_counter() + 600)[0] is not None
    solve(transport_tiny, "dqn", time_limit=1)
    r = solve(transport_tiny, "dqn+cpsat", time_limit=0.02)
    assert r.status in (Status.FEASIBLE, Status.UNKNOWN) and "cpsat not started" in r.message


def test_hopnet_returns_within_its_limit_on_a_100_job_shop() -> None:
    """ta71 (100x20): a greedy rollout takes about 2 s; at 0.5 s the limit stops it, and
    sampling stops at the limit with the greedy schedule kept."""
    from robosched.importers.jssp import read_jssp

    problem = read_jssp("instances/transport/taillard/ta71.txt")
    solve(problem, "hopnet", time_limit=0.01)  # the checkpoint's load, before the clock
    t0 = time.perf_counter()
    r = solve(problem, "hopnet", time_limit=0.5)
    assert time.perf_counter() - t0 <= bound(0.5)
    assert r.status is Status.UNKNOWN and r.message.startswith(TIME_LIMIT_MESSAGE)
    small = read_jssp("instances/transport/taillard/ta01.txt")
    t0 = time.perf_counter()
    r = solve(small, "hopnet", time_limit=1.0, samples=100_000)
    assert time.perf_counter() - t0 <= bound(1.0)
    assert r.status is Status.FEASIBLE and 0 <= r.metrics["samples"] < 100_000


@pytest.mark.slow
def test_gnn_on_5000_tasks_returns_within_its_limit() -> None:
    """5000 tasks x 50 robots: the STN alone took 13 s (16.6 s in all at -t 1)."""
    problem = sample(np.random.default_rng(32), 5000, 50, "t5000", scale=True)
    solve(problem, "gnn", time_limit=0.01)
    t0 = time.perf_counter()
    r = solve(problem, "gnn", time_limit=1)
    assert time.perf_counter() - t0 <= bound(1)
    assert r.status is Status.UNKNOWN and r.message.startswith(TIME_LIMIT_MESSAGE)


def test_a_dbgm_decision_stops_building_at_its_deadline() -> None:
    """1000 tasks offer about 140,000 pairs at the first decision, a second of work; the
    team covers it reads come from bit masks, the same as the set rule."""
    from robosched.generators.coalition import scaling_instance
    from robosched.learning.coalition.state import DEADLINE_EVERY, Static

    problem = scaling_instance(np.random.default_rng(1), 20, 1000, 3, "c1000")
    static = Static(problem)
    pairs = static.offered(0.0, {}, {}, {})
    assert len(pairs) > DEADLINE_EVERY
    with pytest.raises(TimeoutError):
        static.decision(0.0, {}, {}, {}, pairs, deadline=time.perf_counter() - 1)
    teams = list(dict.fromkeys(team for _, team in pairs[::50]))
    by_sets = static.capability_mask(teams, list(static.task_ids))  # another list: the set rule, task by task
    assert np.array_equal(static.capability_mask(teams, static.task_ids), by_sets)
