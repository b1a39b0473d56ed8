"""Checks shared by the problem kinds' constructors: ids, fields, failures and graphs.

Ids are non-empty strings. The supported magnitudes and their checks (:func:`check_int`,
:func:`check_count`, :func:`check_horizon`) are :mod:`robosched.problems.limits`; they
stay importable from here.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from typing import Any

from robosched.errors import InputError, require
from robosched.problems.limits import MAX_COUNT, MAX_HORIZON, MAX_TIME, check_count, check_horizon, check_int


def check_id(value: object, field: str) -> str:
    require(isinstance(value, str) and value != "", field, "must be a non-empty string id")
    return value  # type: ignore[return-value]


def check_unique(ids: Iterable[str], field: str) -> None:
    seen: set[str] = set()
    for i in ids:
        if i in seen:
            raise InputError(field, f"duplicate id {i!r}")
        seen.add(i)


def check_time_options(options: Mapping[str, object]) -> None:
    """The method options that are times (``horizon``), checked like an instance's times."""
    if "horizon" in options and options["horizon"] is not None:
        check_int(options["horizon"], "horizon", maximum=MAX_HORIZON)


def check_known(value: str, known: Mapping[str, object] | set[str], field: str, what: str) -> None:
    if not isinstance(value, str) or value not in known:
        raise InputError(field, f"unknown {what} id {value!r}")


def check_fields(data: Any, known: Iterable[str], where: str = "") -> None:
    """Refuse keys of the JSON object ``data`` that are not in ``known``.

    A misspelt field is bad input, not an absent one: ``tasks[3].dedline`` would
    otherwise drop a deadline silently. The message names the field's path and the
    closest known name. Non-objects are left to the getters, which name them.
    """
    if not isinstance(data, Mapping):
        return
    names = list(known)
    for key in data:
        if key in names:
            continue
        close = difflib.get_close_matches(str(key), names, n=1)
        hint = f"did you mean {close[0]!r}?" if close else f"known fields: {', '.join(sorted(names))}"
        raise InputError(f"{where}.{key}" if where else str(key), f"unknown field ({hint})")


def check_failures(failures: Iterable[Any], robots: Mapping[str, object] | set[str], *, once_each: bool = True) -> None:
    """Each robot failure names a known robot and a time in range. ``once_each``: a robot
    failing a second time further down the list is refused at that entry ("stops for good"
    happens once: a second time would be a misspelt robot or a merge of two records, and
    which one holds would be a silent guess); without it the kind checks that itself."""
    failed: set[str] = set()
    for i, f in enumerate(failures):
        check_known(f.robot, robots, f"failures[{i}].robot", "robot")
        check_int(f.time, f"failures[{i}].time")
        if once_each:
            repeated = f"robot {f.robot!r} already fails earlier in the list"
            require(f.robot not in failed, f"failures[{i}].robot", repeated)
            failed.add(f.robot)


def check_time_limit(value: object, field: str = "--time-limit") -> float:
    """A time limit in seconds: a finite number > 0 (``nan``, ``inf``, 0 and negatives refused).

    The one check every command that takes a time limit uses (solve, adapt, report, train).
    """
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    if not ok or not math.isfinite(value) or value <= 0:  # type: ignore[arg-type]
        raise InputError(field, f"must be a finite number of seconds > 0, got {value!r}")
    return float(value)  # type: ignore[arg-type]


def find_cycle(nodes: Iterable[str], edges: Iterable[tuple[str, str]]) -> list[str] | None:
    """A directed cycle as a list of nodes (first repeated at the end), or ``None``.

    Used to reject precedence graphs that no schedule can satisfy.
    """
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    for a, b in edges:
        succ.setdefault(a, []).append(b)
        succ.setdefault(b, [])
    colour = dict.fromkeys(succ, 0)  # 0 new, 1 on stack, 2 done
    for root in succ:
        if colour[root]:
            continue
        stack = [(root, iter(succ[root]))]
        path = [root]
        colour[root] = 1
        while stack:
            node, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                colour[node] = 2
                stack.pop()
                path.pop()
            elif colour[nxt] == 1:
                return [*path[path.index(nxt) :], nxt]
            elif colour[nxt] == 0:
                colour[nxt] = 1
                stack.append((nxt, iter(succ[nxt])))
                path.append(nxt)
    return None


def topological_order(nodes: list[str], edges: Iterable[tuple[str, str]]) -> list[str]:
    """Nodes in an order where every edge points forward (the graph must be acyclic)."""
    indeg = dict.fromkeys(nodes, 0)
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    for a, b in edges:
        succ[a].append(b)
        indeg[b] += 1
    ready = [n for n in nodes if indeg[n] == 0]
    order: list[str] = []
    while ready:
        n = ready.pop(0)
        order.append(n)
        for m in succ[n]:
            indeg[m] -= 1
            if indeg[m] == 0:
                ready.append(m)
    return order


def first_clear_start(windows: Iterable[tuple[int, int]], t: int, lead: int, length: int) -> int:
    """The earliest start >= ``t`` such that ``[start - lead, start + length)`` overlaps none
    of the down ``windows`` ``[a, b)`` (a machine's breakdowns: the set-up ``lead`` and the
    processing must both clear them); ``t`` itself for an empty interval. Shared by the
    transport kind (planning) and the executor (a caught operation restarting)."""
    windows = list(windows)
    if lead + length <= 0:
        return t
    while True:
        hit = next((b for a, b in windows if t - lead < b and a < t + length), None)
        if hit is None:
            return t
        t = hit + lead


__all__ = [
    "MAX_COUNT",
    "MAX_HORIZON",
    "MAX_TIME",
    "check_count",
    "check_failures",
    "check_fields",
    "check_horizon",
    "check_id",
    "check_int",
    "check_known",
    "check_time_limit",
    "check_time_options",
    "check_unique",
    "find_cycle",
    "first_clear_start",
    "topological_order",
]
