"""Issue 10: the transport DQN against FIFO, the priority rules and CP-SAT.

Two parts, every schedule through ``robosched.solve`` (so validator-clean or not counted):

* **fixed cell** (``instances/transport/ifac-fixed.json``): FIFO, each rule, ``dqn`` (the
  checkpoint for arbitrary cells), ``dqn:fixed`` (``-O checkpoint=fixed``, the paper's
  first regime: trained on this cell only), ``dqn+cpsat`` and ``cpsat`` (with its bound) at the CP-SAT time limit;
* **arbitrary cells**: ``--count`` unseen ``ifac-random`` instances (seed ``--seed``,
  never used in training: training used seeds 0 and 1000): share solved, mean makespan
  relative to CP-SAT's at the time limit (and to the best any method found), time per
  schedule, for FIFO, the rules, ``dqn`` and ``dqn+cpsat``.

    .venv/bin/python benchmarks/transport_dqn.py --quick     # CP-SAT 3 s per instance (~6 min)
    nice .venv/bin/python benchmarks/transport_dqn.py        # 30 s per instance (~55 min)

Writes ``benchmarks/results/transport_dqn[_quick]_{runs,summary}.csv``; one thread per solve.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import time
from pathlib import Path
from typing import Any

from robosched.generators import generate
from robosched.io import load_problem
from robosched.solve import solve

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
RULES = ("mwkr", "spt", "lwkr", "mor", "fdd_mwkr")
FAST = ["fifo", *(f"priority:{r}" for r in RULES), "dqn"]


def run(problem: Any, method: str, limit: float) -> dict[str, Any]:
    name, _, rule = method.partition(":")
    opts = ({"checkpoint": rule} if name.startswith("dqn") else {"rule": rule}) if rule else {}
    t0 = time.perf_counter()
    r = solve(problem, name, time_limit=limit, threads=1, **opts)
    wall = time.perf_counter() - t0
    return {
        "instance": problem.name, "method": method, "status": str(r.status), "objective": r.objective,
        "bound": r.bound, "runtime_s": round(r.runtime_s, 4), "wall_s": round(wall, 4),
        "solved": r.schedule is not None,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="CP-SAT 3 s instead of 30 s")
    ap.add_argument("--limit", type=float, default=None, help="CP-SAT time limit (s)")
    ap.add_argument("--count", type=int, default=50)
    ap.add_argument("--seed", type=int, default=777)
    args = ap.parse_args()
    limit = args.limit or (3.0 if args.quick else 30.0)
    tag = "_quick" if args.quick else ""
    rows: list[dict[str, Any]] = []
    fixed = load_problem(ROOT / "instances" / "transport" / "ifac-fixed.json")
    for m in [*FAST, "dqn:fixed", "dqn+cpsat", "cpsat"]:
        rows.append({"part": "fixed", **run(fixed, m, limit)})
        print(f"fixed {m:18s} {rows[-1]['objective']} (bound {rows[-1]['bound']}, {rows[-1]['runtime_s']:.3f} s)")
    cells = generate("transport", "ifac-random", args.count, seed=args.seed)
    for i, p in enumerate(cells):
        for m in [*FAST, "dqn+cpsat", "cpsat"]:
            rows.append({"part": "random", **run(p, m, limit)})
        if (i + 1) % 10 == 0:
            print(f"random: {i + 1}/{len(cells)}", flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / f"transport_dqn{tag}_runs.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    rnd = [r for r in rows if r["part"] == "random"]
    ref = {r["instance"]: r["objective"] for r in rnd if r["method"] == "cpsat"}
    best = {}
    for r in rnd:
        if r["objective"] is not None:
            best[r["instance"]] = min(best.get(r["instance"], r["objective"]), r["objective"])
    summary = []
    for m in [*FAST, "dqn+cpsat", "cpsat"]:
        mine = [r for r in rnd if r["method"] == m]
        ok = [r for r in mine if r["solved"]]
        fx = next(r for r in rows if r["part"] == "fixed" and r["method"] == m)
        summary.append({
            "method": m, "fixed_makespan": fx["objective"], "fixed_bound": fx["bound"],
            "fixed_time_s": fx["runtime_s"], "random_solved": len(ok) / len(mine),
            "random_mean_makespan": round(statistics.mean(r["objective"] for r in ok), 2) if ok else None,
            "random_vs_cpsat": round(statistics.mean(r["objective"] / ref[r["instance"]] for r in ok), 4) if ok else None,
            "random_vs_best": round(statistics.mean(r["objective"] / best[r["instance"]] for r in ok), 4) if ok else None,
            "median_time_s": round(statistics.median(r["runtime_s"] for r in mine), 4),
        })
    with open(RESULTS / f"transport_dqn{tag}_summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(summary[0]))
        w.writeheader()
        w.writerows(summary)
    print(f"CP-SAT limit {limit} s, {len(cells)} ifac-random instances (seed {args.seed})")
    for s in summary:
        print("  ".join(f"{k}={v}" for k, v in s.items()))


if __name__ == "__main__":
    main()
