"""Exact coalition models (CP-SAT vs MILP) on the DBGM presets (paper Table I sizes).

For each preset (``6r-18t``, ``6r-100t``, ``10r-100t`` from ``robosched.generators``) and
each method: proportion solved (a validated schedule), proven-infeasible counted apart,
proven-optimal rate, median and max time (model building included), mean gap, and the
paper's metrics of the schedules found: MS (makespan), IR (idle robot-time, and the idle
rate), RC (excess payload). All runs in this one process with threads=1, so the
CP-SAT/MILP ratios compare like with like.

    .venv/bin/python benchmarks/coalition_exact.py           # quick: 20 x 6r-18t, 2 x each 100-task at 60 s, ~12 min
    .venv/bin/python benchmarks/coalition_exact.py --full    # 200 x 6r-18t, 20 x each 100-task, 60 s

Writes ``benchmarks/results/coalition_exact_runs.csv`` (one row per run) and
``coalition_exact_summary.csv``; prints the summary table.

``--fleet``: the exact path at fleet scale instead, ``cpsat-lns`` (from GRP) against the
hand-off ``dbgm+lns`` on the ``50r-500t``, ``100r-1000t`` and ``200r-2000t`` presets,
through ``coalition_fleet.py`` (one process and one thread per run, its peak memory, the
instance's bound, the tables and the targets' verdicts), into
``benchmarks/results/coalition_exact_fleet/``; ``--fleet --table`` prints the tables again.

    nice -n 10 .venv/bin/python benchmarks/coalition_exact.py --fleet --large-count 2 --large-limit 60
    .venv/bin/python benchmarks/coalition_exact.py --fleet --table
"""

from __future__ import annotations

import argparse
import csv
import statistics
import subprocess
import sys
import time
from pathlib import Path

from robosched.generators import generate
from robosched.solve import solve

RESULTS = Path(__file__).resolve().parent / "results"
METHODS = ("cpsat", "milp")
FLEET_RESULTS = RESULTS / "coalition_exact_fleet"
FLEET_PRESETS = ("50r-500t", "100r-1000t", "200r-2000t")
FLEET_METHODS = ("cpsat-lns", "dbgm+lns")


def fleet(count: int, limit: float, table_only: bool) -> None:
    """The fleet study of :mod:`coalition_fleet` for the exact path and its hand-off (module docstring)."""
    script = [sys.executable, str(Path(__file__).resolve().parent / "coalition_fleet.py"), "--results", str(FLEET_RESULTS)]
    if not table_only:
        subprocess.run([*script, "--presets", ",".join(FLEET_PRESETS), "--methods", ",".join(FLEET_METHODS),
                        "--count", str(count), "--limit", str(limit)], check=True)
    subprocess.run([*script, "--table"], check=True)


def run(groups: list[tuple[str, int, float]], seed: int, methods: tuple[str, ...]) -> list[dict]:
    rows: list[dict] = []
    for preset, count, limit in groups:
        for p in generate("coalition", preset, count, seed=seed):
            for method in methods:
                t0 = time.perf_counter()
                res = solve(p, method, time_limit=limit, threads=1, seed=0)
                wall = time.perf_counter() - t0
                m = res.metrics
                rows.append(
                    {
                        "preset": preset,
                        "instance": p.name,
                        "method": method,
                        "time_limit": limit,
                        "status": str(res.status),
                        "objective": res.objective,
                        "bound": res.bound,
                        "gap": res.gap,
                        "runtime_s": round(wall, 3),
                        "makespan": m.get("makespan"),
                        "idle_time": m.get("idle_time"),
                        "idle_rate": m.get("idle_rate"),
                        "resource_cost": m.get("resource_cost"),
                        "solver_status": res.solver_status,
                    }
                )
                r = rows[-1]
                print(
                    f"{preset:9s} {p.name:14s} {method:6s} {r['status']:10s} obj={r['objective']} "
                    f"bound={r['bound']} t={wall:.2f}s",
                    file=sys.stderr,
                    flush=True,
                )
    return rows


def summarise(rows: list[dict]) -> list[dict]:
    out = []
    keys = sorted({(r["preset"], r["method"]) for r in rows}, key=lambda k: (k[0], k[1]))
    for preset, method in keys:
        rs = [r for r in rows if r["preset"] == preset and r["method"] == method]
        solved = [r for r in rs if r["status"] in ("optimal", "feasible")]
        infeasible = [r for r in rs if r["status"] == "infeasible"]
        optimal = [r for r in rs if r["status"] == "optimal"]
        gaps = [r["gap"] for r in solved if r["gap"] is not None]

        def mean(field: str, sel: list[dict] = solved) -> float | None:
            vals = [r[field] for r in sel if r[field] is not None]
            return round(statistics.fmean(vals), 3) if vals else None

        times = [r["runtime_s"] for r in rs]
        out.append(
            {
                "preset": preset,
                "method": method,
                "n": len(rs),
                "solved": round(len(solved) / len(rs), 3),
                "infeasible": len(infeasible),
                "optimal_rate": round(len(optimal) / len(rs), 3),
                "median_s": round(statistics.median(times), 2),
                "max_s": round(max(times), 2),
                "mean_gap": round(statistics.fmean(gaps), 4) if gaps else None,
                "mean_objective": mean("objective"),
                "MS": mean("makespan"),
                "IR_idle_time": mean("idle_time"),
                "idle_rate": mean("idle_rate"),
                "RC": mean("resource_cost"),
            }
        )
    return out


def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def table(summary: list[dict]) -> str:
    cols = list(summary[0])
    widths = {c: max(len(c), *(len(str(s[c])) for s in summary)) for c in cols}
    lines = ["  ".join(c.ljust(widths[c]) for c in cols)]
    lines += ["  ".join(str(s[c]).ljust(widths[c]) for c in cols) for s in summary]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--full", action="store_true", help="paper-size counts: 200 x 6r-18t, 20 x each 100-task preset")
    ap.add_argument("--small-count", type=int, default=None, help="6r-18t instances (quick 20, full 200)")
    ap.add_argument("--large-count", type=int, default=None, help="instances of each 100-task preset (quick 2, full 20)")
    ap.add_argument("--small-limit", type=float, default=20.0, help="time limit per 6r-18t run, s")
    ap.add_argument("--large-limit", type=float, default=None, help="time limit per 100-task run, s (default 60)")
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tag", default="coalition_exact")
    ap.add_argument("--fleet", action="store_true", help="cpsat-lns against dbgm+lns on the fleet presets instead")
    ap.add_argument("--table", action="store_true", help="with --fleet: only print the tables from the CSVs")
    args = ap.parse_args()
    if args.fleet:
        fleet(args.large_count if args.large_count is not None else 2, args.large_limit or 60.0, args.table)
        return
    small = args.small_count if args.small_count is not None else (200 if args.full else 20)
    large = args.large_count if args.large_count is not None else (20 if args.full else 2)
    large_limit = args.large_limit if args.large_limit is not None else 60.0
    groups = [("6r-18t", small, args.small_limit)]
    if large > 0:
        groups += [("6r-100t", large, large_limit), ("10r-100t", large, large_limit)]
    rows = run(groups, args.seed, tuple(m for m in args.methods.split(",") if m))
    summary = summarise(rows)
    write_csv(RESULTS / f"{args.tag}_runs.csv", rows)
    write_csv(RESULTS / f"{args.tag}_summary.csv", summary)
    print(table(summary))


if __name__ == "__main__":
    main()
