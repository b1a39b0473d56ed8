"""Small helpers that read JSON-like dicts and name the missing or mistyped field."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from robosched.errors import InputError

_MISSING = object()


def _join(where: str, key: str) -> str:
    return f"{where}.{key}" if where else key


def get(data: Any, key: str, where: str = "") -> Any:
    """``data[key]``, or an :class:`InputError` naming ``where.key``."""
    if not isinstance(data, Mapping):
        raise InputError(where or "(top level)", "must be a JSON object")
    value = data.get(key, _MISSING)
    if value is _MISSING:
        raise InputError(_join(where, key), "missing required field")
    return value


def get_opt(data: Any, key: str, where: str = "", default: Any = None) -> Any:
    if not isinstance(data, Mapping):
        raise InputError(where or "(top level)", "must be a JSON object")
    return data.get(key, default)


def get_list(data: Any, key: str, where: str = "") -> list[Any]:
    value = get(data, key, where)
    if not isinstance(value, list):
        raise InputError(_join(where, key), "must be a list")
    return value


def get_opt_list(data: Any, key: str, where: str = "") -> list[Any]:
    """``data[key]`` as a list; missing or ``null`` gives ``[]``; anything else names the field."""
    value = get_opt(data, key, where)
    if value is None:
        return []
    if not isinstance(value, list):
        raise InputError(_join(where, key), "must be a list")
    return value
