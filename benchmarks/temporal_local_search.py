"""The GNN's schedules, and the same polished by the critical-path local search (``gnn+ls``).

The target: a mean normalised makespan <= 1.05 against CP-SAT's 60 s best in every
group, with >= 95% of the CP-SAT-feasible instances solved. Held-out instances: the
``temporal_gnn.py`` ones (presets ``{small,medium,large}-r{2,5,10}``, seed 2026). The
reference is cold CP-SAT, 1 worker, ``--reference`` seconds. Its rows are read from
``--reference-runs`` (``temporal_gnn.py``'s runs CSV, whose ``cpsat@60s`` rows are that
reference) where they exist. Otherwise CP-SAT is run here, and the rows are kept in
``temporal_local_search_reference.csv`` for the next run.

Methods, all with 1 thread: ``gnn`` (shipped checkpoint, default backtracking), ``gnn+ls``
(its default patience) and ``gnn+ls`` with ``--short-patience`` (a cheaper stop). Per
group: CP-SAT-feasible instances, then per method the share solved, the mean makespan /
reference, the mean seconds, and for ``gnn+ls`` the mean time at which its final schedule
was found.

    nice .venv/bin/python benchmarks/temporal_local_search.py --tag r20
"""

from __future__ import annotations

import argparse
import csv
import statistics
from pathlib import Path

from robosched.generators import generate
from robosched.solve import solve

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
GROUPS = ["small-r2", "medium-r2", "large-r2", "small-r5", "medium-r5", "large-r5", "small-r10", "medium-r10",
          "large-r10"]
HELD_OUT_SEED = 2026
OWN_REFERENCE = RESULTS / "temporal_local_search_reference.csv"


def read_references(paths: list[Path], label: str) -> dict[str, float | None]:
    """instance -> the reference CP-SAT makespan (None: CP-SAT found no schedule)."""
    out: dict[str, float | None] = {}
    for path in paths:
        if not path.exists():
            continue
        for row in csv.DictReader(path.open()):
            if row["method"] == label:
                out[row["instance"]] = float(row["makespan"]) if row["makespan"] else None
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--groups", nargs="+", default=GROUPS)
    ap.add_argument("--instances", type=int, default=20)
    ap.add_argument("--reference", type=int, default=60, help="seconds of the reference CP-SAT run")
    ap.add_argument("--reference-runs", type=Path, default=RESULTS / "temporal_gnn_runs_r20_shipped.csv")
    ap.add_argument("--time-limit", type=float, default=10.0, help="each method's time limit")
    ap.add_argument("--short-patience", type=int, default=20)
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    label = f"cpsat@{args.reference}s"
    refs = read_references([args.reference_runs, OWN_REFERENCE], label)
    solve(generate("temporal", "small-r2", 1, seed=HELD_OUT_SEED + 1)[0], "gnn")  # torch and the checkpoint off the clock
    variants = [("gnn", {}), ("gnn+ls", {}), (f"gnn+ls@p{args.short_patience}", {"patience": args.short_patience})]
    rows: list[dict] = []
    summary: list[dict] = []
    for group in args.groups:
        per: dict[str, list[tuple[float, float, float]]] = {name: [] for name, _ in variants}
        feasible = 0
        for p in generate("temporal", group, args.instances, seed=HELD_OUT_SEED):
            if p.name not in refs:
                ref = solve(p, "cpsat", time_limit=args.reference, threads=1)
                refs[p.name] = ref.objective
                new = not OWN_REFERENCE.exists()
                with OWN_REFERENCE.open("a", newline="") as f:
                    w = csv.DictWriter(f, fieldnames=["group", "instance", "method", "status", "makespan", "seconds"])
                    if new:
                        w.writeheader()
                    w.writerow({"group": group, "instance": p.name, "method": label, "status": ref.status.value,
                                "makespan": ref.objective if ref.objective is not None else "",
                                "seconds": ref.runtime_s})
            best = refs[p.name]
            if best is None:
                continue
            feasible += 1
            for name, opts in variants:
                r = solve(p, name.split("@")[0], time_limit=args.time_limit, threads=1, **opts)
                last = r.trace[-1].time if r.trace else r.runtime_s
                row = {"group": group, "instance": p.name, "tasks": len(p.tasks), "robots": len(p.robots),
                       "method": name, "status": r.status.value, "makespan": r.objective, "reference": best,
                       "normalised": None if r.objective is None else r.objective / best, "seconds": r.runtime_s,
                       "final_at": last if r.objective is not None else None,
                       "start": r.metrics.get("start", "")}  # gnn+ls: gnn, gnn-sampled or repair
                rows.append(row)
                if r.objective is not None:
                    per[name].append((r.objective / best, r.runtime_s, last))
            print(p.name, best, *(f"{name}={rows[-len(variants) + k]['makespan']}" for k, (name, _) in
                                  enumerate(variants)), flush=True)
        line = {"group": group, "cpsat_feasible": feasible, "instances": args.instances}
        for name, _ in variants:
            got = per[name]
            line[f"{name}_solved"] = round(len(got) / feasible, 3) if feasible else None
            line[f"{name}_mean"] = round(statistics.mean(g[0] for g in got), 4) if got else None
            line[f"{name}_s"] = round(statistics.mean(g[1] for g in got), 3) if got else None
            line[f"{name}_final_at"] = round(statistics.mean(g[2] for g in got), 3) if got else None
        summary.append(line)
        print(line, flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    suffix = f"_{args.tag}" if args.tag else ""
    for name, data in ((f"temporal_local_search_runs{suffix}.csv", rows),
                       (f"temporal_local_search_summary{suffix}.csv", summary)):
        with (RESULTS / name).open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(data[0]))
            w.writeheader()
            w.writerows(data)
    print("\n| group | CP-SAT feasible | " + " | ".join(f"{n} solved / mean (s)" for n, _ in variants) + " |")
    print("|---|---|" + "---|" * len(variants))
    for line in summary:
        cells = [f"{line[f'{n}_solved']:.2f} / {line[f'{n}_mean']:.3f} ({line[f'{n}_s']:.2f}, final at "
                 f"{line[f'{n}_final_at']:.2f})" if line[f"{n}_mean"] is not None else "-" for n, _ in variants]
        print(f"| {line['group']} | {line['cpsat_feasible']} / {line['instances']} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
