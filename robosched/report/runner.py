"""Running every (instance, method) pair, in parallel processes, resumably.

Each finished pair becomes one *row* (a flat dict) appended to ``rows.jsonl`` in the output
folder as soon as it arrives, by the parent process only (one writer, one line per row,
flushed), so an interrupted run loses at most the rows in flight. A re-run skips pairs
whose row is already there for the same problem content and settings (time limit, seed,
threads, method options); rows whose worker failed (status ``error``) are retried. A
failing worker never sinks the report: its exception becomes a row with status ``error``
and the message.

Resumed rows are not taken on trust: each row carries a digest of its content, and a row
whose digest does not match, whose schedule the validator rejects, or whose objective,
bound or status disagree with that schedule is recomputed (with a warning), so a hand
edit to ``rows.jsonl`` cannot put a false claim into the report. A line that is not
UTF-8 or not JSON is skipped with a warning. ``rows.jsonl`` is never written through a
symbolic link.

Ctrl-C: workers are started with SIGINT ignored and in a session of their own, so a
terminal's Ctrl-C (SIGINT to the whole process group) reaches only the parent; it stops
recording at once, terminates the workers (the runs in flight leave no row, and no error
row) and re-raises ``KeyboardInterrupt`` for the command to print its resume hint.

Where the pairs run is :mod:`robosched.executors`' seam: this process pool by default,
or a Dask cluster (``cluster=``): the same rows (the same ``run_job`` on the same shipped
instance content), still written here only; on Ctrl-C the cluster's futures are
cancelled and a cluster started for the run is closed.
"""

from __future__ import annotations

import contextlib
import errno
import hashlib
import json
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from robosched.executors import (
    ClusterSpec,
    HardLimitExceeded,
    parse_cluster,
    run_unordered,
    sigint_deferred,
    worker_init,
)
from robosched.report.instances import ReportInstance

ERROR = "error"
ROW_FIELDS = (
    "instance",
    "kind",
    "group",
    "n_tasks",
    "n_robots",
    "method",
    "status",
    "objective",
    "bound",
    "gap",
    "runtime_s",
    "makespan",
    "resource_cost",
    "resource_cost_normalized",
    "idle_rate",
    "weighted",
    "solver_status",
    "source",
    "message",
    "time_limit",
    "seed",
    "fingerprint",
    "finished_at",
    "trace",
)


@dataclass(frozen=True)
class Job:
    """One (instance, method) pair to run, with everything a worker process needs."""

    instance: ReportInstance
    method: str
    time_limit: float
    seed: int
    threads: int | None
    hard_limit: float
    options: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> tuple[str, str]:
        return (self.instance.name, self.method)

    @property
    def settings(self) -> dict[str, Any]:
        """What besides the instance decides a run's outcome: a row computed with other
        settings does not answer this job (a resume with another -t or -O recomputes)."""
        return _plain({"time_limit": self.time_limit, "seed": self.seed, "threads": self.threads,
                       "options": dict(sorted(self.options.items()))})


@dataclass
class RunSummary:
    """What a run did: pairs computed now, pairs found already done, and errors."""

    computed: list[tuple[str, str]] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    errors: list[tuple[str, str]] = field(default_factory=list)


def hard_limit_for(time_limit: float) -> float:
    """Wall-clock cap for one worker call: generous, only there to stop a hung method."""
    return 3.0 * time_limit + 60.0


class _HardTimeout(Exception):
    pass


def _on_alarm(signum: int, frame: Any) -> None:
    raise _HardTimeout()


# kept under their old names: the pool's worker set-up lives in robosched.executors now
_worker_init = worker_init
_sigint_deferred = sigint_deferred


def _plain(value: Any) -> Any:
    """``value`` as it reads back from JSON (tuples become lists, NaN becomes None)."""
    return json.loads(json.dumps(_jsonable_tree(value), default=str))


