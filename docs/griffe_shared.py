"""Griffe extension: docstrings with shared parts are read from the imported function.

Why: mkdocstrings reads docstrings from the source, where a shared part of
:mod:`robosched.docstrings` is still its ``{name}`` line; the imported function carries
the filled text (its ``@shared`` decorator ran), so that text is what the docs show.
"""

from __future__ import annotations

import importlib
import inspect
from typing import Any

import griffe

from robosched.docstrings import has_parts


class SharedDocstrings(griffe.Extension):
    """Replace a docstring that names a shared part by the imported function's docstring."""

    def on_function_instance(self, *, func: griffe.Function, **kwargs: Any) -> None:
        if func.docstring is None or not has_parts(func.docstring.value):
            return
        target: Any = importlib.import_module(func.module.path)
        for name in func.path[len(func.module.path) + 1 :].split("."):
            target = getattr(target, name)
        func.docstring.value = inspect.cleandoc(target.__doc__ or "")
