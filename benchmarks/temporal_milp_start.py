"""The temporal MILP with and without the GNN's schedule as MIP start (``milp`` vs ``gnn+milp``).

Why: HiGHS proves a good bound on the temporal MILP but finds poor incumbents or none
from 40 tasks on; ``gnn+milp`` hands it the GNN's complete schedule at once, and then
(by default) improves it by a neighbourhood search on the same MILP. Measured:
per instance and time limit (10 s, 60 s), whether an incumbent exists, the gap
``(objective - bound) / objective``, the objective and the bound; one thread; held-out
instances (seed 424242, never trained on).

    nice .venv/bin/python benchmarks/temporal_milp_start.py --preset medium-r5 --count 5 &
    nice .venv/bin/python benchmarks/temporal_milp_start.py --preset large-r5 --count 5

Writes ``benchmarks/results/temporal_milp_start_PRESET[_TAG].csv`` and prints the means.
``--methods`` picks what runs; ``gnn+milp:nolns`` is ``gnn+milp -O lns=false`` (the GNN
start and one MILP solve, without the neighbourhood search).
"""

from __future__ import annotations

import argparse
import csv
import statistics
from pathlib import Path

from robosched.generators import generate
from robosched.solve import solve

RESULTS = Path(__file__).resolve().parent / "results"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="medium-r5")
    ap.add_argument("--count", type=int, default=5)
    ap.add_argument("--seed", type=int, default=424242)
    ap.add_argument("--limits", default="10,60")
    ap.add_argument("--methods", default="milp,gnn+milp", help="comma-separated; gnn+milp:nolns = -O lns=false")
    ap.add_argument("--tag", default="", help="suffix of the CSV's name")
    args = ap.parse_args()
    limits = [float(x) for x in args.limits.split(",")]
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = set(methods) - {"milp", "gnn+milp", "gnn+milp:nolns"}
    if unknown:
        ap.error(f"unknown method(s): {', '.join(sorted(unknown))}")
    rows = []
    for p in generate("temporal", args.preset, args.count, seed=args.seed):
        for limit in limits:
            for m in methods:
                name, _, variant = m.partition(":")
                r = solve(p, name, time_limit=limit, threads=1, **({"lns": False} if variant == "nolns" else {}))
                rows.append({
                    "instance": p.name, "limit_s": limit, "method": m, "status": str(r.status),
                    "objective": r.objective, "bound": r.bound, "gap": None if r.gap is None else round(r.gap, 4),
                    "gnn_objective": r.metrics.get("gnn_objective"), "runtime_s": round(r.runtime_s, 2),
                    "lns_rounds": r.metrics.get("lns_rounds"),
                })
                print(f"{p.name} {limit:>4} s {m:9s} {r.status!s:10s} obj {r.objective} bound {r.bound} gap {rows[-1]['gap']}",
                      flush=True)
    RESULTS.mkdir(exist_ok=True)
    suffix = f"_{args.tag}" if args.tag else ""
    with open(RESULTS / f"temporal_milp_start_{args.preset}{suffix}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    for limit in limits:
        for m in methods:
            rs = [r for r in rows if r["limit_s"] == limit and r["method"] == m and r["status"] != "infeasible"]
            inc = [r for r in rs if r["objective"] is not None]
            gaps = [r["gap"] if r["gap"] is not None else 1.0 for r in rs]  # no incumbent: gap 100%
            proven = sum(r["status"] == "optimal" for r in rs)
            print(f"{args.preset} {limit:>4} s {m:9s}: incumbent {len(inc)}/{len(rs)} (proven infeasible left out), "
                  f"optimal {proven}, mean gap {statistics.mean(gaps) if gaps else float('nan'):.3f} (no incumbent counted as 1)")


if __name__ == "__main__":
    main()
