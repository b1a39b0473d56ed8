"""Session-wide fixtures: one small bundled instance per kind, ft06 and a Bilge-Ulusoy cell,
loaded once per session (problems are frozen, so tests can share them), and the
hand-made temporal instance factory."""

from __future__ import annotations

from collections.abc import Callable

import pytest

from robosched.io import load_problem
from robosched.problems import CoalitionProblem, TemporalProblem, TransportProblem
from tests.helpers.paths import REPO
from tests.helpers.temporal import temporal

INSTANCES = REPO / "instances"


@pytest.fixture(scope="session")
def temporal_tiny() -> TemporalProblem:
    """ScheduleNet instance 00374 (17 tasks, 5 robots), the bundled temporal example."""
    problem = load_problem(INSTANCES / "temporal" / "schedulenet-00374.json")
    assert isinstance(problem, TemporalProblem)
    return problem


@pytest.fixture(scope="session")
def coalition_tiny() -> CoalitionProblem:
    """The bundled tiny coalition instance."""
    problem = load_problem(INSTANCES / "coalition" / "tiny-0000.json")
    assert isinstance(problem, CoalitionProblem)
    return problem


@pytest.fixture(scope="session")
def transport_tiny() -> TransportProblem:
    """The bundled tiny transport instance."""
    problem = load_problem(INSTANCES / "transport" / "tiny-0000.json")
    assert isinstance(problem, TransportProblem)
    return problem


@pytest.fixture(scope="session")
def ft06() -> TransportProblem:
    """Fisher and Thompson's 6 x 6 job shop (optimum 55), as a robot-free transport instance."""
    problem = load_problem(INSTANCES / "transport" / "ft06.json")
    assert isinstance(problem, TransportProblem)
    return problem


@pytest.fixture(scope="session")
def bilge_ulusoy_cell() -> TransportProblem:
    """Bilge and Ulusoy's job set 1 in layout 1 (EX11), with its transport robots."""
    problem = load_problem(INSTANCES / "transport" / "bilge-ulusoy-EX11.json")
    assert isinstance(problem, TransportProblem)
    return problem


@pytest.fixture(scope="session")
def make_temporal() -> Callable[..., TemporalProblem]:
    """:func:`tests.helpers.temporal.temporal`, for tests that prefer a fixture to an import."""
    return temporal
