"""Report throughput on the process pool and on a local Dask cluster, same jobs, one run.

Two measurements, both through robosched's executor seam (``robosched.executors``):

1. **Throughput** (rows per minute): the same report jobs (every fast method on small
   temporal, coalition and transport instances) run by ``run_jobs`` into a fresh rows
   file, on the process pool (``--jobs`` workers), on a LocalCluster with 1 worker and
   with 2 workers (one thread each, a real TCP scheduler). Timed end to end (start-up of
   the pool or cluster included, as a user waits for it) and steady (first row to last
   row). The rows of every configuration are compared (status, objective, bound).
2. **Overhead per job**: ``--tiny`` near-empty jobs (the ``grp`` heuristic on a tiny
   coalition instance, ~1 ms of work) on one warm worker, pool vs Dask, minus the same
   jobs' time in this process: what the engine adds to each job.

    .venv/bin/python benchmarks/distributed_throughput.py --count 4 --time-limit 5 --tiny 200

prints Markdown tables and saves them as ``benchmarks/results/distributed_throughput.md``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from robosched.executors import ClusterSpec, DaskEngine, PoolEngine, run_unordered
from robosched.report.instances import collect
from robosched.report.pipeline import plan
from robosched.report.runner import read_rows, run_job, run_jobs

RESULTS = Path(__file__).resolve().parent / "results"
METHODS = ["cpsat", "edf", "grp", "rand", "priority", "fifo"]


def throughput(jobs: list, label: str, workers: int, cluster: str | None, folder: Path) -> dict:
    rows_path = folder / f"{label.replace(' ', '_').replace(':', '')}.jsonl"
    stamps: list[float] = []
    t0 = time.perf_counter()
    run_jobs(jobs, rows_path, workers=workers, cluster=cluster, on_row=lambda r, d, t: r and stamps.append(time.perf_counter()))
    wall = time.perf_counter() - t0
    steady = stamps[-1] - stamps[0] if len(stamps) > 1 else float("nan")
    rows = read_rows(rows_path)
    return {
        "label": label,
        "rows": len(rows),
        "wall": wall,
        "first": stamps[0] - t0,
        "per_min": 60.0 * len(rows) / wall,
        "steady_per_min": 60.0 * (len(rows) - 1) / steady if steady == steady and steady > 0 else float("nan"),
        "table": {(r["instance"], r["method"]): (r["status"], r["objective"], r["bound"]) for r in rows},
        "errors": sum(r["status"] == "error" for r in rows),
    }


def per_job(engine, jobs: list) -> float:
    """Seconds per job on a warm engine (one warm-up job first), all in flight at once."""
    for _ in run_unordered(run_job, jobs[:1], engine=engine):
        pass
    t0 = time.perf_counter()
    n = sum(1 for _ in run_unordered(run_job, jobs, engine=engine))
    return (time.perf_counter() - t0) / n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=4, help="instances per kind")
    ap.add_argument("--time-limit", type=float, default=5.0)
    ap.add_argument("--jobs", type=int, default=2, help="pool processes")
    ap.add_argument("--tiny", type=int, default=200, help="near-empty jobs for the overhead measurement")
    args = ap.parse_args()
    specs = [f"temporal:small-r2:{args.count}", f"coalition:tiny:{args.count}", f"transport:tiny:{args.count}"]
    jobs, _ = plan(collect(specs, 0), METHODS, args.time_limit, 0, 1)
    lines = [
        f"{len(jobs)} jobs ({', '.join(specs)}; methods {', '.join(METHODS)} where registered; "
        f"time limit {args.time_limit:g} s, 1 solver thread), {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f} at start",
        "",
        "| engine | rows | wall s | first row s | rows/min (end to end) | rows/min (first to last row) | errors |",
        "|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, workers, cluster in (
            (f"pool, {args.jobs} processes", args.jobs, None),
            ("dask local:1", 0, "local:1"),
            ("dask local:2", 0, "local:2"),
        ):
            r = throughput(jobs, label, workers, cluster, Path(tmp))
            runs.append(r)
            line = (
                f"| {label} | {r['rows']} | {r['wall']:.1f} | {r['first']:.1f} | {r['per_min']:.0f} | "
                f"{r['steady_per_min']:.0f} | {r['errors']} |"
            )
            lines.append(line)
            print(line, flush=True)
    same = all(r["table"] == runs[0]["table"] for r in runs)
    differing = sorted({k for r in runs for k in r["table"] if r["table"].get(k) != runs[0]["table"].get(k)})
    lines += ["", f"rows equal across engines (status, objective, bound): {same}"]
    if differing:
        lines.append(f"differing pairs: {differing}")
    print("\n".join(lines[-2:]), flush=True)

    tiny_jobs, _ = plan(collect(["coalition:tiny:1"], 0), ["grp"], 1.0, 0, 1)
    tiny = [tiny_jobs[0]] * args.tiny
    run_job(tiny[0])  # imports
    t0 = time.perf_counter()
    for job in tiny:
        run_job(job)
    inline = (time.perf_counter() - t0) / len(tiny)
    pool = PoolEngine(1)
    try:
        pool_s = per_job(pool, tiny)
    finally:
        pool.close()
    dask = DaskEngine(ClusterSpec(local_workers=1))
    try:
        dask_s = per_job(dask, tiny)
    finally:
        dask.close()
    table = [
        "",
        f"per-job cost, {args.tiny} x grp on coalition-tiny-000, one warm worker:",
        "",
        "| where | ms per job | overhead vs in-process, ms |",
        "|---|---|---|",
        f"| in this process (run_job) | {1e3 * inline:.2f} | 0 |",
        f"| pool, 1 process | {1e3 * pool_s:.2f} | {1e3 * (pool_s - inline):.2f} |",
        f"| dask local:1 | {1e3 * dask_s:.2f} | {1e3 * (dask_s - inline):.2f} |",
    ]
    lines += table
    print("\n".join(table), flush=True)
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "distributed_throughput.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
