"""The worked example of docs/extending.md: a new method is one registry record and one
function; registered at runtime, it is solved through ``robosched.solve``, its options are
checked from its declaration, and the contract checks its result."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from robosched.errors import InputError
from robosched.methods import MethodSpec, Option, register, unregister
from robosched.problems import Schedule, TemporalProblem, TemporalTask
from robosched.problems.schedule import Assignment
from robosched.result import Result, Status
from robosched.settings import SolveSettings


# --8<-- [start:method]
def serial(problem: TemporalProblem, settings: SolveSettings, *, order: str = "given") -> Result:
    """A :class:`robosched.methods.registry.Method`: every task on its fastest robot, one after another."""
    tasks = list(problem.tasks)
    if order == "shortest":
        tasks.sort(key=lambda t: min(t.durations.values()))
    rows, now = [], 0
    for t in tasks:
        robot = min(t.durations, key=lambda r: (t.durations[r], r))
        start = max(now, int(t.release or 0))
        now = start + t.durations[robot]
        rows.append(Assignment(t.id, (robot,), start, now))
    return Result(method="serial", status=Status.FEASIBLE, objective=float(now), schedule=Schedule(tuple(rows)))


SERIAL = MethodSpec(
    kind="temporal",
    name="serial",
    doc="every task on its fastest robot, one after another",
    target=f"{__name__}:serial",
    options=(Option("order", "str", "given", "the order tasks run in", choices=("given", "shortest")),),
)
# --8<-- [end:method]


@pytest.fixture
def registered() -> Iterator[MethodSpec]:
    register(SERIAL)
    yield SERIAL
    unregister("temporal", "serial")


def _problem() -> TemporalProblem:
    return TemporalProblem(
        robots=("a", "b"),
        tasks=(TemporalTask("1", {"a": 3, "b": 5}), TemporalTask("2", {"a": 4, "b": 2}), TemporalTask("3", {"a": 1, "b": 1})),
    )


def test_a_registered_method_solves_through_robosched_solve(registered: MethodSpec) -> None:
    from robosched.solve import METHODS, methods_for, solve

    assert "serial" in methods_for("temporal") and METHODS[("temporal", "serial")] == registered.target
    result = solve(_problem(), "serial", time_limit=1)
    assert result.status is Status.FEASIBLE and result.objective == 6 and result.kind == "temporal"
    assert solve(_problem(), "serial", order="shortest").objective == 6


def test_its_options_are_checked_from_the_declaration(registered: MethodSpec) -> None:
    from robosched.solve import solve

    with pytest.raises(InputError, match=r"has no option ordr \(its options: order; did you mean 'order'\?\)"):
        solve(_problem(), "serial", ordr="shortest")
    with pytest.raises(InputError, match="order: must be one of given, shortest, got 'longest'"):
        solve(_problem(), "serial", order="longest")


def test_it_appears_in_the_generated_docs_and_is_gone_after(registered: MethodSpec) -> None:
    from robosched.methods import docs

    assert "`serial`" in docs.generated()
    unregister("temporal", "serial")
    assert "`serial`" not in docs.generated()


def test_a_wrong_record_is_refused() -> None:
    from dataclasses import replace

    with pytest.raises(ValueError, match="unknown kind"):
        register(replace(SERIAL, kind="nosuch"))
    with pytest.raises(ValueError, match="already registered"):
        register(replace(SERIAL, name="edf"))


def test_the_docs_show_this_example() -> None:
    """docs/extending.md quotes the record and the function above, as they are."""
    from tests.helpers.paths import REPO

    text = (REPO / "tests" / "methods" / "test_extending.py").read_text(encoding="utf-8")
    code = text.split("# --8<-- [start:method]\n")[1].split("# --8<-- [end:method]\n")[0].rstrip()
    assert code in (REPO / "docs" / "extending.md").read_text(encoding="utf-8")
