"""The standard job-shop text format (OR-Library / JSPLIB) -> :class:`TransportProblem`.

Lines starting with ``#`` are comments. The first other line is ``jobs machines``; then one
line per job with ``machine time`` pairs in processing order, machines 0-based. The result
is a classic job shop: stations ``"M{k}"`` for each machine number ``k`` some operation
uses (all of ``M0..M{m-1}`` in the benchmark files), jobs ``"J1".."Jn"``, no robots (a
transport instance without robots). The name is the file's stem (``ft06``).

A machine no operation uses changes no schedule and no makespan, so it is not created:
the instance's size follows the file's operations, not its header (``1 1000000`` no
longer materialises a million stations). Headers above robosched's count limit
(``MAX_COUNT``, README "Supported magnitudes") are refused.
"""

from __future__ import annotations

import os
from pathlib import Path

from robosched.errors import InputError
from robosched.importers._text import ints, read_lines
from robosched.problems.common import MAX_COUNT
from robosched.problems.transport import Job, Operation, Station, TransportProblem


def read_jssp(path: str | os.PathLike[str]) -> TransportProblem:
    """Read one OR-Library job-shop instance."""
    file = str(path)
    lines = [(n, t) for n, t in read_lines(path) if not t.startswith("#")]
    if not lines:
        raise InputError("jobs", "empty file: expected a first line 'jobs machines'", file=file)
    lineno, header = lines[0]
    sizes = ints(header, lineno, file)
    if len(sizes) != 2 or sizes[0] < 1 or sizes[1] < 1:
        raise InputError(f"line {lineno}", f"expected 'jobs machines' (two positive integers), got {header!r}", file=file)
    n_jobs, n_machines = sizes
    if max(sizes) > MAX_COUNT:
        raise InputError(
            f"line {lineno}",
            f'at most {MAX_COUNT} jobs and machines are supported (README "Supported magnitudes"), got {header!r}',
            file=file,
        )
    job_lines = lines[1:]
    if len(job_lines) < n_jobs:
        raise InputError("jobs", f"header says {n_jobs} jobs but only {len(job_lines)} job lines follow", file=file)
    if len(job_lines) > n_jobs:
        extra = job_lines[n_jobs][0]
        raise InputError(f"line {extra}", f"header says {n_jobs} jobs; unexpected extra line", file=file)
    jobs = []
    used: set[int] = set()
    for j, (lineno, text) in enumerate(job_lines, start=1):
        values = ints(text, lineno, file)
        if not values or len(values) % 2:
            raise InputError(f"line {lineno}", "expected pairs 'machine time'", file=file)
        ops = []
        for k in range(0, len(values), 2):
            machine, time = values[k], values[k + 1]
            if not 0 <= machine < n_machines:
                raise InputError(f"line {lineno}", f"machine {machine} out of range 0..{n_machines - 1}", file=file)
            if time < 0:
                raise InputError(f"line {lineno}", f"negative processing time {time}", file=file)
            ops.append(Operation((f"M{machine}",), time))
            used.add(machine)
        jobs.append(Job(f"J{j}", tuple(ops)))
    stations = tuple(Station(f"M{m}", "machine") for m in sorted(used))
    try:
        return TransportProblem(stations=stations, jobs=tuple(jobs), name=Path(path).stem)
    except InputError as exc:
        raise exc.with_file(file) from None
