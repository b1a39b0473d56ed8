"""Re-run the Bilge-Ulusoy instances a previous run left open (not proven optimal).

Why: after a model change, the interesting question is how many of the open instances
close; re-running the 40 x 2 proven ones costs an hour and tells little. Reads the open
rows of ``benchmarks/results/transport_exact_bilge_ulusoy.csv`` (``--baseline``), solves each
again with ``cpsat`` (``--time-limit`` s, ``--threads``) and writes
``transport_bilge_ulusoy_open.csv`` with the old and the new makespan, bound and status.

    .venv/bin/python benchmarks/bilge_ulusoy_open.py --time-limit 60 --threads 1 [--variant return]
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

from robosched.importers.bilge_ulusoy import read_bilge_ulusoy
from robosched.solve import solve

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
BU_FILE = ROOT / ".." / "shared" / "benchmarks" / "bilge-ulusoy" / "jobsets_and_layouts.txt"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=str(RESULTS / "transport_exact_bilge_ulusoy.csv"))
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--variant", choices=("both", "no-return", "return"), default="both")
    args = ap.parse_args()
    with open(args.baseline, newline="") as f:
        base = [r for r in csv.DictReader(f) if r["status"] != "optimal"]
    if args.variant != "both":
        base = [r for r in base if (r["return_trip"] == "True") == (args.variant == "return")]
    out = RESULTS / ("transport_bilge_ulusoy_open.csv" if args.variant == "both" else f"transport_bilge_ulusoy_open_{args.variant}.csv")
    rows = []
    for r in base:
        ret = r["return_trip"] == "True"
        p = read_bilge_ulusoy(BU_FILE, r["instance"].removesuffix("-return"), return_to_end=ret)
        t0 = time.perf_counter()
        res = solve(p, "cpsat", time_limit=args.time_limit, threads=args.threads, seed=0)
        rows.append({
            "return_trip": ret, "instance": r["instance"], "old_status": r["status"], "old_makespan": r["makespan"],
            "old_bound": r["bound"], "status": res.status.value, "makespan": res.objective, "bound": res.bound,
            "gap": res.gap, "time_s": round(time.perf_counter() - t0, 2),
        })
        print(rows[-1], flush=True)
        with out.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    closed = [x for x in rows if x["status"] == "optimal"]
    for ret in (False, True):
        sub = [x for x in rows if x["return_trip"] == ret]
        print(f"return trip {ret}: {sum(x['status'] == 'optimal' for x in sub)} of {len(sub)} open instances closed")
    print(f"wrote {out} ({len(closed)} closed)")


if __name__ == "__main__":
    main()
