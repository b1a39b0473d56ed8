"""The whole report: instances -> runs (parallel, resumable) -> table -> report files.

The runs go to local processes, or to a Dask cluster (``cluster=``, see
:mod:`robosched.executors`); the folder is the same either way.

Output folder layout::

    rows.jsonl        one JSON line per finished (instance, method), appended as it finishes
    instances.json    the instances of this run (name, kind, group, size, source, fingerprint)
    instances/        generated (preset) instances as JSON, so the report can be re-read
    runs.csv          the table of runs (runs.parquet too when pyarrow is importable)
    report.md         Markdown, linking the PNGs beside it
    report.html       one self-contained page (PNGs embedded), opens offline
    *.png             figures
    .robosched-report.json   the manifest: the files this report wrote (a re-run deletes
                      only the figures listed there, never other files of the folder)
    .robosched.lock   held (flock) while a report runs: a second report into the same
                      folder is refused, naming the pid that holds it
"""

from __future__ import annotations

import contextlib
import errno
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from robosched.errors import InputError, require
from robosched.executors import EXTRA_HINT, ClusterSpec, distributed_available, parse_cluster
from robosched.io import write_json
from robosched.report import table as tb
from robosched.report import writer
from robosched.report.instances import ReportInstance, collect
from robosched.report.runner import (
    ERROR,
    Job,
    RunSummary,
    answers,
    check_rows_file,
    hard_limit_for,
    read_rows,
    run_jobs,
    untrusted,
)

ROWS_FILE = "rows.jsonl"
LOCK_FILE = ".robosched.lock"


@contextlib.contextmanager
def folder_lock(folder: Path) -> Iterator[None]:
    """Hold ``folder``'s lock while the block runs: one report per folder at a time.

    Why: two reports into one folder would each compute every pair, and each would read
    the other's rows (computed with other settings) into its report. ``flock`` is
    released by the kernel when the holder dies, so a killed report never leaves the
    folder locked; the holder's pid is written into the file for the message."""
    import fcntl

    path = folder / LOCK_FILE
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0), 0o666)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError("--out", f"{path} is a symbolic link; remove it") from None
        raise
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            raise InputError("--out", f"{folder} is in use by another robosched report (pid {holder})") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        try:
            yield
        finally:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, 0)
    finally:
        os.close(fd)  # closing the descriptor releases the lock


@dataclass
class ReportOutcome:
    summary: RunSummary
    files: list[Path]
    skipped_pairs: list[tuple[str, str]]  # (instance, method) with the method not for that kind


def available_methods(kind: str) -> list[str]:
    """Registered methods for ``kind`` whose module can be imported here."""
    import importlib.util

    from robosched.solve import METHODS, methods_for

    out = []
    for m in methods_for(kind):
        module = METHODS[(kind, m)].split(":")[0]
        try:
            if importlib.util.find_spec(module) is not None:
                out.append(m)
        except (ImportError, ValueError):
            continue
    return out


def plan(
    instances: list[ReportInstance],
    methods: list[str] | None,
    time_limit: float,
    seed: int,
    threads: int | None,
    options: dict[str, Any] | None = None,
) -> tuple[list[Job], list[tuple[str, str]]]:
    """Jobs for every (instance, method) the method is registered for; the rest skipped.

    ``methods=None`` means every method available for each instance's kind.
    """
    from robosched.solve import METHODS

    if methods is not None:
        known = {m for (_, m) in METHODS}
        unknown = [m for m in methods if m not in known]
        require(not unknown, "methods", f"unknown method(s) {', '.join(unknown)} (known: {', '.join(sorted(known))})")
    jobs, skipped = [], []
    avail: dict[str, list[str]] = {}
    for inst in instances:
        if methods is None:
            chosen = avail.setdefault(inst.kind, available_methods(inst.kind))
        else:
            chosen = methods
        for m in chosen:
            if (inst.kind, m) in METHODS:
                jobs.append(
                    Job(inst, m, float(time_limit), int(seed), threads, hard_limit_for(time_limit), options or {})
                )
            else:
                skipped.append((inst.name, m))
    return jobs, skipped


