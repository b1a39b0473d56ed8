"""The sparse STN agrees with the dense all-pairs one on times and on every accept/reject."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosched.generators.temporal import sample
from robosched.problems import TemporalProblem
from robosched.stn import Edge, InconsistentSTNError, STNTimeoutError, TemporalSTN
from robosched.stn_sparse import SparseSTN
from tests.test_stn import small_problem


def same_times(sparse: SparseSTN, dense: TemporalSTN) -> None:
    events = np.arange(len(dense.events))
    assert np.array_equal(sparse.earliest_of(events), dense.earliest_of(events))
    assert np.array_equal(sparse.latest_of(events), dense.latest_of(events))


def test_times_follow_durations_waits_releases_and_deadlines() -> None:
    stn = SparseSTN.from_problem(small_problem())
    assert stn.is_consistent() and stn.negative_cycle() is None
    assert stn.earliest("2:start") == 5 and stn.latest("1:start") == 1
    assert stn.latest("3:start") == np.inf and stn.earliest("3:start") == 2
    same_times(stn, TemporalSTN.from_problem(small_problem()))


def test_an_inconsistent_problem_names_its_cycle_in_order() -> None:
    stn = SparseSTN.from_problem(small_problem(deadline=6))
    assert not stn.is_consistent()
    cycle = stn.negative_cycle()
    assert cycle is not None
    assert {"wait 1->2 >= 2", "deadline of 2 <= 6", "duration of 1 >= 3"} <= set(cycle)
    assert not any(c.startswith(("duration of 3", "release of 3")) for c in cycle)
    with pytest.raises(InconsistentSTNError, match="wait 1->2"):
        stn.earliest("2:start")


def test_a_refused_batch_changes_nothing_and_says_why() -> None:
    stn = SparseSTN.from_problem(small_problem(deadline=30))
    before = (stn.earliest_times(), stn.latest_times(), stn.edge_count)
    assert stn.refusal() == []
    cons = [("3:start", "2:finish", 0), ("2:start", "3:finish", 0)]  # 3 after 2 and 2 after 3
    assert not stn.add_constraints(cons, ["3 after 2", "2 after 3"])
    assert (stn.earliest_times(), stn.latest_times(), stn.edge_count) == before
    assert {"3 after 2", "2 after 3"} <= set(stn.refusal())
    assert stn.add_precedence("2", "3") and stn.earliest("3:start") == 7
    assert not stn.add_precedence("3", "2")


def test_copy_is_independent() -> None:
    stn = SparseSTN.from_problem(small_problem(deadline=30))
    other = stn.copy()
    assert other.fix_duration("1", 5) and other.add_precedence("2", "3")
    assert other.earliest("3:start") == 9
    assert stn.earliest("3:start") == 2


def test_every_event_needs_a_lower_bound() -> None:
    with pytest.raises(ValueError, match="no path to 'origin'"):
        SparseSTN(["origin", "a:start"], [Edge(0, 1, 5, "a <= 5")])


def test_the_initial_propagation_stops_at_a_deadline() -> None:
    problem = sample(np.random.default_rng(3), 300, 20, "t300", scale=True)
    with pytest.raises(STNTimeoutError):
        SparseSTN.from_problem(problem, deadline=0.0)


@st.composite
def additions(draw: st.DrawFn) -> tuple[TemporalProblem, list[list[tuple[int, int, int]]]]:
    """A ScheduleNet-size instance and batches of constraints between its events."""
    n = draw(st.sampled_from([16, 20, 45, 90]))
    robots = draw(st.integers(2, 5))
    problem = sample(np.random.default_rng(draw(st.integers(0, 10**6))), n, robots, "p")
    events = st.integers(0, 2 * n)
    edge = st.tuples(events, events, st.integers(-12, 30))
    batches = draw(st.lists(st.lists(edge, min_size=1, max_size=4), min_size=1, max_size=12))
    return problem, batches


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(additions())
def test_sparse_and_dense_agree_on_times_and_on_every_batch(case) -> None:
    problem, batches = case
    dense, sparse = TemporalSTN.from_problem(problem), SparseSTN.from_problem(problem)
    assert dense.is_consistent() == sparse.is_consistent()
    if not dense.is_consistent():
        return
    same_times(sparse, dense)
    names = dense.events
    for batch in batches:
        cons = [(names[u], names[v], b) for u, v, b in batch]
        accepted = dense.add_constraints(cons)
        assert sparse.add_constraints(cons) == accepted
        if not accepted:
            assert sparse.refusal()
        same_times(sparse, dense)
