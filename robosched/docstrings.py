"""Docstring sections that several public functions share, written once.

Why: the registered methods open their Parameters the same way, the six ``solve_model`` functions (CP-SAT and MILP, each kind) take the same run
settings and end in the same Parameters and Returns entries, and the MILP builds take the
same ``deadline``; copied into each docstring, the texts drift apart. A docstring names a
shared part on a line of its own, ``{name}`` (a key of :data:`PARTS`), and
:func:`shared` fills it in when the module is imported, indented as that line and with
the decorator's values, like pandas' ``@doc`` (so ``help()`` and IDEs show the full text).
The docs read the filled text too: mkdocstrings reads the source, so the griffe extension
``docs/griffe_shared.py`` takes the imported function's docstring where a part is named.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable[..., object])

#: name -> the text a ``{name}`` line stands for (``{value}`` fields come from :func:`shared`)
PARTS: dict[str, str] = {
    "method": """\
Parameters
----------
problem, settings
    The instance and the run's settings (:class:`~robosched.settings.SolveSettings`,
    checked by :func:`robosched.solve.solve`); {note}.""",
    "settings": """\
settings
    The run's settings (:class:`~robosched.settings.SolveSettings`); ``None``: the run
    keywords, as :func:`robosched.settings.run_settings` reads them.""",
    "run_options": """\
**options
    The run keywords (where ``settings`` is ``None``), then {passthrough}.""",
    "solved": """\
Returns
-------
Result
    The model as solved, with {read} read from {source}.""",
    "deadline": """\
deadline
    A ``time.perf_counter()`` time (or a :class:`~robosched.formulations.deadline.Deadline`)
    past which the build raises :class:`~robosched.formulations.deadline.BuildTimeout` (a
    method's time limit counts the build); ``None``: the build runs to the end.""",
    "pyomo_model": """\
Returns
-------
pyomo.environ.ConcreteModel
    The model, for a user to extend before :func:`solve_model`.""",
}

_PLACEHOLDER = re.compile(r"^(?P<indent>[ \t]*)\{(?P<name>[a-z_]+)\}[ \t]*$", re.MULTILINE)


def fill(doc: str, **values: str) -> str:
    """``doc`` with each line that is only ``{name}`` replaced by ``PARTS[name]``, its
    ``{value}`` fields filled from ``values``, every line indented as the placeholder.
    An unknown name or a missing value raises ``KeyError`` (at import: a typo cannot ship)."""

    def part(match: re.Match[str]) -> str:
        text = PARTS[match["name"]].format(**values)
        return "\n".join(match["indent"] + line if line else line for line in text.splitlines())

    return _PLACEHOLDER.sub(part, doc)


def has_parts(doc: str | None) -> bool:
    """Whether ``doc`` names a shared part (a line that is only ``{name}``)."""
    return bool(doc) and any(m["name"] in PARTS for m in _PLACEHOLDER.finditer(doc or ""))


def shared(**values: str) -> Callable[[F], F]:
    """A decorator that fills the shared parts of the function's docstring (see :func:`fill`)."""

    def decorate(func: F) -> F:
        func.__doc__ = fill(func.__doc__ or "", **values)
        return func

    return decorate


__all__ = ["PARTS", "fill", "has_parts", "shared"]
