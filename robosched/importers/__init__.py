"""Importers for peer formats; ``FORMATS`` maps the CLI's FORMAT name to a reader.

Each reader takes a path (ScheduleNet: the files' common prefix) and returns a validated
problem; malformed input raises :class:`~robosched.errors.InputError` naming the file and
the line or field.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from robosched.importers.bilge_ulusoy import read_bilge_ulusoy
from robosched.importers.jssp import read_jssp
from robosched.importers.schedulenet import read_schedulenet

FORMATS: dict[str, Callable[..., Any]] = {
    "schedulenet": read_schedulenet,
    "jssp": read_jssp,
    "bilge-ulusoy": read_bilge_ulusoy,
}

__all__ = ["FORMATS", "read_bilge_ulusoy", "read_jssp", "read_schedulenet"]
