"""The distilled, narrower temporal policy (``-O checkpoint=fast``) against the shipped one.

The aim is a faster rollout; the forward pass is most of it, and its cost grows
with the network's width squared. ``checkpoints/temporal_gnn_fast.pt`` is a width-32,
4-head network distilled from the shipped width-64, 8-head one
(:mod:`robosched.learning.temporal.distill`). This script measures what the narrower network costs
in quality and what it saves in time, both checkpoints on the same instances, one after
the other, one thread:

* the nine ScheduleNet groups of ``temporal_gnn.py`` (seed 2026, ``--instances`` each):
  ``gnn`` greedy (``max_backtracks=0``), ``gnn`` (default backtracking) and ``gnn+ls``,
  normalised by the reference CP-SAT makespan (60 s, 1 thread) that
  ``temporal_local_search.py`` reads or runs;
* the rollout timing set of ``temporal_gnn.py`` (100 tasks x 5 robots, ``--timing``
  instances): greedy and default rollout seconds, the speed target's measure;
* the 200-task presets of ``temporal_scale_handoff.py`` (seed 777, ``--scale``
  instances): rollout seconds and makespans, since that is where a rollout's time counts.

    nice .venv/bin/python benchmarks/temporal_gnn_fast.py --tag final

Writes ``benchmarks/results/temporal_gnn_fast_{runs,summary}[_TAG].csv``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import csv
import statistics

from temporal_local_search import GROUPS, HELD_OUT_SEED, OWN_REFERENCE, RESULTS, read_references

from robosched.generators import generate, rng_for
from robosched.generators.temporal import sample
from robosched.learning.temporal.rollout import DEFAULT_BACKTRACKS
from robosched.solve import solve

CHECKPOINTS = ("default", "fast")
#: (label, method, options): the methods compared per checkpoint on the ScheduleNet groups
METHODS = (("gnn-greedy", "gnn", {"max_backtracks": 0}), ("gnn", "gnn", {}), ("gnn+ls", "gnn+ls", {}))


def run(problem, method: str, options: dict, checkpoint: str, limit: float) -> dict:  # type: ignore[no-untyped-def]
    r = solve(problem, method, time_limit=limit, threads=1, seed=0, checkpoint=checkpoint, **options)
    rollout = r.metrics.get("rollout_s") if method == "gnn" else r.metrics.get("gnn_s")
    return {"status": r.status.value, "makespan": r.objective, "seconds": r.runtime_s, "rollout_s": rollout}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--groups", nargs="*", default=GROUPS)
    ap.add_argument("--instances", type=int, default=20)
    ap.add_argument("--timing", type=int, default=20, help="100 x 5 rollout timing instances")
    ap.add_argument("--scale", type=int, default=5, help="instances per 200-task preset")
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--tag", default="")
    args = ap.parse_args()
    refs = read_references([RESULTS / "temporal_gnn_runs_r20_shipped.csv", OWN_REFERENCE], "cpsat@60s")
    for ck in CHECKPOINTS:  # torch, both checkpoints and the kernels off the clock
        solve(generate("temporal", "small-r2", 1, seed=HELD_OUT_SEED + 1)[0], "gnn", checkpoint=ck)
    rows: list[dict] = []
    for group in args.groups:
        for p in generate("temporal", group, args.instances, seed=HELD_OUT_SEED):
            best = refs.get(p.name)
            if best is None:  # not CP-SAT-feasible, or no reference (run temporal_local_search.py first)
                continue
            for label, method, opts in METHODS:
                for ck in CHECKPOINTS:
                    row = {"set": group, "instance": p.name, "method": label, "checkpoint": ck, "reference": best,
                           **run(p, method, opts, ck, args.time_limit)}
                    row["normalised"] = None if row["makespan"] is None else row["makespan"] / best
                    rows.append(row)
            print(p.name, best, *(f"{r['method']}/{r['checkpoint']}={r['makespan']}" for r in rows[-6:]), flush=True)
    timing = [sample(rng_for(HELD_OUT_SEED + 7, i), 100, 5, f"t100r5-{i}") for i in range(args.timing)]
    scale = [p for preset in ("xl-r10", "xl-r20") for p in generate("temporal", preset, args.scale, seed=777)]
    for set_name, problems in (("t100-r5", timing), ("xl", scale)):
        for p in problems:
            for label, budget in (("gnn-greedy", 0), ("gnn", DEFAULT_BACKTRACKS)):
                for ck in CHECKPOINTS:
                    row = {"set": set_name if set_name == "t100-r5" else p.name.rsplit("-", 1)[0], "instance": p.name,
                           "method": label, "checkpoint": ck, "reference": None,
                           **run(p, "gnn", {"max_backtracks": budget}, ck, 60.0), "normalised": None}
                    rows.append(row)
            print(p.name, *(f"{r['method']}/{r['checkpoint']}={r['makespan']} ({r['rollout_s']:.3f} s)"
                            for r in rows[-4:] if r["rollout_s"] is not None), flush=True)
    summary = summarise(rows)
    RESULTS.mkdir(parents=True, exist_ok=True)
    suffix = f"_{args.tag}" if args.tag else ""
    for name, data in ((f"temporal_gnn_fast_runs{suffix}.csv", rows), (f"temporal_gnn_fast_summary{suffix}.csv", summary)):
        with (RESULTS / name).open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(data[0]))
            w.writeheader()
            w.writerows(data)
    print("\n| set | method | default: solved / mean normalised / mean s | fast: solved / mean normalised / mean s "
          "| fast / default makespan (same instances) | fast / default seconds |")
    print("|---|---|---|---|---|---|")
    for s in summary:
        cells = []
        for ck in CHECKPOINTS:
            norm = s[f"{ck}_normalised"]
            cells.append(f"{s[f'{ck}_solved']} / {'-' if norm is None else f'{norm:.3f}'} / {s[f'{ck}_s']:.3f}")
        print(f"| {s['set']} | {s['method']} | {cells[0]} | {cells[1]} | {s['makespan_ratio']} | {s['time_ratio']} |")


def summarise(rows: list[dict]) -> list[dict]:
    """Per set and method: solved, mean normalised makespan and mean seconds per checkpoint,
    and the fast/default ratios of makespan (instances both solved) and of mean seconds."""
    out = []
    keys = dict.fromkeys((r["set"], r["method"]) for r in rows)
    for set_name, method in keys:
        by = {ck: {r["instance"]: r for r in rows if r["set"] == set_name and r["method"] == method and
                   r["checkpoint"] == ck} for ck in CHECKPOINTS}
        line: dict = {"set": set_name, "method": method, "instances": len(by["default"])}
        for ck in CHECKPOINTS:
            got = [r for r in by[ck].values() if r["makespan"] is not None]
            line[f"{ck}_solved"] = f"{len(got)}/{len(by[ck])}"
            norms = [r["normalised"] for r in got if r["normalised"] is not None]
            line[f"{ck}_normalised"] = round(statistics.mean(norms), 4) if norms else None
            # the rollout's own seconds, except for gnn+ls (its whole call) or where none ran
            secs = [r["rollout_s"] if method != "gnn+ls" and r["rollout_s"] is not None else r["seconds"]
                    for r in by[ck].values()]
            line[f"{ck}_s"] = round(statistics.mean(secs), 4)
        both = [i for i in by["default"] if by["default"][i]["makespan"] is not None and
                by["fast"].get(i, {}).get("makespan") is not None]
        line["makespan_ratio"] = round(statistics.mean(by["fast"][i]["makespan"] / by["default"][i]["makespan"]
                                                       for i in both), 4) if both else None
        line["time_ratio"] = round(line["fast_s"] / line["default_s"], 3) if line["default_s"] else None
        out.append(line)
    return out


if __name__ == "__main__":
    main()
