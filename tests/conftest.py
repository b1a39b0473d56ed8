"""Session-wide fixtures: one small bundled instance per kind, ft06 and a Bilge-Ulusoy cell,
loaded once per session (problems are frozen, so tests can share them), and the
hand-made temporal instance factory."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import pytest

from robosched.io import load_problem
from robosched.problems import CoalitionProblem, TemporalProblem, TransportProblem
from tests.helpers.paths import REPO
from tests.helpers.temporal import temporal

INSTANCES = REPO / "instances"

P = TypeVar("P", TemporalProblem, CoalitionProblem, TransportProblem)


def _bundled(name: str, path: str, cls: type[P], doc: str) -> Any:
    """A session fixture ``name`` holding the bundled instance at ``instances/path``,
    checked to be of its kind."""

    def load() -> P:
        problem = load_problem(INSTANCES / path)
        assert isinstance(problem, cls)
        return problem

    load.__name__ = load.__qualname__ = name
    load.__doc__ = doc
    return pytest.fixture(scope="session", name=name)(load)


temporal_tiny = _bundled(
    "temporal_tiny", "temporal/schedulenet-00374.json", TemporalProblem,
    "ScheduleNet instance 00374 (17 tasks, 5 robots), the bundled temporal example.",
)
coalition_tiny = _bundled(
    "coalition_tiny", "coalition/tiny-0000.json", CoalitionProblem, "The bundled tiny coalition instance."
)
transport_tiny = _bundled(
    "transport_tiny", "transport/tiny-0000.json", TransportProblem, "The bundled tiny transport instance."
)
ft06 = _bundled(
    "ft06", "transport/ft06.json", TransportProblem,
    "Fisher and Thompson's 6 x 6 job shop (optimum 55), as a robot-free transport instance.",
)
bilge_ulusoy_cell = _bundled(
    "bilge_ulusoy_cell", "transport/bilge-ulusoy-EX11.json", TransportProblem,
    "Bilge and Ulusoy's job set 1 in layout 1 (EX11), with its transport robots.",
)


@pytest.fixture(scope="session")
def make_temporal() -> Callable[..., TemporalProblem]:
    """:func:`tests.helpers.temporal.temporal`, for tests that prefer a fixture to an import."""
    return temporal
