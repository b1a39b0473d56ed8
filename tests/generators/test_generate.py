"""Generators: deterministic per seed, sizes in range, distributions as the papers say."""

from __future__ import annotations

import itertools
from collections import Counter

import numpy as np
import pytest

from robosched.errors import InputError
from robosched.generators import PRESETS, generate
from robosched.generators.coalition import FAILURE_PAYLOADS, TABLE_II_REQUIRED
from robosched.io import problem_from_dict, problem_to_dict
from robosched.problems import CoalitionProblem, TemporalProblem, TransportProblem
from robosched.problems.common import topological_order

# the largest warehouse-scale draws take seconds each (most of it the problem's own validation)
BIG = {("temporal", "t5k-r100"), ("temporal", "t10k-r200"), ("coalition", "200r-2000t")}
ALL = [pytest.param(k, p, marks=pytest.mark.slow) if (k, p) in BIG else (k, p) for k, ps in PRESETS.items() for p in ps]


@pytest.mark.parametrize(("kind", "preset"), ALL)
def test_deterministic_and_valid(kind: str, preset: str) -> None:
    count = 1 if preset == "ifac-fixed" else 2
    a = generate(kind, preset, count, seed=7)
    b = generate(kind, preset, count, seed=7)
    assert [problem_to_dict(p) for p in a] == [problem_to_dict(p) for p in b]
    for p in a:
        assert p.kind == kind
        assert problem_from_dict(problem_to_dict(p)) == p  # round-trips, and re-validates
    if count == 2:
        assert a[0].name == f"{preset}-0000" and a[1].name == f"{preset}-0001"
        c = generate(kind, preset, count, seed=8)
        assert [problem_to_dict(p) for p in a] != [problem_to_dict(p) for p in c]


def test_prefix_stable() -> None:
    """Instance i depends only on (seed, i): asking for more never changes the first ones."""
    few = generate("temporal", "small-r5", 2, seed=3)
    many = generate("temporal", "small-r5", 5, seed=3)
    assert few == many[:2]


def test_unknown_names() -> None:
    with pytest.raises(InputError) as err:
        generate("temporal", "huge")
    assert err.value.field == "preset" and "small-r5" in err.value.message
    with pytest.raises(InputError) as err:
        generate("factory", "small")
    assert err.value.field == "kind"
    with pytest.raises(InputError) as err:
        generate("temporal", "small", 0)
    assert err.value.field == "count"
    with pytest.raises(InputError):
        generate("transport", "ifac-fixed", 2)


@pytest.mark.parametrize(
    ("preset", "lo", "hi", "robots"),
    [("small-r2", 16, 20, {2}), ("small", 16, 20, {2, 3, 4, 5}), ("medium-r5", 40, 50, {5}), ("large-r10", 80, 100, {10})],
)
def test_temporal_sizes(preset: str, lo: int, hi: int, robots: set[int]) -> None:
    problems = generate("temporal", preset, 12 if preset.startswith("small") else 3, seed=1)
    for p in problems:
        assert lo <= len(p.tasks) <= hi
        assert len(p.robots) in robots
    if preset == "small":
        assert len({len(p.robots) for p in problems}) > 1


def _earliest_finish(p: TemporalProblem) -> dict[str, int]:
    preds: dict[str, list[tuple[str, int]]] = {t: [] for t in p.task_ids}
    for w in p.waits:
        preds[w.second].append((w.first, w.wait))
    finish: dict[str, int] = {}
    for t in topological_order(list(p.task_ids), [(w.first, w.second) for w in p.waits]):
        start = max((finish[a] + w for a, w in preds[t]), default=0)
        finish[t] = start + p.task(t).min_duration
    return finish


def test_temporal_distribution() -> None:
    problems = generate("temporal", "small-r5", 60, seed=11)
    tasks = [t for p in problems for t in p.tasks]
    durations = [d for t in tasks for d in t.durations.values()]
    assert min(durations) == 1 and max(durations) == 10
    for t in tasks:  # robot durations spread at most 2*gap <= 6 around the task's mean
        assert max(t.durations.values()) - min(t.durations.values()) <= 6
    share = sum(t.deadline is not None for t in tasks) / len(tasks)
    assert 0.18 < share < 0.32  # p = 0.25
    waits_per_task = sum(len(p.waits) for p in problems) / len(tasks)
    assert 0.15 < waits_per_task < 0.35  # N(N-1) pairs x 0.25/(N-1) = 0.25 N
    assert all(1 <= w.wait <= 10 for p in problems for w in p.waits)
    cells = Counter(t.location for t in tasks)
    assert set(cells) == {(float(x), float(y)) for x in (1, 2, 3) for y in (1, 2, 3)}
    assert max(cells.values()) / min(cells.values()) < 1.8
    for p in problems:
        dl_max = round(10 * len(p.tasks) / len(p.robots))
        finish = _earliest_finish(p)
        for t in p.tasks:
            if t.deadline is not None:
                assert t.min_duration <= t.deadline <= max(dl_max, t.min_duration)
                assert finish[t.id] <= t.deadline  # wait/deadline STN alone is consistent


