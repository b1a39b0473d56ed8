"""The transport hand-off script's instance sets: Taillard groups by size, in order."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterator
from types import ModuleType

import pytest

from tests.helpers.paths import REPO


@pytest.fixture(scope="module")
def handoff() -> Iterator[ModuleType]:
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        yield importlib.import_module("transport_handoff")
    finally:
        sys.path.remove(str(REPO / "benchmarks"))


def test_taillard_sets_are_the_groups_first_instances(handoff: ModuleType) -> None:
    assert [p.name for p in handoff.problems("taillard-50x20", 2, 0)] == ["ta61", "ta62"]
    big = handoff.problems("taillard-100x20", 1, 0)
    assert [p.name for p in big] == ["ta71"] and len(big[0].jobs) == 100
    assert handoff.problems("taillard-9x9", 3, 0) == []
