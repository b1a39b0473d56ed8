"""The temporal STN: distances, consistency, negative-cycle explanations, incremental updates."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from robosched.errors import InputError
from robosched.problems import Event, STNEdge, TemporalProblem, TemporalTask, Wait
from robosched.stn import InconsistentSTNError, TemporalSTN


def small_problem(deadline: int = 8) -> TemporalProblem:
    return TemporalProblem(
        robots=("0", "1"),
        tasks=(
            TemporalTask("1", {"0": 3, "1": 5}),
            TemporalTask("2", {"0": 2}, deadline=deadline),
            TemporalTask("3", {"1": 4}, release=2),
        ),
        waits=(Wait("1", "2", 2),),
    )


def test_earliest_and_latest_follow_durations_waits_releases_and_deadlines() -> None:
    stn = TemporalSTN.from_problem(small_problem())
    assert stn.is_consistent()
    assert stn.negative_cycle() is None
    assert stn.earliest("1:finish") == 3  # min duration 3
    assert stn.earliest("2:start") == 5  # 3 + wait 2
    assert stn.latest("2:finish") == 8  # deadline
    assert stn.latest("2:start") == 6
    assert stn.latest("1:finish") == 4  # 6 - wait 2
    assert stn.latest("1:start") == 1  # 4 - min duration 3
    assert stn.earliest("3:start") == 2  # release
    assert stn.latest("3:start") == np.inf  # unbounded
    assert stn.earliest(Event(None)) == 0


def test_assignment_fixes_the_robot_duration() -> None:
    stn = TemporalSTN.from_problem(small_problem(deadline=20), assignment={"1": "1"})
    assert stn.earliest("1:finish") == 5
    assert stn.distance("1:start", "1:finish") == 5
    assert stn.distance("1:finish", "1:start") == -5
    with pytest.raises(InputError, match="cannot do"):
        TemporalSTN.from_problem(small_problem(), assignment={"2": "1"})
    with pytest.raises(InputError, match="unknown task"):
        TemporalSTN.from_problem(small_problem(), assignment={"9": "1"})


def test_negative_cycle_names_the_conflicting_constraints() -> None:
    # 1 takes >= 3, then waits 2, then 2 takes 2: earliest finish 7 > deadline 6.
    stn = TemporalSTN.from_problem(small_problem(deadline=6))
    assert not stn.is_consistent()
    cycle = stn.negative_cycle()
    assert cycle is not None
    assert "wait 1->2 >= 2" in cycle
    assert "deadline of 2 <= 6" in cycle
    assert "duration of 1 >= 3" in cycle
    assert not any(c.startswith(("duration of 3", "release of 3")) for c in cycle)  # task 3 is not involved
    with pytest.raises(InconsistentSTNError, match="wait 1->2"):
        stn.earliest("2:start")


def test_general_stn_edges_are_used() -> None:
    p = TemporalProblem(
        robots=("0",),
        tasks=(TemporalTask("a", {"0": 2}), TemporalTask("b", {"0": 2})),
        stn_edges=(STNEdge(Event("a", "finish"), Event("b", "start"), 1),),  # b starts <= 1 after a ends
    )
    stn = TemporalSTN.from_problem(p)
    assert stn.distance("a:finish", "b:start") == 1
    assert stn.latest("b:start") == np.inf
    # and b must start at least 5 after a finishes: contradicts the edge
    assert not stn.add_constraint("b:start", "a:finish", -5)
    assert stn.distance("a:finish", "b:start") == 1  # unchanged


def test_add_constraint_refuses_inconsistency_and_leaves_network_unchanged() -> None:
    stn = TemporalSTN.from_problem(small_problem())
    before = stn.distances.copy()
    assert not stn.add_constraint("origin", "2:finish", 6)  # deadline below earliest finish 7
    assert np.array_equal(stn.distances, before)
    assert stn.add_precedence("2", "3")
    assert stn.earliest("3:start") == 7
    assert not stn.add_precedence("3", "2")  # cycle 2 -> 3 -> 2


def test_copy_is_independent() -> None:
    stn = TemporalSTN.from_problem(small_problem(deadline=30))
    other = stn.copy()
    assert other.add_precedence("2", "3")
    assert other.earliest("3:start") == 7
    assert stn.earliest("3:start") == 2


def test_add_constraints_is_all_or_nothing() -> None:
    stn = TemporalSTN.from_problem(small_problem(deadline=30))
    assert not stn.add_constraints([("3:start", "2:finish", 0), ("2:start", "3:finish", 0)])
    assert stn.earliest("3:start") == 2
    assert stn.fix_duration("1", 5)
    assert stn.earliest("2:start") == 7


def test_unknown_event_is_an_input_error() -> None:
    stn = TemporalSTN.from_problem(small_problem())
    with pytest.raises(InputError, match="unknown event"):
        stn.earliest("9:start")


@st.composite
def networks(draw: st.DrawFn) -> tuple[int, list[tuple[int, int, int]], list[tuple[int, int, int]]]:
    n = draw(st.integers(2, 7))
    edge = st.tuples(st.integers(0, n - 1), st.integers(0, n - 1), st.integers(-6, 12))
    base = draw(st.lists(edge, max_size=14))
    extra = draw(st.lists(edge, min_size=1, max_size=8))
    return n, base, extra


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(networks())
def test_incremental_update_equals_full_recomputation(net) -> None:
    from robosched.stn import Edge

    n, base, extra = net
    events = ["origin"] + [f"e{i}:start" for i in range(1, n)]
    inc = TemporalSTN(events, [Edge(u, v, w, "base") for u, v, w in base])
    if not inc.is_consistent():
        return
    edges = [Edge(u, v, w, "base") for u, v, w in base]
    for u, v, w in extra:
        accepted = inc.add_constraint(events[u], events[v], w)
        full = TemporalSTN(events, [*edges, Edge(u, v, w, "x")])
        assert accepted == full.is_consistent()
        if accepted:
            edges.append(Edge(u, v, w, "x"))
            assert np.array_equal(inc.distances, full.distances)
        else:
            assert full.negative_cycle()  # an explanation exists
            again = TemporalSTN(events, edges)
            assert np.array_equal(inc.distances, again.distances)  # unchanged
