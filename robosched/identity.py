"""Which instance a result or a warm start belongs to.

Why: generated instances share names (``small-r2-0000`` of seed 1 and of seed 11), so a
name says little about a file's content. Every result carries
:func:`fingerprint` of the instance it was checked against (set by
:func:`robosched.contract.enforce`, the one place every result passes), and
``robosched validate`` and ``--warm-start`` compare it with the instance at hand. Result
files written before fingerprints existed fall back to the name check.

A warm start that names tasks, robots, jobs or stations the instance does not have, or
that is a schedule of another kind, used to be dropped silently as a hint;
:func:`check_warm_start` refuses it instead, naming the unknown ids.
"""

from __future__ import annotations

import hashlib
import json
import weakref
from typing import Any

from robosched.errors import InputError
from robosched.problems import Problem, Schedule

FINGERPRINT_CHARS = 16  # hex digits of sha256 kept: 64 bits, ample to tell files apart


_CACHE: dict[int, str] = {}  # id(problem) -> fingerprint, dropped when the problem is collected


def fingerprint(problem: Problem) -> str:
    """The first 16 hex digits of the sha256 of the instance's canonical JSON.

    Content only: the name is left out (a renamed copy is the same instance; the name is
    compared on its own), keys are sorted and integral floats written as integers, so the
    fingerprint survives a save and a load. Problems are immutable, so it is computed once
    per problem object (every result passing the contract needs it; about 0.1 s at 5000
    tasks x 50 robots, most of it ``to_dict`` and ``json.dumps`` of the 2 MB text)."""
    key = id(problem)
    cached = _CACHE.get(key)
    if cached is None:
        cached = _content_fingerprint(problem)
        try:
            weakref.finalize(problem, _CACHE.pop, key, None)
            _CACHE[key] = cached
        except TypeError:  # an object without weak references: not cached
            pass
    return cached


def _content_fingerprint(problem: Problem) -> str:
    data = problem.to_dict()
    data.pop("name", None)
    text = json.dumps(_canonical(data), sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()[:FINGERPRINT_CHARS]


#: leaves that JSON writes as they are: a container holding only these (and, for a dict,
#: string keys) is already canonical
_PLAIN = frozenset({str, int, bool, type(None)})
_STR = frozenset({str})


def _canonical(value: Any) -> Any:
    """``value`` with integral floats as ints, tuples as lists and keys as strings.

    Why the shortcuts: the walk visited every leaf in Python (a 5000-task instance holds
    250,000 durations: most of the fingerprint's time); a dict or list of plain leaves,
    checked at C speed, is kept as it is, since JSON writes it exactly as its copy, and a
    plain value inside a container that must be copied is not visited."""
    kind = type(value)
    if kind is dict:
        if set(map(type, value)) <= _STR and set(map(type, value.values())) <= _PLAIN:
            return value
    elif (kind is list or kind is tuple) and set(map(type, value)) <= _PLAIN:
        return value
    if isinstance(value, dict):
        return {str(k): v if type(v) in _PLAIN else _canonical(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [v if type(v) in _PLAIN else _canonical(v) for v in value]
    if isinstance(value, float) and value.is_integer():
        return int(value)
    return value


def check_warm_start(problem: Problem, schedule: object) -> None:
    """Refuse a warm start that is not a :class:`Schedule`, is a schedule of another kind
    or names ids the instance lacks (:class:`InputError` for ``warm_start``)."""
    if not isinstance(schedule, Schedule):
        raise InputError("warm_start", f"must be a Schedule, got {type(schedule).__name__}")
    transport = problem.kind == "transport"
    other = bool(schedule.assignments) if transport else bool(schedule.operations or schedule.moves)
    if other:
        has = "assignments (a temporal or coalition schedule)" if transport else "operations or moves (a transport schedule)"
        raise InputError("warm_start", f"holds {has}, not a {problem.kind} schedule")
    unknown = _unknown_ids(problem, schedule)
    if unknown:
        raise InputError("warm_start", "names ids the instance does not have: " + "; ".join(unknown))


def _unknown_ids(problem: Problem, schedule: Schedule) -> list[str]:
    """``"tasks 'x', 'y'"``-style lists of the schedule's ids missing from ``problem``."""
    if problem.kind == "transport":
        jobs = {j.id for j in problem.jobs}  # type: ignore[attr-defined]
        stations = {s.id for s in problem.stations}  # type: ignore[attr-defined]
        robots = {r.id for r in problem.robots}  # type: ignore[attr-defined]
        found = {
            "jobs": [o.job for o in schedule.operations] + [m.job for m in schedule.moves],
            "machines": [o.machine for o in schedule.operations],
            "robots": [m.robot for m in schedule.moves],
            "stations": [s for m in schedule.moves for s in (m.origin, m.destination)],
        }
        known = {"jobs": jobs, "machines": stations, "robots": robots, "stations": stations}
    else:
        robot_ids = problem.robots if problem.kind == "temporal" else [r.id for r in problem.robots]  # type: ignore[attr-defined]
        found = {
            "tasks": [a.task for a in schedule.assignments],
            "robots": [r for a in schedule.assignments for r in a.robots],
        }
        known = {"tasks": {t.id for t in problem.tasks}, "robots": set(robot_ids)}  # type: ignore[attr-defined]
    out = []
    for what, ids in found.items():
        missing = list(dict.fromkeys(i for i in ids if i not in known[what]))
        if missing:
            shown = ", ".join(repr(i)[:40] for i in missing[:5])
            more = f" and {len(missing) - 5} more" if len(missing) > 5 else ""
            out.append(f"{what} {shown}{more}")
    return out


__all__ = ["FINGERPRINT_CHARS", "check_warm_start", "fingerprint"]
