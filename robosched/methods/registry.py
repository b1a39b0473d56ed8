"""The method registry: one :class:`MethodSpec` per (kind, method), each naming its module
lazily and declaring its options.

Why records and not bare ``"module:function"`` strings: the call signature is written
once (:class:`Method`), the common arguments travel as one checked value
(:class:`SolveSettings`), and each method's options are declared data that
:func:`robosched.solve.check_options`, ``robosched methods KIND`` and the docs' method
table all read, so none of them can drift from the others. Importing this module imports
no method (so ``robosched validate`` never pays for torch or OR-Tools).
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, MutableMapping
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, Protocol

from robosched.errors import InputError
from robosched.settings import SolveSettings

if TYPE_CHECKING:
    from robosched.problems import Problem
    from robosched.result import Result


class Method(Protocol):
    """The call every registered method answers: the problem, the common settings as one
    :class:`SolveSettings`, then the method's own declared options as keywords (and its
    backend's parameters where it declares a passthrough).

    A method may type ``problem`` as its own kind's class; :func:`robosched.solve.solve`
    only ever passes it a problem of the kind it is registered for.
    """

    def __call__(self, problem: Problem, settings: SolveSettings, /, **options: Any) -> Result: ...


#: the value types an :class:`Option` may declare, as the docs name them
OPTION_TYPES = ("int", "number", "bool", "str", "path", "callable", "any")


@dataclass(frozen=True)
class Option:
    """One declared option of a method: what ``-O NAME=VALUE`` (or ``NAME=...`` in
    Python) may set.

    ``type`` is one of :data:`OPTION_TYPES` (``number`` takes an int or a float, never a
    boolean); ``choices`` lists the values allowed (for a ``str`` option, the only ones;
    for another type, extra ones such as ``"auto"``); ``minimum``/``maximum`` bound a
    number (``open_minimum``/``open_maximum``: the bound itself is excluded);
    ``nullable``: ``None`` (JSON ``null``) is allowed. ``default`` is shown as written
    (a string such as ``"by size"`` where the method picks it).
    """

    name: str
    type: str
    default: Any = None
    doc: str = ""
    choices: tuple[Any, ...] = ()
    minimum: float | None = None
    maximum: float | None = None
    open_minimum: bool = False
    open_maximum: bool = False
    nullable: bool = False

    def __post_init__(self) -> None:
        if self.type not in OPTION_TYPES:
            raise ValueError(f"option {self.name!r}: type {self.type!r} is not one of {', '.join(OPTION_TYPES)}")

    def domain(self) -> str:
        """What the option takes, in words (for the docs and the refusal message)."""
        from robosched.methods.options import domain

        return domain(self)


@dataclass(frozen=True)
class MethodSpec:
    """One registered method: its kind and name, a one-line doc, its module's function as
    ``"module:function"`` (imported only when the method runs), its declared options and,
    for a method that hands undeclared names to its backend, what those are
    (``passthrough``, a key of :data:`robosched.methods.options.PASSTHROUGHS`, e.g.
    ``"CP-SAT parameters"``). ``notes``: the longer description the docs' table shows."""

    kind: str
    name: str
    doc: str
    target: str
    options: tuple[Option, ...] = ()
    passthrough: str | None = None
    notes: str = ""

    def option(self, name: str) -> Option | None:
        """The declared option ``name``, or None."""
        return next((o for o in self.options if o.name == name), None)

    def load(self) -> Method:
        """The method's function (its module imported now)."""
        module_name, func_name = self.target.split(":")
        fn: Method = getattr(importlib.import_module(module_name), func_name)
        return fn

    @property
    def module(self) -> str:
        return self.target.split(":")[0]


#: the one-line doc of a kind's plain MILP (its model in :mod:`robosched.formulations.milp`)
MILP_DOC = "Pyomo MILP (big-M disjunctions), HiGHS through highspy by default"


