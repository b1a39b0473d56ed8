"""Checks shared by the problem kinds' constructors.

Time is integral everywhere in robosched (durations, deadlines, travel times are ``int``):
the papers' instances are integral and CP-SAT needs integers. Ids are non-empty strings.

Supported magnitudes (README "Supported magnitudes"): every time in an instance is at
most :data:`MAX_TIME` in absolute value, an instance's horizon (its kind's ``horizon()``,
about the sum of all the work plus the latest release) at most :data:`MAX_HORIZON`, and
capacities, payloads and counts at most :data:`MAX_COUNT`. CP-SAT's domains and linear
sums are int64, and the MILP's times are doubles that HiGHS compares within tolerances of
1e-6 to 1e-9; inside these limits both hold every value and sum exactly. Anything larger
is refused at load (:func:`check_int`, :func:`check_horizon`), naming the field, so no
method can give a false answer on it.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from typing import Any

from robosched.errors import InputError, require


def check_id(value: object, field: str) -> str:
    require(isinstance(value, str) and value != "", field, "must be a non-empty string id")
    return value  # type: ignore[return-value]


def check_unique(ids: Iterable[str], field: str) -> None:
    seen: set[str] = set()
    for i in ids:
        if i in seen:
            raise InputError(field, f"duplicate id {i!r}")
        seen.add(i)


# The largest time (duration, release, deadline, wait, |STN bound|, travel, set-up,
# processing, failure or breakdown time) robosched accepts.
MAX_TIME = 10**9
# The largest horizon (a kind's ``horizon()``): far inside int64 (CP-SAT's sums of a few
# thousand such terms) and inside 2**53 (the doubles a MILP's times are).
MAX_HORIZON = 2**40
# The largest capacity, payload, team size or number of anything.
MAX_COUNT = 10**6
_WHAT = {MAX_TIME: "time", MAX_COUNT: "count", MAX_HORIZON: "horizon"}


def _too_large(field: str, limit: int, value: int, bound: str = "at most") -> InputError:
    what = _WHAT.get(limit, "value")
    return InputError(
        field,
        f"must be {bound} {limit} (robosched's {'smallest' if bound == 'at least' else 'largest'} supported "
        f'{what}; see README "Supported magnitudes"), got {value}',
    )


def check_int(value: object, field: str, *, minimum: int | None = 0, maximum: int = MAX_TIME) -> int:
    """An integer (bools refused) in ``[minimum, maximum]`` (``minimum`` ``None``: down to
    ``-maximum``). The default ``maximum`` is :data:`MAX_TIME`: use :data:`MAX_COUNT` for
    capacities and counts. Larger values are refused rather than solved, because beyond
    them CP-SAT's int64 sums and the MILP's doubles are no longer exact."""
    require(
        isinstance(value, int) and not isinstance(value, bool),
        field,
        f"must be an integer, got {value!r}",
    )
    if minimum is None:
        if value < -maximum:  # type: ignore[operator]
            raise _too_large(field, -maximum, value, "at least")  # type: ignore[arg-type]
    elif value < minimum:  # type: ignore[operator]
        raise InputError(field, f"must be >= {minimum}, got {value}")
    if value > maximum:  # type: ignore[operator]
        raise _too_large(field, maximum, value)  # type: ignore[arg-type]
    return value  # type: ignore[return-value]


def check_count(items: Iterable[object], field: str) -> None:
    """At most :data:`MAX_COUNT` entries in ``items`` (tasks, robots, jobs, ...)."""
    n = sum(1 for _ in items)
    if n > MAX_COUNT:
        raise InputError(
            field, f'has {n} entries; robosched supports at most {MAX_COUNT} (see README "Supported magnitudes")'
        )


def check_horizon(horizon: int, field: str = "horizon") -> None:
    """Refuse an instance whose horizon (its kind's ``horizon()``) exceeds :data:`MAX_HORIZON`:
    each time may be in range while their sum, which the models' domains and big-Ms span,
    is not."""
    if horizon > MAX_HORIZON:
        raise InputError(
            field,
            f"the instance's horizon (all the work plus the latest release) is {horizon}, more than "
            f'{MAX_HORIZON} (robosched\'s largest supported horizon; see README "Supported magnitudes")',
        )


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
