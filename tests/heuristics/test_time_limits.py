"""Every heuristic returns within its time limit at any size (issue 32, item 9).

Why: a list scheduler at 1000 tasks once took minutes whatever ``-t`` said. Each
heuristic now checks its deadline inside its loops and returns its best complete
schedule so far, or ``unknown`` with :data:`TIME_LIMIT_MESSAGE` (never ``infeasible``:
running out of time proves nothing). The wall-clock bounds below are the issue's
allowance (limit + max(10%, 1 s)) times 3, for a loaded machine.
"""

from __future__ import annotations

import random
import time

import numpy as np
import pytest

from robosched.generators.temporal import sample
from robosched.heuristics.common import TIME_LIMIT_MESSAGE
from robosched.problems import TemporalProblem
from robosched.result import Status
from robosched.solve import solve
from robosched.stn import Edge, STNTimeoutError, TemporalSTN
from tests.helpers.timing import timed_solve


def allowance(limit: float) -> float:
    return 3 * (limit + max(0.1 * limit, 1.0))


@pytest.fixture(scope="module")
def big_temporal() -> TemporalProblem:
    """300 tasks, 20 robots: a complete list schedule takes far longer than 0.05 s."""
    return sample(np.random.default_rng(3), 300, 20, "t300", scale=True)


@pytest.mark.parametrize("method", ["edf", "priority", "tercio"])
def test_temporal_heuristics_stop_at_the_limit_with_unknown(method: str, big_temporal: TemporalProblem) -> None:
    r, wall = timed_solve(big_temporal, method, 0.05, warm_up=True)  # imports outside the measured run
    assert wall <= allowance(0.05)
    assert r.status in (Status.UNKNOWN, Status.FEASIBLE)
    if r.status is Status.UNKNOWN:
        assert r.message.startswith(TIME_LIMIT_MESSAGE)
        assert r.schedule is None


def test_a_complete_list_schedule_still_comes_with_time_to_spare(big_temporal: TemporalProblem) -> None:
    r = solve(big_temporal, "edf", time_limit=60)
    assert r.status is Status.FEASIBLE


def test_stn_distances_stop_at_a_deadline(big_temporal: TemporalProblem) -> None:
    with pytest.raises(STNTimeoutError):
        TemporalSTN.from_problem(big_temporal, deadline=time.perf_counter() - 1)
    assert TemporalSTN.from_problem(big_temporal, deadline=time.perf_counter() + 600).is_consistent()


def test_batched_constraints_match_a_full_recomputation() -> None:
    """add_constraints updates through pivot events only; the result must be the exact
    all-pairs matrix (or a refusal that leaves the network as it was)."""
    rng = random.Random(0)
    checked = 0
    for _ in range(200):
        n = rng.randint(2, 10)
        events = ["origin"] + [f"{i}:start" for i in range(n)]
        edges = [Edge(i, 0, 0, "start >= 0") for i in range(1, n + 1)]
        edges += [Edge(a, b, rng.randint(-3, 15), "x") for a, b in
                  (rng.sample(range(n + 1), 2) for _ in range(rng.randint(0, 2 * n)))]
        stn = TemporalSTN(events, edges)
        if not stn.is_consistent():
            continue
        for _ in range(4):
            cons = [(events[a], events[b], rng.randint(-5, 10)) for a, b in
                    (rng.sample(range(n + 1), 2) for _ in range(rng.randint(1, 3)))]
            a, b = rng.sample(range(n + 1), 2)
            w = rng.randint(0, 5)
            cons += [(events[a], events[b], w), (events[b], events[a], -w)]  # a rigid pair
            before = stn.distances.copy()
            extra = [Edge(stn.index[u], stn.index[v], c, "c") for u, v, c in cons]
            if stn.add_constraints(cons):
                ref = TemporalSTN(events, list(stn.edges))
                assert ref.is_consistent() and np.array_equal(ref.distances, stn.distances)
            else:
                assert not TemporalSTN(events, list(stn.edges) + extra).is_consistent()
                assert np.array_equal(before, stn.distances)
            checked += 1
    assert checked > 100


# ---------------------------------------------------------------- item 10: buffer capacity
def _with_buffer_capacity(capacity: int):
    from robosched.generators import generate
    from robosched.io import problem_from_dict, problem_to_dict

    d = problem_to_dict(generate("transport", "tiny", 1, seed=0)[0])
    buffers = [s for s in d["stations"] if s.get("kind") == "buffer"]
    assert buffers
    for s in buffers:
        s["capacity"] = capacity
    return problem_from_dict(d)