def make_report(
    specs: list[str],
    out: str | os.PathLike[str],
    methods: list[str] | None = None,
    time_limit: float = 10.0,
    jobs: int = 2,
    seed: int = 0,
    threads: int | None = 1,
    fresh: bool = False,
    on_row: Callable[[dict[str, Any], int, int], None] | None = None,
    title: str | None = None,
    command: str | None = None,
    cluster: str | ClusterSpec | None = None,
    robustness: list[str | os.PathLike[str]] | None = None,
) -> ReportOutcome:
    """Run what is missing and write the report into ``out`` (see the module docstring).
    ``robustness``: ``robosched simulate`` output folders, shown in an optional section.

    ``cluster``: ``tcp://host:port`` of a running Dask scheduler, or ``local:N`` to start
    N worker processes here (one thread each); ``None`` runs ``jobs`` local processes.
    The rows are the same either way (runtimes aside). On a cluster ``threads=None``
    means 1: each worker thread runs one single-threaded solver, so nothing oversubscribes.
    """
    from robosched.problems.common import check_time_limit

    time_limit = check_time_limit(time_limit, "time-limit")
    require(jobs >= 0, "jobs", f"must be >= 0 (0 = in this process), got {jobs}")
    require(threads is None or threads >= 1, "threads", f"must be >= 1, got {threads}")
    spec = parse_cluster(cluster, "cluster")
    require(spec is None or distributed_available(), "cluster", f"--cluster {spec} needs dask.distributed: {EXTRA_HINT}")
    if spec is not None and threads is None:
        threads = 1
    folder = Path(out)
    if folder.exists() and not folder.is_dir():
        raise InputError("out", f"{folder} exists and is not a directory")
    instances = collect(list(specs), seed)
    job_list, skipped = plan(instances, methods, time_limit, seed, threads)
    require(bool(job_list), "methods", "no (instance, method) pair to run: no method is registered for these kinds")
    sims = [writer.check_robustness(sim) for sim in robustness or []]  # before any run
    folder.mkdir(parents=True, exist_ok=True)
    with folder_lock(folder):
        return _locked_report(
            folder, specs, instances, job_list, skipped, methods, time_limit, jobs, seed, threads, fresh, on_row,
            title, command, spec, sims,
        )


def _locked_report(
    folder: Path,
    specs: list[str],
    instances: list[ReportInstance],
    job_list: list[Job],
    skipped: list[tuple[str, str]],
    methods: list[str] | None,
    time_limit: float,
    jobs: int,
    seed: int,
    threads: int | None,
    fresh: bool,
    on_row: Callable[[dict[str, Any], int, int], None] | None,
    title: str | None,
    command: str | None,
    spec: ClusterSpec | None,
    robustness: list[Path],
) -> ReportOutcome:
    """:func:`make_report`'s work once the folder is locked: runs, table, report files."""
    rows_path = folder / ROWS_FILE
    check_rows_file(rows_path)
    if fresh and rows_path.exists():
        rows_path.unlink()
    (folder / "instances").mkdir(exist_ok=True)
    for inst in instances:
        if inst.path is None:
            write_json(folder / "instances" / f"{inst.name}.json", inst.data)
    index = [inst.index_entry() for inst in instances]
    write_json(folder / "instances.json", index)

    summary = run_jobs(job_list, rows_path, workers=jobs, on_row=on_row, cluster=spec)

    rows = _rows_of(job_list, rows_path)
    df = tb.frame(rows)
    files = tb.save(df, folder)
    from robosched.solve import METHODS

    method_order = list(methods) if methods is not None else list(dict.fromkeys(m for (_, m) in METHODS))
    config = {
        "title": title,
        "instances": list(specs),
        "methods": method_order,
        "time_limit": time_limit,
        "seed": seed,
        "threads": threads,
        "jobs": jobs if spec is None else f"{spec} (Dask cluster, one per worker thread)",
        "cluster": None if spec is None else str(spec),
        "cpus": os.cpu_count(),
        "command": command,
        "robustness": [str(x) for x in robustness or []],
    }
    files.extend(writer.write(rows, df, index, folder, config, also=[rows_path, folder / "instances.json", *files]))
    files.extend(writer.written_figures(folder))
    return ReportOutcome(summary, files, skipped)


def _rows_of(job_list: list[Job], rows_path: Path) -> list[dict[str, Any]]:
    """The stored rows that answer this run's jobs: computed with these settings on this
    content, and (errors aside) with claims that hold, so nothing computed with other
    settings, and no edited row, reaches the report."""
    by_key = {j.key: j for j in job_list}
    out = []
    for row in read_rows(rows_path):
        job = by_key.get((row["instance"], row["method"]))
        if job is not None and answers(row, job) and (row.get("status") == ERROR or untrusted(row, job) is None):
            out.append(row)
    return out
