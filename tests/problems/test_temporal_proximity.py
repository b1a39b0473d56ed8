"""Proximity conflicts: the vectorised pair test against the distance rule itself."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from robosched.problems import Proximity, TemporalProblem, TemporalTask


@settings(max_examples=30, deadline=None)
@given(
    points=st.lists(st.tuples(st.integers(-6, 6), st.integers(-6, 6)), min_size=0, max_size=14),
    metric=st.sampled_from(["manhattan", "euclidean", "chebyshev"]),
    threshold=st.sampled_from([0.0, 1.0, 1.5, 2.0, 3.0]),
    scale=st.sampled_from([1.0, 0.1, 0.7]),
)
def test_conflicting_pairs_are_the_pairwise_distance_rule(
    points: list[tuple[int, int]], metric: str, threshold: float, scale: float,
) -> None:
    """The vectorised pairs equal Proximity.distance applied to every pair, in order
    (non-integer coordinates included, where rounding could tell two forms apart)."""
    prox = Proximity(threshold=threshold, metric=metric)  # type: ignore[arg-type]
    tasks = [TemporalTask(f"t{i}", {"r": 1}, location=(x * scale, y * scale)) for i, (x, y) in enumerate(points)]
    tasks.append(TemporalTask("free", {"r": 1}))
    problem = TemporalProblem(robots=("r",), tasks=tuple(tasks), proximity=prox)
    located = [t for t in tasks if t.location is not None]
    want = [(a.id, b.id) for i, a in enumerate(located) for b in located[i + 1:]
            if prox.distance(a.location, b.location) <= threshold]  # type: ignore[arg-type]
    assert problem.conflicting_pairs() == want


@settings(max_examples=60, deadline=None)
@given(
    points=st.lists(st.lists(st.integers(-8, 8), min_size=3, max_size=3), min_size=0, max_size=40),
    dims=st.integers(1, 3),
    metric=st.sampled_from(["manhattan", "euclidean", "chebyshev"]),
    threshold=st.sampled_from([0.0, 0.3, 1.0, 1.5, 2.0, 2**0.5, 5.0, float("inf")]),
    scale=st.sampled_from([1.0, 0.1, 0.7, 1e6]),
)
def test_grid_buckets_find_the_all_pairs_answer(
    points: list[list[int]], dims: int, metric: str, threshold: float, scale: float
) -> None:
    """near_pairs measures only same and adjacent cells; the pairs and their order must be
    those of the all-pairs comparison (the upper triangle, row by row)."""
    import numpy as np

    from robosched.problems.proximity import near_pairs, pair_distances

    xy = np.array([p[:dims] for p in points], dtype=float).reshape(len(points), dims) * scale
    i, j = near_pairs(xy, metric, threshold)
    a, b = np.triu_indices(len(points), 1)
    near = pair_distances(metric, xy, a, b) <= threshold
    assert i.tolist() == a[near].tolist() and j.tolist() == b[near].tolist()
