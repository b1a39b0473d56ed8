"""Exact temporal models (CP-SAT vs MILP) on ScheduleNet-style instances, and 00374.

For each group (small/medium/large x 2/5 robots, from ``robosched.generators``) and each
method: proportion solved (a validated schedule), proven-infeasible counted apart, proven-
optimal rate, median and max time, and mean relative gap at each checkpoint (default 10 s
and 60 s) read from the run's anytime trace (incumbent and bound at that moment; a run
without incumbent then counts as gap 1). Times include model building.

    .venv/bin/python benchmarks/temporal_exact.py            # quick: ~10 min on 2 busy cores
    .venv/bin/python benchmarks/temporal_exact.py --full     # 20 per group, 60 s limit
    .venv/bin/python benchmarks/temporal_exact.py --methods cpsat,milp,milp+tercio   # MILP seeded

Writes ``benchmarks/results/temporal_exact_runs.csv`` (one row per run) and
``temporal_exact_summary.csv`` (prefix set by ``--tag``); prints the summary table.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import sys
import time
from pathlib import Path

from robosched.generators import generate
from robosched.result import Result, Status
from robosched.solve import solve

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
SHARED = ROOT / ".." / "shared" / "benchmarks" / "schedulenet-r5t17-00374" / "00374"
GROUPS = ["small-r2", "small-r5", "medium-r2", "medium-r5", "large-r2", "large-r5"]


def gap_at(result: Result, t: float) -> float:
    """Relative gap of the incumbent/bound known at time ``t`` (1.0 without incumbent)."""
    if result.status is Status.INFEASIBLE:
        return 0.0
    if result.runtime_s <= t and result.status is Status.OPTIMAL:
        return 0.0
    obj = bound = None
    for p in result.trace:
        if p.time <= t:
            obj = p.objective if p.objective is not None else obj
            bound = p.bound if p.bound is not None else bound
    if result.runtime_s <= t:  # the run ended before t: its final values hold
        obj, bound = result.objective, result.bound
    if obj is None:
        return 1.0
    if bound is None:
        return 1.0
    return max(0.0, (obj - bound) / obj) if obj else 0.0


def run_one(p, method: str, time_limit: float, threads: int) -> Result:
    """``milp+H`` is the MILP seeded by heuristic ``H`` (its ``start_heuristic`` option)."""
    if method.startswith("milp+"):
        r = solve(p, "milp", time_limit=time_limit, threads=threads, start_heuristic=method[5:])
        return r
    return solve(p, method, time_limit=time_limit, threads=threads)


def run(
    methods: list[str],
    groups: list[str],
    count: int,
    time_limit: float,
    checkpoints: list[float],
    threads: int,
    tag: str = "temporal_exact",
) -> None:
    RESULTS.mkdir(parents=True, exist_ok=True)
    runs_path = RESULTS / f"{tag}_runs.csv"
    fields = ["group", "instance", "tasks", "robots", "method", "status", "solver_status", "objective", "bound", "gap", "runtime_s"]
    fields += [f"gap_at_{c:g}s" for c in checkpoints]
    rows: list[dict] = []
    with runs_path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for group in groups:
            for p in generate("temporal", group, count=count, seed=2024):
                for method in methods:
                    r = run_one(p, method, time_limit, threads)
                    row = {
                        "group": group,
                        "instance": p.name,
                        "tasks": len(p.tasks),
                        "robots": len(p.robots),
                        "method": method,
                        "status": str(r.status),
                        "solver_status": r.solver_status,
                        "objective": r.objective,
                        "bound": r.bound,
                        "gap": r.gap,
                        "runtime_s": round(r.runtime_s, 3),
                    }
                    for c in checkpoints:
                        row[f"gap_at_{c:g}s"] = round(gap_at(r, c), 4)
                    w.writerow(row)
                    fh.flush()
                    rows.append(row)
                    print(f"{group:10s} {p.name:16s} {method:6s} {row['status']:10s} obj={r.objective} "
                          f"bound={r.bound} t={r.runtime_s:.2f}s", file=sys.stderr, flush=True)
    summary = summarise(rows, methods, groups, checkpoints)
    with (RESULTS / f"{tag}_summary.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(summary[0]))
        w.writeheader()
        w.writerows(summary)
    print_table(summary)


def summarise(rows: list[dict], methods: list[str], groups: list[str], checkpoints: list[float]) -> list[dict]:
    out = []
    for group in groups:
        for method in methods:
            mine = [r for r in rows if r["group"] == group and r["method"] == method]
            if not mine:
                continue
            n = len(mine)
            times = [r["runtime_s"] for r in mine]
            feasible = [r for r in mine if r["status"] in ("optimal", "feasible")]
            row = {
                "group": group,
                "method": method,
                "n": n,
                "solved": round(len(feasible) / n, 3),
                "infeasible": round(sum(r["status"] == "infeasible" for r in mine) / n, 3),
                "unknown": round(sum(r["status"] == "unknown" for r in mine) / n, 3),
                "optimal": round(sum(r["status"] == "optimal" for r in mine) / n, 3),
                "median_s": round(statistics.median(times), 3),
                "max_s": round(max(times), 3),
            }
            for c in checkpoints:
                key = f"gap_at_{c:g}s"
                row[f"mean_{key}"] = round(statistics.mean(r[key] for r in mine), 4)
            out.append(row)
    return out


def print_table(summary: list[dict]) -> None:
    keys = list(summary[0])
    widths = {k: max(len(k), *(len(str(r[k])) for r in summary)) for k in keys}
    print("  ".join(k.ljust(widths[k]) for k in keys))
    for r in summary:
        print("  ".join(str(r[k]).ljust(widths[k]) for k in keys))


def time_00374(methods: list[str], threads: int, repeats: int = 3) -> None:
    prefix = SHARED.resolve()
    if not Path(f"{prefix}_dur.txt").exists():
        print(f"00374 not found under {prefix.parent}; skipped")
        return
    from robosched.importers.schedulenet import read_schedulenet

    p = read_schedulenet(prefix)
    for method in methods:
        best = None
        for _ in range(repeats):
            t = time.perf_counter()
            r = solve(p, method, time_limit=120, threads=threads)
            elapsed = time.perf_counter() - t
            best = elapsed if best is None else min(best, elapsed)
        print(f"00374 {method}: status={r.status} makespan={r.objective} bound={r.bound} "
              f"min wall time of {repeats} = {best:.3f}s (threads={threads}; Gurobi 900 s/14 threads: 35, bound 23)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--full", action="store_true", help="20 instances per group, 60 s limit, gaps at 10 and 60 s")
    ap.add_argument("--count", type=int, help="instances per group (quick: 3, full: 20)")
    ap.add_argument("--time-limit", type=float, help="seconds per run (quick: 10, full: 60)")
    ap.add_argument("--checkpoints", type=str, help="comma-separated gap checkpoints in s (default 10,<time limit>)")
    ap.add_argument("--groups", type=str, default=",".join(GROUPS))
    ap.add_argument("--methods", type=str, default="cpsat,milp")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--skip-00374", action="store_true")
    ap.add_argument("--tag", default="temporal_exact", help="output file prefix under benchmarks/results/")
    a = ap.parse_args()
    count = a.count or (20 if a.full else 3)
    limit = a.time_limit or (60.0 if a.full else 10.0)
    checkpoints = [float(c) for c in a.checkpoints.split(",")] if a.checkpoints else sorted({10.0, limit})
    methods = a.methods.split(",")
    if not a.skip_00374:
        time_00374(methods, a.threads)
    run(methods, a.groups.split(","), count, limit, checkpoints, a.threads, a.tag)


if __name__ == "__main__":
    main()
