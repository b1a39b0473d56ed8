"""The validators' pairwise checks by sweep: the same violations, in the same order, as the
pair-by-pair loops they replace, at a cost that grows with the overlapping pairs only."""

from __future__ import annotations

import math
import time
from unittest import mock

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

import robosched.validate.violation as violation
from robosched.problems import Assignment, Proximity, Schedule, TemporalProblem, TemporalTask
from robosched.validate import validate
from robosched.validate.violation import Violation, overlapping_index_pairs, overlaps, sorted_pairs


def naive_proximity(problem: TemporalProblem, schedule: Schedule) -> list[Violation]:
    """The former pair-by-pair proximity check, kept here as the reference."""
    prox = problem.proximity
    assert prox is not None
    tasks = {t.id: t for t in problem.tasks}
    rows: dict[str, tuple[int, int]] = {}
    for a in schedule.assignments:
        if a.task in tasks and a.task not in rows:
            rows[a.task] = (a.start, a.end)
    located = [(tid, tasks[tid].location) for tid in rows if tasks[tid].location is not None]
    out = []
    for i in range(len(located)):
        for j in range(i + 1, len(located)):
            (ta, la), (tb, lb) = located[i], located[j]
            diffs = [abs(x - y) for x, y in zip(la, lb, strict=True)]  # type: ignore[arg-type]
            d = {"manhattan": sum(diffs), "chebyshev": max(diffs)}.get(prox.metric, math.sqrt(sum(x * x for x in diffs)))
            if d <= prox.threshold and overlaps(*rows[ta], *rows[tb]):
                out.append(Violation("proximity", (ta, tb), f"tasks {ta!r} and {tb!r} are within {prox.threshold} "
                                     "of each other and overlap in time"))
    return out


coords = st.one_of(st.integers(0, 3).map(float), st.floats(0, 3, allow_nan=False, width=16))
task_rows = st.lists(
    st.tuples(
        st.one_of(st.none(), st.tuples(coords, coords)),  # location
        st.integers(-3, 12),  # start
        st.integers(-2, 6),  # length: zero-length and reversed intervals too
        st.booleans(),  # scheduled
    ),
    min_size=1,
    max_size=14,
)


@settings(max_examples=150, deadline=None)
@given(
    rows=task_rows,
    metric=st.sampled_from(["manhattan", "euclidean", "chebyshev"]),
    threshold=st.sampled_from([0.0, 0.5, 1.0, math.sqrt(2), 2.0, 10.0]),
    shuffle=st.randoms(use_true_random=False),
    block=st.sampled_from([1, 2, 1 << 20]),
    offset=st.sampled_from([0, 10**30]),  # beyond int64: compared as Python ints
)
def test_proximity_sweep_agrees_with_the_pairwise_check(rows, metric, threshold, shuffle, block, offset) -> None:
    tasks = tuple(TemporalTask(f"t{k}", {"r": 1}, location=loc) for k, (loc, *_) in enumerate(rows))
    p = TemporalProblem(robots=("r",), tasks=tasks, proximity=Proximity(threshold, metric))
    sched = [Assignment(f"t{k}", ("r",), offset + s, offset + s + n) for k, (_, s, n, on) in enumerate(rows) if on]
    shuffle.shuffle(sched)  # the order of the rows is the order of the pairs
    s = Schedule(tuple(sched))
    with mock.patch.object(violation, "PAIR_BLOCK", block):
        found = [v for v in validate(p, s) if v.constraint == "proximity"]
    assert found == naive_proximity(p, s)


@settings(max_examples=100, deadline=None)
@given(st.lists(st.tuples(st.integers(-3, 10), st.integers(-2, 5)), max_size=20), st.sampled_from([1, 3, 1 << 20]))
def test_overlapping_index_pairs_is_the_double_loop(intervals, block) -> None:
    starts = [s for s, _ in intervals]
    ends = [s + n for s, n in intervals]
    want = [(i, j) for i in range(len(starts)) for j in range(i + 1, len(starts))
            if overlaps(starts[i], ends[i], starts[j], ends[j])]
    with mock.patch.object(violation, "PAIR_BLOCK", block):
        assert sorted_pairs(overlapping_index_pairs(starts, ends)) == want