def test_coalition_distribution() -> None:
    problems: list[CoalitionProblem] = generate("coalition", "6r-100t", 4, seed=2)  # type: ignore[assignment]
    for p in problems:
        assert len(p.robots) == 6 and len(p.tasks) == 100 and p.max_team_size == 2
        assert p.capabilities == ("mobility", "manipulation")
        assert len(p.precedence) == 20  # 20% of the tasks have a dependency
        assert len({b for _, b in p.precedence}) == 20
        assert all(len(t.capabilities) == 1 for t in p.tasks)
        assert all(p.feasible_teams(t.id) for t in p.tasks)
        assert p.objective == "weighted" and p.resource_weight == 0.1
    payloads = [r.payload for p in problems for r in p.robots] + [t.payload for p in problems for t in p.tasks]
    assert min(payloads) >= 2 and max(payloads) <= 20
    durations = [t.duration for p in problems for t in p.tasks]
    assert min(durations) == 1 and max(durations) == 10
    assert 9 < float(np.mean(payloads)) < 13


def test_coalition_failure_preset() -> None:
    for p in generate("coalition", "failure", 5, seed=0):
        assert isinstance(p, CoalitionProblem)
        assert tuple(r.payload for r in p.robots) == FAILURE_PAYLOADS
        required = sorted(t.payload for t in p.tasks)
        assert set(TABLE_II_REQUIRED) <= set(required) and len(p.tasks) == 18
        for t in p.tasks:
            if t.payload in TABLE_II_REQUIRED:
                assert all(len(team) == 2 for team in p.feasible_teams(t.id))  # individually uncompletable
        (failure,) = p.failures
        assert failure.robot == "R1"
        heaviest = next(t for t in p.tasks if t.payload == 28)
        assert p.feasible_teams(heaviest.id) == (("R1", "R2"),)
        assert failure.time >= heaviest.duration  # it can still be done before R1 fails
        assert all(heaviest.id != b for _, b in p.precedence)


def test_transport_ifac() -> None:
    problems: list[TransportProblem] = generate("transport", "ifac-random", 10, seed=4)  # type: ignore[assignment]
    for p in problems:
        assert [s.id for s in p.machines] == ["M1", "M2", "M3", "M4", "M5"]
        assert all(s.setup == 20 for s in p.machines)
        assert [(b.id, b.capacity) for b in p.buffers] == [("B1", 1), ("B2", 1)]
        assert len(p.jobs) == 5 and p.blocking and p.return_to_end
        assert [r.id for r in p.robots] == ["U1", "U2"]
        for job in p.jobs:
            assert 4 <= len(job.operations) <= 5 and job.start == "IN" and job.end == "OUT"
            machines = [o.machines[0] for o in job.operations]
            assert len(set(machines)) == len(machines)
            assert all(20 <= o.processing <= 50 for o in job.operations)
        assert p.loaded_time("IN", "M3") == 12 and p.empty_time("M2", "M2") == 0
        assert p.zones[0].stations == frozenset({"IN", "OUT"})
    fixed = generate("transport", "ifac-fixed", 1, seed=99)[0]
    assert fixed == generate("transport", "ifac-fixed", 1, seed=0)[0] and fixed.name == "ifac-fixed"


def test_transport_bilge_ulusoy_shape() -> None:
    """The transfer preset has the benchmark's shape, so a policy trained on it sees the
    benchmark's sizes and conventions."""
    problems: list[TransportProblem] = generate("transport", "bilge-ulusoy-random", 30, seed=2)  # type: ignore[assignment]
    shapes = set()
    for p in problems:
        assert [s.id for s in p.stations] == ["L/U", "M1", "M2", "M3", "M4"]
        assert all(s.setup == 0 for s in p.machines) and not p.buffers
        assert not p.blocking and not p.return_to_end and [r.id for r in p.robots] == ["V1", "V2"]
        assert 5 <= len(p.jobs) <= 8 and p.loaded == p.empty
        for job in p.jobs:
            machines = [o.machines[0] for o in job.operations]
            assert 2 <= len(machines) <= 5 and all(a != b for a, b in itertools.pairwise(machines))
            assert all(3 <= o.processing <= 22 for o in job.operations)
        n = len(p.stations)
        assert all(p.loaded[a][b] > 0 for a in range(n) for b in range(n) if a != b)
        shapes.add(all(p.loaded[a][b] == p.loaded[b][a] for a in range(n) for b in range(n)))
    assert shapes == {True, False}  # both layout families occur


def test_transport_tiny() -> None:
    for p in generate("transport", "tiny", 5, seed=0):
        assert isinstance(p, TransportProblem)
        assert len(p.jobs) == 3 and len(p.machines) == 2 and len(p.robots) == 1
        assert all(2 <= len(j.operations) <= 3 for j in p.jobs)
        assert p.loaded == p.empty
        assert all(p.loaded[a][b] == p.loaded[b][a] for a in range(len(p.stations)) for b in range(len(p.stations)))