def milp_method(kind: str, options: tuple[Option, ...], passthrough: str, notes: str) -> MethodSpec:
    """A kind's plain MILP: the method ``milp``, :data:`MILP_DOC`, and the function
    ``solve`` of ``robosched.formulations.milp.<kind>``.

    Why one helper: the kinds' MILP records differ only in their options and notes, so the
    name, the doc and where the method lives are written once."""
    return MethodSpec(kind, "milp", MILP_DOC, f"robosched.formulations.milp.{kind}:solve", options, passthrough,
                      notes=notes)


_SPECS: dict[tuple[str, str], MethodSpec] = {}
_BUILTIN_LOADED: list[bool] = []


def _table() -> dict[tuple[str, str], MethodSpec]:
    """Every registered spec; the built-in catalogue is read on first use."""
    if not _BUILTIN_LOADED:
        _BUILTIN_LOADED.append(True)
        from robosched.methods.catalogue import BUILTIN

        for spec in BUILTIN:
            _SPECS.setdefault((spec.kind, spec.name), spec)
    return _SPECS


def register(spec: MethodSpec, *, replace: bool = False) -> MethodSpec:
    """Add ``spec`` to the registry (a new method is this record plus its module).

    A (kind, name) already registered is refused unless ``replace``; an option declared
    twice, an unknown kind or an unknown passthrough is a programming error."""
    from robosched.methods.options import PASSTHROUGHS
    from robosched.problems import KINDS

    table = _table()
    if spec.kind not in KINDS:
        raise ValueError(f"unknown kind {spec.kind!r} (one of {', '.join(KINDS)})")
    if ":" not in spec.target:
        raise ValueError(f"target {spec.target!r} is not 'module:function'")
    names = [o.name for o in spec.options]
    if len(set(names)) != len(names):
        raise ValueError(f"method {spec.name!r}: an option is declared twice")
    if spec.passthrough is not None and spec.passthrough not in PASSTHROUGHS:
        raise ValueError(f"unknown passthrough {spec.passthrough!r} (one of {', '.join(PASSTHROUGHS)})")
    key = (spec.kind, spec.name)
    if key in table and not replace:
        raise ValueError(f"method {spec.name!r} is already registered for {spec.kind!r}")
    table[key] = spec
    return spec


def unregister(kind: str, name: str) -> None:
    """Remove a registered method (for tests that register one at runtime)."""
    _table().pop((kind, name), None)


def specs(kind: str | None = None) -> list[MethodSpec]:
    """The registered specs (of ``kind``), in registration order."""
    return [s for s in _table().values() if kind is None or s.kind == kind]


def methods_for(kind: str) -> list[str]:
    """Names of the methods registered for ``kind``, in registration order."""
    return [s.name for s in specs(kind)]


def spec(kind: str, method: str) -> MethodSpec:
    """The spec of ``method`` for ``kind``; an unknown one raises InputError naming the known."""
    found = _table().get((kind, method))
    if found is None:
        raise InputError(
            "method", f"unknown method {method!r} for kind {kind!r} (one of {', '.join(methods_for(kind))})"
        )
    return found


class Targets(MutableMapping[tuple[str, str], str]):
    """A live view ``(kind, method) -> "module:function"`` of the registry (the shape of
    the former ``METHODS`` dict, which callers still read). Setting a key registers a
    method without options (or retargets one); deleting it unregisters it."""

    def __getitem__(self, key: tuple[str, str]) -> str:
        return _table()[key].target

    def __setitem__(self, key: tuple[str, str], target: str) -> None:
        old = _table().get(key)
        kind, name = key
        register(MethodSpec(kind, name, "", target) if old is None else replace(old, target=target), replace=True)

    def __delitem__(self, key: tuple[str, str]) -> None:
        del _table()[key]

    def __iter__(self) -> Iterator[tuple[str, str]]:
        return iter(list(_table()))

    def __len__(self) -> int:
        return len(_table())


__all__ = ["MILP_DOC", "Method", "MethodSpec", "OPTION_TYPES", "Option", "SolveSettings", "Targets", "methods_for",
           "milp_method", "register", "spec", "specs", "unregister"]
