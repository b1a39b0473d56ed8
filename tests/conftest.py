"""Session-wide fixtures: one small bundled instance per kind, ft06 and a Bilge-Ulusoy cell,
loaded once per session (problems are frozen, so tests can share them), and the
hand-made temporal instance factory."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

import pytest

from robosched.io import load_problem
from robosched.problems import CoalitionProblem, TemporalProblem, TransportProblem
from tests.helpers.paths import REPO
from tests.helpers.temporal import temporal

INSTANCES = REPO / "instances"

P = TypeVar("P", TemporalProblem, CoalitionProblem, TransportProblem)


def _bundled(path: str, cls: type[P]) -> P:
    """The bundled instance at ``instances/path``, checked to be of its kind."""
    problem = load_problem(INSTANCES / path)
    assert isinstance(problem, cls)
    return problem


@pytest.fixture(scope="session")
def temporal_tiny() -> TemporalProblem:
    """ScheduleNet instance 00374 (17 tasks, 5 robots), the bundled temporal example."""
    return _bundled("temporal/schedulenet-00374.json", TemporalProblem)


@pytest.fixture(scope="session")
def coalition_tiny() -> CoalitionProblem:
    """The bundled tiny coalition instance."""
    return _bundled("coalition/tiny-0000.json", CoalitionProblem)


@pytest.fixture(scope="session")
def transport_tiny() -> TransportProblem:
    """The bundled tiny transport instance."""
    return _bundled("transport/tiny-0000.json", TransportProblem)


@pytest.fixture(scope="session")
def ft06() -> TransportProblem:
    """Fisher and Thompson's 6 x 6 job shop (optimum 55), as a robot-free transport instance."""
    return _bundled("transport/ft06.json", TransportProblem)


@pytest.fixture(scope="session")
def bilge_ulusoy_cell() -> TransportProblem:
    """Bilge and Ulusoy's job set 1 in layout 1 (EX11), with its transport robots."""
    return _bundled("transport/bilge-ulusoy-EX11.json", TransportProblem)


@pytest.fixture(scope="session")
def make_temporal() -> Callable[..., TemporalProblem]:
    """:func:`tests.helpers.temporal.temporal`, for tests that prefer a fixture to an import."""
    return temporal
