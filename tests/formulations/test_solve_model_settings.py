"""Every built model's ``solve_model`` takes the methods' ``SolveSettings`` or the run
keywords, read in one place (:func:`robosched.settings.run_settings`).

Why: a caller holding settings passes them on, the keyword calls of the docs keep
working, and a setting given both ways must be refused rather than one of them silently
winning.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from robosched.docstrings import PARTS, fill, has_parts
from robosched.errors import InputError
from robosched.formulations.cpsat import coalition as cp_coalition
from robosched.formulations.cpsat import temporal as cp_temporal
from robosched.formulations.cpsat import transport as cp_transport
from robosched.formulations.milp import coalition as milp_coalition
from robosched.formulations.milp import temporal as milp_temporal
from robosched.formulations.milp import transport as milp_transport
from robosched.result import Status
from robosched.settings import SolveSettings
from tests.formulations.test_transport_exact import tiny

# (model, fixture): solve(instance, settings, **keywords) builds and solves
MODELS: dict[str, tuple[Callable[..., Any], str]] = {
    "cpsat temporal": (lambda p, s, **kw: cp_temporal.solve_model(cp_temporal.build(p), s, **kw), "temporal_tiny"),
    "cpsat coalition": (lambda p, s, **kw: cp_coalition.solve_model(cp_coalition.build(p), s, **kw), "coalition_tiny"),
    "cpsat transport": (lambda p, s, **kw: cp_transport.solve_model(cp_transport.build(p), s, **kw), "transport_exact"),
    "milp temporal": (lambda p, s, **kw: milp_temporal.solve_model(milp_temporal.build(p), p, s, **kw), "temporal_tiny"),
    "milp coalition": (
        lambda p, s, **kw: milp_coalition.solve_model(milp_coalition.build(p), s, **kw), "coalition_tiny"
    ),
    "milp transport": (
        lambda p, s, **kw: milp_transport.solve_model(milp_transport.build(p), s, **kw), "transport_exact"
    ),
}


@pytest.fixture(scope="module")
def transport_exact() -> Any:
    """A tiny transport instance both exact models solve exactly, in well under a second."""
    return tiny(0)


@pytest.mark.parametrize("name", list(MODELS))
def test_settings_and_keywords_solve_alike(name: str, request: pytest.FixtureRequest) -> None:
    solve, fixture = MODELS[name]
    problem = request.getfixturevalue(fixture)
    by_keywords = solve(problem, None, time_limit=20, seed=3, threads=1)
    by_settings = solve(problem, SolveSettings(time_limit=20, seed=3, threads=1))
    assert by_keywords.status is by_settings.status is Status.OPTIMAL, (by_keywords.message, by_settings.message)
    assert by_keywords.objective == by_settings.objective


@pytest.mark.parametrize("name", list(MODELS))
def test_a_setting_given_both_ways_is_refused(name: str, request: pytest.FixtureRequest) -> None:
    solve, fixture = MODELS[name]
    with pytest.raises(InputError, match="seed: given both in settings and as a keyword"):
        solve(request.getfixturevalue(fixture), SolveSettings(time_limit=5), seed=1)


@pytest.mark.parametrize("name", [n for n in MODELS if n != "cpsat temporal"])
def test_a_warm_start_in_settings_is_refused_where_the_model_is_hinted_itself(
    name: str, request: pytest.FixtureRequest
) -> None:
    from robosched.solve import solve as solve_method

    solve, fixture = MODELS[name]
    problem = request.getfixturevalue(fixture)
    plan = solve_method(problem, "cpsat", time_limit=5, threads=1).schedule
    with pytest.raises(InputError, match="warm_start: this model does not read a warm start"):
        solve(problem, SolveSettings(time_limit=5, warm_start=plan))


def test_cpsat_temporal_reads_its_warm_start_from_settings(temporal_tiny) -> None:
    from robosched.solve import solve

    start = solve(temporal_tiny, "edf", time_limit=2).schedule
    r = cp_temporal.solve_model(cp_temporal.build(temporal_tiny), SolveSettings(time_limit=5, threads=1, warm_start=start))
    assert r.metrics["warm_start"] in ("accepted", "guided", "not used")
    with pytest.raises(InputError, match="warm_start: given both"):
        cp_temporal.solve_model(cp_temporal.build(temporal_tiny), SolveSettings(warm_start=start), warm_start=start)


def test_a_bad_time_limit_in_settings_is_refused(temporal_tiny) -> None:
    with pytest.raises(InputError, match="time_limit"):
        cp_temporal.solve_model(cp_temporal.build(temporal_tiny), SolveSettings(time_limit=0))


@pytest.mark.parametrize(
    "func",
    [cp_temporal.solve_model, cp_coalition.solve_model, cp_transport.solve_model, milp_temporal.solve_model,
     milp_coalition.solve_model, milp_transport.solve_model, milp_temporal.build, milp_coalition.build,
     milp_transport.build],
    ids=lambda f: f"{f.__module__}.{f.__name__}",
)
def test_shared_docstring_parts_are_filled(func: Callable[..., Any]) -> None:
    doc = func.__doc__ or ""
    assert not has_parts(doc) and "Parameters\n" in doc and "Returns\n" in doc
    if func.__name__ == "solve_model":
        assert "settings\n" in doc and "run_settings" in doc


def test_an_unknown_part_or_a_missing_value_fails_at_import() -> None:
    with pytest.raises(KeyError):
        fill("    {no_such_part}\n")
    with pytest.raises(KeyError):
        fill("    {solved}\n")  # needs read= and source=
    assert "{settings}" not in fill("    {settings}\n") and set(PARTS) >= {"settings", "run_options", "solved"}
