"""Names of a package loaded on first use (PEP 562), for packages whose import must stay light.

Why: the command line imports ``robosched`` and registers ``report`` on every start; loading
pydantic models, pandas or matplotlib there would slow every command and widen the window
in which a Ctrl-C meets an import (see :mod:`robosched.launch`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_attributes(
    package: str, homes: Mapping[str, str], namespace: dict[str, Any]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package``: name -> its module in ``homes``, imported
    when the name is first read and then kept in ``namespace`` (the package's globals), so
    later reads skip the hook."""

    def __getattr__(name: str) -> Any:
        home = homes.get(name)
        if home is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(home), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted({*namespace, *homes})

    return __getattr__, __dir__


__all__ = ["lazy_attributes"]
