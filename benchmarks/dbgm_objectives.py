"""DBGM on a held-out mixed-objective 6r-18t set: ratio to the proven optimum per objective.

The instances are :func:`robosched.learning.coalition.objectives.heldout_problem`: the
``6r-18t`` preset under ``--seed`` (default 2026; the shipped checkpoint trained on seed
0), each asking for ``makespan``, ``resource_cost`` or ``weighted`` (drawn uniformly, the
weight from ``HELDOUT_WEIGHTS``, half of them never seen in training). The optimum is
CP-SAT's (``--limit`` seconds, one thread); instances it does not prove optimal are
reported and left out of the ratios. Every method runs with its defaults (``dbgm``:
``samples=auto``), one thread, in this process.

    .venv/bin/python benchmarks/dbgm_objectives.py                 # 60 instances, a few minutes
    .venv/bin/python benchmarks/dbgm_objectives.py --count 30 --checkpoint other.pt --subteams needed

Writes ``benchmarks/results/dbgm_objectives_runs.csv`` and ``dbgm_objectives_summary.csv``
(``--tag`` adds a suffix); CP-SAT's optima are kept in
``dbgm_objectives_optima_seedSEED_limitLIMIT.json`` and reused by the next run.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
import statistics
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from dbgm_tables import RESULTS, one_core, say, write

from robosched.learning.coalition.objectives import OBJECTIVES, heldout_problem
from robosched.result import Status
from robosched.solve import solve

METHODS = ("dbgm", "dbgm-greedy", "grp", "priority")


def run(problem, method: str, limit: float, checkpoint: str | None, subteams: str | None = None
        ) -> tuple[float | None, float, dict]:
    """(objective or None, seconds, metrics) of one method on one instance (``subteams``:
    DBGM's option, its default if ``None``)."""
    options: dict = {}
    name = method
    if method.startswith("dbgm"):
        name = "dbgm"
        if checkpoint:
            options["checkpoint"] = checkpoint
        if subteams:
            options["subteams"] = subteams
        if method == "dbgm-greedy":
            options["samples"] = 0
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = solve(problem, name, time_limit=limit, threads=1, seed=0, **options)
    return res.objective, time.perf_counter() - t0, dict(res.metrics)


def summary(rows: list[dict], methods: list[str]) -> list[dict]:
    """Mean ratio to the optimum and share within 5%, overall and per objective."""
    out = []
    for m in methods:
        for obj in ("all", *OBJECTIVES):
            rs = [r[f"{m}_ratio"] for r in rows if r["optimal"] and (obj == "all" or r["objective"] == obj)]
            rs = [x for x in rs if x is not None]
            if not rs:
                continue
            secs = [r[f"{m}_s"] for r in rows if obj == "all" or r["objective"] == obj]
            out.append({
                "method": m, "objective": obj, "instances": len(rs), "mean_ratio": round(statistics.fmean(rs), 4),
                "max_ratio": round(max(rs), 4), "within_5pct": round(sum(x <= 1.05 + 1e-9 for x in rs) / len(rs), 3),
                "median_s": round(statistics.median(secs), 4),
            })
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=60)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--limit", type=float, default=10.0, help="CP-SAT seconds for the optimum")
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--tag", default="")
    ap.add_argument("--subteams", default=None, choices=("needed", "always"), help="DBGM's subteams option")
    args = ap.parse_args()
    one_core()
    methods = [m for m in args.methods.split(",") if m]
    # CP-SAT's optimum per instance, kept between runs (the same instances and limit give the same answer)
    cache = RESULTS / f"dbgm_objectives_optima_seed{args.seed}_limit{args.limit:g}.json"
    optima = json.loads(cache.read_text()) if cache.exists() else {}
    rows = []
    for i in range(args.count):
        p = heldout_problem("6r-18t", args.seed, i)
        if p.name not in optima:
            best = solve(p, "cpsat", time_limit=args.limit, threads=1, seed=0)
            optima[p.name] = [best.objective, best.status is Status.OPTIMAL]
            cache.write_text(json.dumps(optima, indent=1))
        optimum, proven = optima[p.name]
        row = {"instance": p.name, "objective": p.objective, "resource_weight": p.resource_weight,
               "optimum": optimum, "optimal": proven}
        for m in methods:
            value, secs, met = run(p, m, args.limit, args.checkpoint, args.subteams)
            row[m] = value
            row[f"{m}_s"] = round(secs, 4)
            row[f"{m}_ratio"] = None if value is None or not optimum else round(value / optimum, 4)
            if m == "dbgm":
                row["objective_trained"] = met.get("objective_trained")
        rows.append(row)
        say(f"{p.name} {p.objective} {p.resource_weight:g}: opt {optimum} "
            + " ".join(f"{m} {row[m]}" for m in methods))
    write("dbgm_objectives_runs", rows, args.tag)
    table = summary(rows, methods)
    write("dbgm_objectives_summary", table, args.tag)
    unproven = sum(not r["optimal"] for r in rows)
    say(f"{unproven} of {len(rows)} not proven optimal in {args.limit:g} s (left out of the ratios)")
    for r in table:
        say(f"{r['method']:12s} {r['objective']:14s} n={r['instances']:3d} mean {r['mean_ratio']:.4f} "
            f"max {r['max_ratio']:.3f} within5 {r['within_5pct']:.2f} median {r['median_s']:.3f}s")


if __name__ == "__main__":
    main()