@pytest.mark.parametrize("method", ["fifo", "priority"])
def test_dispatch_work_is_independent_of_the_buffer_capacity(method: str) -> None:
    """One slot per buffer place was built (10^6 took 6.9 s, 10^9 never ended); slots
    past the jobs' count are never reached, so a huge capacity plans as a large one."""
    from robosched.heuristics.transport_dispatch import Dispatcher

    huge = _with_buffer_capacity(10**6)
    assert len(Dispatcher(huge).slots) <= len(huge.buffers) * (len(huge.jobs) + 1)
    big, wall = timed_solve(huge, method, 1)
    assert wall <= allowance(1)
    same = solve(_with_buffer_capacity(len(huge.jobs) + 1), method, time_limit=1)
    assert big.status is Status.FEASIBLE and big.objective == same.objective
    assert big.schedule == same.schedule


@pytest.mark.parametrize("method", ["grp", "priority", "rand"])
def test_coalition_heuristics_stop_at_the_limit(method: str) -> None:
    """1000 tasks, 20 robots: a complete list schedule took 13-32 s whatever the limit."""
    from robosched.generators.coalition import scaling_instance

    p = scaling_instance(np.random.default_rng(1), 20, 1000, 3, "c1000")
    r, wall = timed_solve(p, method, 0.05)
    assert wall <= allowance(0.05)
    assert r.status in (Status.UNKNOWN, Status.FEASIBLE)
    if r.status is Status.UNKNOWN:
        assert r.message.startswith(TIME_LIMIT_MESSAGE)


@pytest.mark.parametrize("metric", ["manhattan", "euclidean", "chebyshev"])
def test_local_search_near_cells_match_the_proximity_rule(metric: str) -> None:
    """gnn+ls's decoder data is built by arrays (2 s at 1000 tasks pair by pair, outside
    the search's deadline); the cells must be exactly those Proximity.distance gives."""
    from robosched.heuristics.temporal_local_search import _near_cells
    from robosched.problems.temporal import Proximity

    rng = random.Random(1)
    points = [(rng.randint(0, 9) / 2, rng.randint(0, 9) / 3) for _ in range(700)]
    points = list(dict.fromkeys(points))
    prox = Proximity(1.5, metric)  # type: ignore[arg-type]

    class Stub:
        proximity = prox

    near = _near_cells(Stub(), points)  # type: ignore[arg-type]
    assert near == [[k for k, q in enumerate(points) if prox.distance(p, q) <= prox.threshold] for p in points]


def test_large_stn_potentials_find_distances_and_negative_cycles(big_temporal: TemporalProblem) -> None:
    """Above 400 events the distances come from Johnson's method on vectorised
    Bellman-Ford potentials (scipy's took 2.6 s at 5000 tasks, before any deadline check)."""
    from scipy.sparse import csr_matrix
    from scipy.sparse.csgraph import shortest_path

    stn = TemporalSTN.from_problem(big_temporal)
    assert len(stn.events) > 400
    best = stn._tightest()
    rows, cols = zip(*best)
    graph = csr_matrix(([e.weight for e in best.values()], (rows, cols)), shape=(len(stn.events),) * 2)
    ref = shortest_path(graph, method="J", directed=True)
    np.fill_diagonal(ref, np.minimum(np.diag(ref), 0.0))
    assert np.array_equal(ref, stn.distances)
    assert not TemporalSTN(stn.events, [*stn.edges, Edge(0, 1, -1, "start of 1 <= -1")]).is_consistent()



def test_the_local_search_checks_its_deadline_at_every_decoding(
    big_temporal: TemporalProblem, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Slow decodings (milliseconds each at 2,000 tasks, more on a loaded machine) must not
    carry the search past its limit: a clock check once per 64 decodings, and none while
    perturbing, left gnn+ls's repair that many decodings past it."""
    from robosched.heuristics import temporal_local_search as ls

    decode = ls.decode

    def slow_decode(*args: object, **kwargs: object) -> object:
        if "beat" in kwargs:  # a neighbour's decoding: slow, and never better
            time.sleep(0.01)
            return None
        return decode(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(ls, "decode", slow_decode)
    limit = 0.2
    out = ls.search(big_temporal, None, time_limit=limit, patience=10**6)
    assert out.seconds <= limit + 0.4  # 64 slow decodings between checks took 0.66 s
