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