def _jsonable_tree(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable_tree(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable_tree(v) for v in value]
    return _jsonable(value)


def _base_row(job: Job) -> dict[str, Any]:
    inst = job.instance
    return {
        "instance": inst.name,
        "kind": inst.kind,
        "group": inst.group,
        "n_tasks": inst.n_tasks,
        "n_robots": inst.n_robots,
        "method": job.method,
        "time_limit": job.time_limit,
        "seed": job.seed,
        "fingerprint": inst.fingerprint,
        "settings": job.settings,
    }


def run_job(job: Job) -> dict[str, Any]:
    """Solve one pair and flatten the result into a row (never raises)."""
    from robosched.io import problem_from_dict
    from robosched.solve import solve

    row = _base_row(job)
    t0 = time.perf_counter()
    use_alarm = hasattr(signal, "setitimer") and job.hard_limit > 0
    previous = None
    try:
        if use_alarm:
            try:
                previous = signal.signal(signal.SIGALRM, _on_alarm)
                signal.setitimer(signal.ITIMER_REAL, job.hard_limit)
            except ValueError:  # not the main thread: run without the cap
                use_alarm = False
        problem = problem_from_dict(job.instance.data)
        result = solve(
            problem,
            job.method,
            time_limit=job.time_limit,
            seed=job.seed,
            threads=job.threads,
            log=False,
            **job.options,
        )
    except _HardTimeout:
        row.update(
            status=ERROR,
            runtime_s=time.perf_counter() - t0,
            message=f"worker exceeded the hard limit of {job.hard_limit:g} s (time limit {job.time_limit:g} s)",
        )
        return _finish(row)
    except Exception as exc:  # a failing method must not sink the report
        ours = [f for f in traceback.extract_tb(exc.__traceback__) if "robosched" in f.filename]
        where = f" (at {ours[-1].filename.rsplit('/', 1)[-1]}:{ours[-1].lineno})" if ours else ""
        row.update(
            status=ERROR,
            runtime_s=time.perf_counter() - t0,
            message=f"{type(exc).__name__}: {exc}{where}",
        )
        return _finish(row)
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            if previous is not None:
                signal.signal(signal.SIGALRM, previous)
    m = dict(result.metrics)
    row.update(
        status=str(result.status),
        objective=result.objective,
        bound=result.bound,
        gap=result.gap,
        runtime_s=result.runtime_s,
        makespan=m.get("makespan"),
        resource_cost=m.get("resource_cost"),
        resource_cost_normalized=m.get("resource_cost_normalized"),
        idle_rate=m.get("idle_rate"),
        weighted=m.get("weighted"),
        solver_status=result.solver_status,
        source=result.source,
        message=result.message,
        trace=[{"time": p.time, "objective": p.objective, "bound": p.bound, "stage": p.stage} for p in result.trace],
        schedule=None if result.schedule is None else result.schedule.to_dict(),
    )
    return _finish(row)


def _finish(row: dict[str, Any]) -> dict[str, Any]:
    row.setdefault("trace", [])
    row.setdefault("schedule", None)
    row["finished_at"] = datetime.now(UTC).isoformat(timespec="microseconds")
    for k in ROW_FIELDS:
        row.setdefault(k, None)
    return row


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and value != value:  # NaN is not JSON
        return None
    return value


def row_digest(row: dict[str, Any]) -> str:
    """A digest of a row's content (its ``digest`` field aside): a row edited by hand no
    longer matches it, and is recomputed rather than reported."""
    body = {k: v for k, v in row.items() if k != "digest"}
    return hashlib.sha256(json.dumps(body, sort_keys=True, default=str).encode("utf-8")).hexdigest()[:32]


def check_rows_file(path: Path) -> None:
    """Refuse a ``rows.jsonl`` that is a symbolic link: rows are appended, and an append
    through a link would write into whatever file it points at."""
    from robosched.errors import InputError

    if path.is_symlink():
        raise InputError(
            "", "is a symbolic link; robosched does not append through links (remove it, or use another --out)",
            file=str(path),
        )


def append_row(path: Path, row: dict[str, Any]) -> None:
    """Append one row (with its digest) as a JSON line, flushed to disk before returning.
    Never through a symbolic link (``O_NOFOLLOW``)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    clean = _plain(row)
    clean["digest"] = row_digest(clean)
    line = json.dumps(clean)
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
    try:
        fd = os.open(path, flags, 0o666)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            check_rows_file(path)
        raise
    with os.fdopen(fd, "r+b") as f:
        end = f.seek(0, os.SEEK_END)
        # a run killed mid-line left a fragment: end it, so this row starts a line of its own
        if end > 0:
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                f.write(b"\n")
        f.write((line + "\n").encode("utf-8"))
        f.flush()
        os.fsync(f.fileno())


def _warn(message: str) -> None:
    sys.stderr.write(f"robosched: warning: {message}\n")


def read_rows(path: Path, warn: Callable[[str], None] | None = None) -> list[dict[str, Any]]:
    """All rows of a rows file, later rows replacing earlier ones with the same key.

    A truncated last line (a run killed while writing) is ignored; any other line that is
    not UTF-8 or not a JSON row is skipped, and ``warn`` (where given) is told which.
    """
    if not path.exists():
        return []
    latest: dict[tuple[str, str], dict[str, Any]] = {}
    with open(path, "rb") as f:
        lines = f.read().split(b"\n")
    last = max((i for i, raw in enumerate(lines) if raw.strip()), default=-1)
    for number, raw in enumerate(lines, 1):
        if not raw.strip():
            continue
        try:
            row = json.loads(raw.decode("utf-8"))
        except UnicodeDecodeError:
            if warn is not None:
                warn(f"{path}: line {number}: not UTF-8 text; the line is skipped")
            continue
        except json.JSONDecodeError:
            if warn is not None and number - 1 != last:  # a cut last line is a killed run, not news
                warn(f"{path}: line {number}: not a JSON row; the line is skipped")
            continue
        if isinstance(row, dict) and "instance" in row and "method" in row:
            latest[(str(row["instance"]), str(row["method"]))] = row
    return list(latest.values())


def count_rows(path: Path) -> int:
    """How many rows ``path`` holds (0 where it does not exist)."""
    try:
        return len(read_rows(path))
    except OSError:
        return 0


def answers(row: dict[str, Any] | None, job: Job) -> bool:
    """Whether ``row`` was computed for ``job``: the same instance content and settings."""
    return (
        row is not None
        and row.get("fingerprint") == job.instance.fingerprint
        and row.get("time_limit") == job.time_limit
        and row.get("seed") == job.seed
        and row.get("settings") == job.settings
    )


def untrusted(row: dict[str, Any], job: Job) -> str | None:
    """Why a stored row cannot be reported as it stands (None: it can): its digest does
    not match its content, or its claims do not hold for its schedule and instance."""
    if row.get("digest") != row_digest(row):
        return "its content does not match its digest (edited, or written by another version)"
    if row.get("status") == ERROR:
        return None
    try:
        return _false_claim(row, job)
    except Exception as exc:  # a schedule that does not even parse
        return f"its schedule cannot be read ({type(exc).__name__}: {exc})"


def _false_claim(row: dict[str, Any], job: Job) -> str | None:
    """The first claim of ``row`` (status, objective, bound) that its schedule refutes."""
    from robosched.io import problem_from_dict
    from robosched.problems import Schedule
    from robosched.validate import objective_value, validate

    status, objective, bound = row.get("status"), row.get("objective"), row.get("bound")
    schedule = row.get("schedule")
    if status in ("optimal", "feasible") and schedule is None:
        return f"it says {status} without a schedule"
    if schedule is None:
        return None if objective is None else "it gives an objective without a schedule"
    problem = problem_from_dict(job.instance.data)
    bad = validate(problem, Schedule.from_dict(schedule))
    if bad:
        return f"its schedule is not valid ({bad[0]})"
    value = objective_value(problem, Schedule.from_dict(schedule))
    slack = 1e-6 * max(1.0, abs(value))
    if objective is None or abs(float(objective) - value) > slack:
        return f"its objective {objective} is not its schedule's ({value:g})"
    if bound is not None and float(bound) - value > slack:
        return f"its bound {bound} lies above its schedule's objective {value:g}"
    if status == "optimal" and (bound is None or value - float(bound) > slack):
        return "it says optimal, but its bound does not meet its objective"
    return None


def is_done(row: dict[str, Any] | None, job: Job, warn: Callable[[str], None] | None = None) -> bool:
    """Whether ``row`` already answers ``job`` (same content and settings, no error, and
    its claims hold); ``warn`` hears about a row that is recomputed because they do not."""
    if row is None or not answers(row, job) or row.get("status") == ERROR:
        return False
    why = untrusted(row, job)
    if why is not None and warn is not None:
        warn(f"row {job.instance.name} / {job.method} is recomputed: {why}")
    return why is None


def run_jobs(
    jobs: Iterable[Job],
    rows_path: Path,
    workers: int = 2,
    on_row: Callable[[dict[str, Any], int, int], None] | None = None,
    cluster: str | ClusterSpec | None = None,
) -> RunSummary:
    """Run the pairs not yet in ``rows_path``; append each row there as it finishes.

    ``workers`` processes run at once (spawned, so no state is shared with the parent;
    ``workers=0`` runs the pairs one by one in this process instead); ``cluster``
    (``tcp://host:port`` of a Dask scheduler, or ``local:N`` to start N worker processes
    here) runs them on Dask instead, ``workers`` then unused (see :mod:`robosched.executors`);
    ``on_row(row, done, total)`` is called after each row is stored (for a progress bar).
    Either way only this process writes ``rows_path``.
    """
    cluster = parse_cluster(cluster)
    jobs = list(jobs)
    check_rows_file(rows_path)
    existing = {(r["instance"], r["method"]): r for r in read_rows(rows_path, warn=_warn)}
    summary = RunSummary()
    todo = []
    for job in jobs:
        if is_done(existing.get(job.key), job, warn=_warn):
            summary.skipped.append(job.key)
        else:
            todo.append(job)
    total = len(todo)
    if on_row is not None:
        on_row({}, 0, total)
    if not todo:
        return summary

    def record(row: dict[str, Any], done: int) -> None:
        append_row(rows_path, row)
        key = (row["instance"], row["method"])
        summary.computed.append(key)
        if row.get("status") == ERROR:
            summary.errors.append(key)
        if on_row is not None:
            on_row(row, done, total)

    if workers <= 0 and cluster is None:  # in this process: no isolation, no start-up cost (tests, debugging)
        for i, job in enumerate(todo, 1):
            record(run_job(job), i)
        return summary

    def failed_row(job: Job, exc: BaseException) -> dict[str, Any]:
        if isinstance(exc, HardLimitExceeded):  # the driver's clock (a cluster's worker threads)
            message = f"worker {exc} (time limit {job.time_limit:g} s)"
        else:  # the worker process itself died (pool), or the cluster gave up on the job
            message = f"worker process failed: {type(exc).__name__}: {exc}"
        return _finish({**_base_row(job), "status": ERROR, "message": message})

    results = run_unordered(run_job, todo, workers=workers, cluster=cluster, hard_limit=lambda job: job.hard_limit)
    with contextlib.closing(results):  # Ctrl-C while a row is written stops the workers too
        for done_count, (job, row, exc) in enumerate(results, 1):
            record(row if exc is None else failed_row(job, exc), done_count)
    return summary
