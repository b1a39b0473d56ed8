"""Two or more dispatcher checkpoints on the same held-out instances, in one run.

Why: retraining the dispatcher (new experts, more self-improvement) is kept only where its
schedules are shorter on instances it never saw, at the sizes it is used on, without
losing the ScheduleNet sizes. Each instance runs ``dispatch`` (greedy rollout with its
backtracking, the method's defaults) with each checkpoint, one after the other, one
thread; the best known is the best makespan of ``--best-known`` (a runs CSV of
``temporal_warehouse.py`` or any CSV with ``instance`` and ``objective`` columns) and of
this run's rows, ``priority`` included.

    nice .venv/bin/python benchmarks/temporal_dispatch_compare.py --checkpoints OLD.pt NEW.pt \
        --presets t1k-r50:2,t2k-r100:2 --seed 3400 --best-known benchmarks/results/temporal_warehouse_runs.csv

prints one row per instance and checkpoint and the mean ratio to the best known per
preset and checkpoint (Markdown), and writes them to ``--out`` (CSV) when given.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import time
from pathlib import Path

from robosched.generators import rng_for
from robosched.generators.temporal import generate_one
from robosched.solve import solve

FIELDS = ["preset", "instance", "method", "checkpoint", "status", "makespan", "seconds", "rollout_s", "best_known",
          "ratio_to_best"]


def best_known(path: str | None) -> dict[str, float]:
    """The best valid objective per instance of a runs CSV (empty without one)."""
    out: dict[str, float] = {}
    if not path:
        return out
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            if r.get("objective") and r.get("valid", "True") == "True":
                out[r["instance"]] = min(out.get(r["instance"], float("inf")), float(r["objective"]))
    return out


def parse_presets(text: str) -> list[tuple[str, int]]:
    """``PRESET:COUNT,...`` as pairs."""
    return [(name, int(count)) for name, _, count in (p.partition(":") for p in text.split(",") if p)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoints", nargs="+", required=True)
    ap.add_argument("--presets", default="t1k-r50:2,t2k-r100:2")
    ap.add_argument("--seed", type=int, default=3400)
    ap.add_argument("--limit", type=float, default=120.0)
    ap.add_argument("--best-known", default=None)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    known = best_known(args.best_known)
    rows: list[dict] = []
    for preset, count in parse_presets(args.presets):
        for k in range(count):
            p = generate_one(preset, rng_for(args.seed, k), f"{preset}-{k:04d}")
            mine = []
            for method, ck in [("priority", ""), *[("dispatch", c) for c in args.checkpoints]]:
                t = time.perf_counter()
                r = solve(p, method, time_limit=args.limit, threads=1, **({"checkpoint": ck} if ck else {}))
                mine.append({"preset": preset, "instance": p.name, "method": method, "checkpoint": Path(ck).name,
                             "status": str(r.status), "makespan": r.objective,
                             "seconds": round(time.perf_counter() - t, 2),
                             "rollout_s": round(float(r.metrics.get("rollout_s") or 0.0), 2)})
            best = min([known.get(p.name, float("inf"))] + [m["makespan"] for m in mine if m["makespan"] is not None])
            for m in mine:
                m["best_known"] = best
                m["ratio_to_best"] = round(m["makespan"] / best, 4) if m["makespan"] is not None else None
                print(m, flush=True)
            rows.extend(mine)
    if args.out:
        with open(args.out, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=FIELDS)
            w.writeheader()
            w.writerows(rows)
    print("\n| preset | method | checkpoint | solved | mean makespan / best known | worst |")
    print("|---|---|---|---|---|---|")
    keys = sorted({(r["preset"], r["method"], r["checkpoint"]) for r in rows}, key=lambda x: (x[0], x[1] != "priority"))
    for preset, method, ck in keys:
        mine = [r for r in rows if (r["preset"], r["method"], r["checkpoint"]) == (preset, method, ck)]
        ratios = [r["ratio_to_best"] for r in mine if r["ratio_to_best"] is not None]
        mean = f"{statistics.mean(ratios):.3f}" if ratios else "-"
        worst = f"{max(ratios):.3f}" if ratios else "-"
        print(f"| {preset} | {method} | {ck or '-'} | {len(ratios)}/{len(mine)} | {mean} | {worst} |")


if __name__ == "__main__":
    main()