def test_temporal_validation_at_2000_tasks_is_fast() -> None:
    """The pair-by-pair check took about 4 s per call at 1000 tasks, so some 16 s at 2000
    (twice per heuristic result); the sweep takes a few hundredths of a second."""
    rng = np.random.default_rng(3)
    n, robots = 2000, tuple(f"r{k}" for k in range(50))
    xy = rng.integers(1, 33, size=(n, 2))
    tasks = tuple(TemporalTask(f"t{k}", {r: int(rng.integers(1, 11)) for r in robots}, location=tuple(xy[k]))
                  for k in range(n))
    p = TemporalProblem(robots=robots, tasks=tasks)
    free = dict.fromkeys(robots, 0)
    rows = []
    for k, t in enumerate(tasks):  # round robin, back to back: robots never overlap, neighbours sometimes do
        r = robots[k % len(robots)]
        rows.append(Assignment(t.id, (r,), free[r], free[r] + t.durations[r]))
        free[r] += t.durations[r]
    s = Schedule(tuple(rows))
    began = time.perf_counter()
    found = validate(p, s)
    took = time.perf_counter() - began
    assert found and {v.constraint for v in found} == {"proximity"}
    assert took < 1.5, f"validation at 2000 tasks took {took:.2f} s"


def naive_zones(problem, moves: list) -> list[Violation]:
    """The former pair-by-pair zone and move-conflict checks, kept here as the reference."""
    out = []
    for z in problem.zones:
        inside = [m for m in moves if m.origin in z.stations or m.destination in z.stations]
        for i in range(len(inside)):
            for j in range(i + 1, len(inside)):
                a, b = inside[i], inside[j]
                if a.robot != b.robot and overlaps(a.start, a.end, b.start, b.end):
                    out.append(Violation("zone", (z.id, a.robot, b.robot),
                                         f"robots {a.robot!r} and {b.robot!r} are in zone {z.id!r} at the same time"))
    for c in problem.move_conflicts:
        first = [m for m in moves if (m.origin, m.destination) == tuple(c.first)]
        second = [m for m in moves if (m.origin, m.destination) == tuple(c.second)]
        for a in first:
            for b in second:
                if a is not b and a.robot != b.robot and overlaps(a.start, a.end, b.start, b.end):
                    out.append(Violation("move_conflict", (a.robot, b.robot, a.job, b.job),
                                         f"moves {a.origin}->{a.destination} ({a.robot!r}) and "
                                         f"{b.origin}->{b.destination} ({b.robot!r}) overlap"))
    return out


STATION_IDS = ("IN", "M1", "M2", "OUT")
moves_strategy = st.lists(
    st.tuples(st.sampled_from(["U1", "U2", "U3"]), st.sampled_from(STATION_IDS), st.sampled_from(STATION_IDS),
              st.integers(0, 10), st.integers(-1, 4)),
    max_size=16,
)


@settings(max_examples=100, deadline=None)
@given(moves_strategy, st.sampled_from([1, 1 << 20]))
def test_zone_and_move_conflict_sweeps_agree_with_the_pairwise_checks(rows, block) -> None:
    from robosched.problems import Job, Move, MoveConflict, Operation, Station, TransportProblem, TransportRobot, Zone
    from robosched.validate.transport import _check_zones

    stations = (Station("IN", "tray"), Station("M1", "machine"), Station("M2", "machine"), Station("OUT", "tray"))
    p = TransportProblem(
        stations=stations,
        jobs=(Job("J1", (Operation(("M1",), 1),), start="IN", end="OUT"),),
        robots=tuple(TransportRobot(r, "IN") for r in ("U1", "U2", "U3")),
        loaded=tuple(tuple(0 if i == j else 1 for j in range(4)) for i in range(4)),
        empty=tuple(tuple(0 if i == j else 1 for j in range(4)) for i in range(4)),
        zones=(Zone("trays", frozenset({"IN", "OUT"})), Zone("m1", frozenset({"M1"}))),
        move_conflicts=(MoveConflict(("IN", "M1"), ("IN", "M2")), MoveConflict(("M1", "M2"), ("M1", "M2")),
                        MoveConflict(("M2", "M1"), ("M1", "M2"))),
    )
    moves = [Move(r, f"J{k}", a, b, s, s + n) for k, (r, a, b, s, n) in enumerate(rows)]
    found: list[Violation] = []
    with mock.patch.object(violation, "PAIR_BLOCK", block):
        _check_zones(p, moves, found)
    assert found == naive_zones(p, moves)
