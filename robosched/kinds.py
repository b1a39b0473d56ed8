"""One :class:`Kind` record per problem kind: where its class, validator, metrics,
generator, shared presolve proof, execution adapter, Gantt rows and importers live.

Why records: code that used to ask ``isinstance(problem, TransportProblem)`` in a chain
asks the problem's record instead, so a new kind is one record (plus its modules), not an
edit in every chain. The targets are ``"module:attribute"`` strings imported on first use,
so importing this module (the validators do) pulls in only the problem classes.
"""

from __future__ import annotations

import functools
import importlib
from dataclasses import dataclass
from typing import Any

from robosched.problems import CoalitionProblem, TemporalProblem, TransportProblem


@dataclass(frozen=True)
class Kind:
    """Where one problem kind's parts live.

    ``validator`` and ``metrics`` take ``(problem, schedule)``; ``generator`` is a module
    with ``presets()`` and ``generate_one(preset, rng, name)``; ``presolve`` (or None)
    takes the problem and returns the reason no method can schedule it (a proof shared by
    every method of the kind, checked by :func:`robosched.solve.solve` first) or None;
    ``execution`` is the simulator's adapter (:mod:`robosched.execution.kinds`);
    ``gantt_rows`` gives the Gantt chart's rows and bars; ``importers`` are the
    ``robosched import`` formats that read into this kind."""

    name: str
    problem: type
    validator: str
    metrics: str
    generator: str
    execution: str
    gantt_rows: str
    presolve: str | None = None
    importers: tuple[str, ...] = ()

    def load(self, part: str) -> Any:
        """The object a target field names (its module imported now)."""
        return _load(getattr(self, part))


@functools.cache
def _load(target: str) -> Any:
    module_name, _, attr = target.partition(":")
    module = importlib.import_module(module_name)
    return getattr(module, attr) if attr else module


def _kind(
    name: str, problem: type, gantt_rows: str, presolve: str | None = None, importers: tuple[str, ...] = ()
) -> Kind:
    """The record of a kind whose modules follow the package's naming: ``validate.NAME``
    (``validate_NAME``, ``NAME_metrics``), ``generators.NAME`` and the adapter ``NAME.upper()``
    in :mod:`robosched.execution.kinds`. A kind laid out otherwise builds its :class:`Kind`
    directly."""
    return Kind(
        name, problem,
        validator=f"robosched.validate.{name}:validate_{name}",
        metrics=f"robosched.validate.{name}:{name}_metrics",
        generator=f"robosched.generators.{name}",
        execution=f"robosched.execution.kinds:{name.upper()}",
        gantt_rows=gantt_rows, presolve=presolve, importers=importers,
    )


KINDS: dict[str, Kind] = {
    kind.name: kind
    for kind in (
        _kind("temporal", TemporalProblem, "robosched.plotting:task_rows", importers=("schedulenet",)),
        _kind("coalition", CoalitionProblem, "robosched.plotting:task_rows"),
        _kind(
            "transport", TransportProblem, "robosched.plotting:transport_rows",
            presolve="robosched.analysis.transport:failure_infeasibility", importers=("jssp", "bilge-ulusoy"),
        ),
    )
}


def kind_of(problem: object) -> Kind:
    """The record of ``problem``'s kind; anything else raises TypeError."""
    for kind in KINDS.values():
        if isinstance(problem, kind.problem):
            return kind
    raise TypeError(f"not a robosched problem: {type(problem).__name__}")


__all__ = ["KINDS", "Kind", "kind_of"]
