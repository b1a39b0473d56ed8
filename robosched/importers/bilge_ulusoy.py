"""Bilge & Ulusoy (1995) job shop with AGVs -> :class:`TransportProblem`.

The benchmark file (``../shared/benchmarks/bilge-ulusoy/jobsets_and_layouts.txt``) lists
10 job sets (``set k: ...`` then lines ``  Jx: M1(8) M2(16) ...``) and 4 layouts
(``layout j:`` then a 5x5 travel-time matrix, order L/U M1 M2 M3 M4). Instance ``EXij`` is
job set ``i`` (1..10) with layout ``j`` (1..4), e.g. ``EX11``, ``EX104``.

Conventions of the benchmark: two identical vehicles ``V1``, ``V2`` start at ``L/U``; every
job starts (and, with ``return_to_end``, ends) at ``L/U`` (a tray); loaded and empty travel
both use the layout matrix; machine buffers are unlimited (non-blocking). The usually
published makespan ends with the last operation, so ``return_to_end`` defaults to False.
Names: ``EX11``, or ``EX11-return`` with the return trip.
"""

from __future__ import annotations

import os
import re

from robosched.errors import InputError
from robosched.importers._text import ints, read_lines
from robosched.problems.transport import Job, Operation, Station, TransportProblem, TransportRobot

LU = "L/U"
STATION_ORDER = (LU, "M1", "M2", "M3", "M4")
_SET = re.compile(r"^set\s+(\d+)\s*:")
_JOB = re.compile(r"^(J\d+)\s*:\s*(.*)$")
_OP = re.compile(r"^M(\d+)\((\d+)\)$")
_LAYOUT = re.compile(r"^layout\s+(\d+)\s*:\s*$")
# The benchmark's 10 job sets x 4 layouts; matched whole, so ``EX999`` is not read as job set 99
_INSTANCE = re.compile(r"^EX(10|[1-9])([1-4])$")
INSTANCE_CHOICES = "EXij with job set i in 1..10 and layout j in 1..4 (EX11, EX12, ..., EX14, EX21, ..., EX104)"


def parse_instance_name(instance: str) -> tuple[int, int]:
    """``"EX104"`` -> (10, 4): job set ``i`` is every digit but the last, layout the last."""
    m = _INSTANCE.match(instance.strip().upper())
    if not m:
        raise InputError("instance", f"no instance {instance!r}: expected {INSTANCE_CHOICES}")
    return int(m.group(1)), int(m.group(2))


def _parse(path: str) -> tuple[dict[int, list[tuple[str, list[tuple[str, int]], int]]], dict[int, list[list[int]]]]:
    sets: dict[int, list[tuple[str, list[tuple[str, int]], int]]] = {}
    layouts: dict[int, list[list[int]]] = {}
    current_set: int | None = None
    current_layout: int | None = None
    for lineno, text in read_lines(path):
        if text.startswith("#"):
            continue
        if m := _SET.match(text):
            current_set, current_layout = int(m.group(1)), None
            sets[current_set] = []
            continue
        if m := _LAYOUT.match(text):
            current_layout, current_set = int(m.group(1)), None
            layouts[current_layout] = []
            continue
        if m := _JOB.match(text):
            if current_set is None:
                raise InputError(f"line {lineno}", "job line outside a 'set k:' block", file=path)
            ops = []
            for tok in m.group(2).split():
                om = _OP.match(tok)
                if not om:
                    raise InputError(f"line {lineno}", f"expected operations like M1(8), got {tok!r}", file=path)
                ops.append((f"M{om.group(1)}", int(om.group(2))))
            if not ops:
                raise InputError(f"line {lineno}", f"job {m.group(1)} has no operations", file=path)
            sets[current_set].append((m.group(1), ops, lineno))
            continue
        if current_layout is not None:
            row = ints(text, lineno, path)
            if len(row) != len(STATION_ORDER):
                raise InputError(f"line {lineno}", f"expected {len(STATION_ORDER)} travel times (L/U M1..M4)", file=path)
            layouts[current_layout].append(row)
            continue
        raise InputError(f"line {lineno}", f"unexpected line {text!r}", file=path)
    return sets, layouts


def read_bilge_ulusoy(
    path: str | os.PathLike[str], instance: str = "EX11", return_to_end: bool = False
) -> TransportProblem:
    """Read instance ``EXij`` from the Bilge-Ulusoy benchmark file."""
    file = str(path)
    try:
        set_no, layout_no = parse_instance_name(instance)
    except InputError as exc:
        raise exc.with_file(file) from None
    sets, layouts = _parse(file)
    if set_no not in sets:
        raise InputError("instance", f"job set {set_no} not in the file (sets: {sorted(sets)})", file=file)
    if layout_no not in layouts:
        raise InputError("instance", f"layout {layout_no} not in the file (layouts: {sorted(layouts)})", file=file)
    matrix = layouts[layout_no]
    if len(matrix) != len(STATION_ORDER):
        raise InputError(f"layout {layout_no}", f"expected a {len(STATION_ORDER)}x{len(STATION_ORDER)} matrix", file=file)
    if not sets[set_no]:
        raise InputError(f"set {set_no}", "job set has no jobs", file=file)
    stations = (Station(LU, "tray"), *(Station(m, "machine") for m in STATION_ORDER[1:]))
    jobs = []
    for job_id, ops, lineno in sets[set_no]:
        for machine, _ in ops:
            if machine not in STATION_ORDER:
                raise InputError(f"line {lineno}", f"unknown machine {machine} (M1..M4)", file=file)
        jobs.append(Job(job_id, tuple(Operation((m,), p) for m, p in ops), start=LU, end=LU))
    name = f"EX{set_no}{layout_no}" + ("-return" if return_to_end else "")
    try:
        return TransportProblem(
            stations=stations,
            jobs=tuple(jobs),
            robots=(TransportRobot("V1", LU), TransportRobot("V2", LU)),
            loaded=tuple(tuple(r) for r in matrix),
            empty=tuple(tuple(r) for r in matrix),
            blocking=False,
            return_to_end=return_to_end,
            name=name,
        )
    except InputError as exc:
        raise exc.with_file(file) from None


def instance_names(path: str | os.PathLike[str]) -> list[str]:
    """Every ``EXij`` the file defines (job sets x layouts)."""
    sets, layouts = _parse(str(path))
    return [f"EX{i}{j}" for i in sorted(sets) for j in sorted(layouts)]
