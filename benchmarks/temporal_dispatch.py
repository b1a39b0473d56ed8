"""The learned dispatcher (``dispatch``) at warehouse scale and on the ScheduleNet sizes.

Why: the dispatcher's promise is a greedy rollout whose per-decision cost does not grow
with n^2, with schedules close to the best known. This script measures both in one run:

* scale: the presets given to ``--scale`` (``--instances`` each, generator seed
  ``--seed``), every method of ``--methods`` at ``--time-limit``, plus CP-SAT at
  ``--cpsat-time`` on the presets of ``--cpsat-on``; the best known is the best makespan
  of this run, and item 4's bound (:func:`~robosched.analysis.temporal_bounds.makespan_lower_bound`)
  gives the gap;
* rollout: on the same scale instances, the greedy rollout alone through the compiled
  kernels and through the numpy reference path (``rollout(..., reference=True)``), one
  after the other in this run: seconds, ms per decision, the speed-up, and whether both
  give the same schedule; with ``--baseline DIR`` (a source tree of an earlier commit, e.g.
  ``git archive 856a0e8 | tar -x -C DIR``) also that tree's greedy rollout on the same
  instance, in a subprocess right after, and the speed-up over it;
* ScheduleNet: the presets of ``--small`` (``--small-instances`` each), ``dispatch``,
  ``gnn`` and ``edf`` at 30 s: solved share, makespan over the best of the three on the
  instances all three solve, mean time.

    nice .venv/bin/python benchmarks/temporal_dispatch.py

writes ``benchmarks/results/temporal_dispatch.csv`` (one row per instance and method),
``temporal_dispatch_rollout.csv`` (one row per scale instance) and ``temporal_dispatch.md``
(the three tables).
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from robosched.analysis.temporal_bounds import makespan_lower_bound
from robosched.generators import generate
from robosched.heuristics.temporal_list import problem_stn
from robosched.learning.temporal import dispatch_policy
from robosched.solve import solve

RESULTS = Path(__file__).resolve().parent / "results"
FIELDS = ["part", "preset", "instance", "tasks", "robots", "method", "status", "makespan", "runtime_s", "rollout_s", "backtracks",
          "bound", "best_known", "ratio_to_best", "gap_to_bound_pct"]


def run_rows(part: str, preset: str, problems: list, methods: list[tuple[str, float]], bound: bool) -> list[dict]:
    """One row per (instance, method), with the best known of this run and the bound's gap."""
    rows = []
    for p in problems:
        lb = makespan_lower_bound(p, time_limit=10.0).value if bound else None
        mine = []
        for method, limit in methods:
            r = solve(p, method, time_limit=limit, threads=1)
            mine.append({"part": part, "preset": preset, "instance": p.name, "tasks": len(p.tasks),
                         "robots": len(p.robots), "method": method, "status": str(r.status),
                         "makespan": r.objective, "runtime_s": round(r.runtime_s, 3),
                         "rollout_s": r.metrics.get("rollout_s") if method == "dispatch" else None,
                         "backtracks": r.metrics.get("backtracks") if method == "dispatch" else None, "bound": lb})
            print(preset, p.name, method, r.status, r.objective, f"{r.runtime_s:.2f} s", flush=True)
        best = min((x["makespan"] for x in mine if x["makespan"] is not None), default=None)
        for x in mine:
            x["best_known"] = best
            x["ratio_to_best"] = round(x["makespan"] / best, 4) if x["makespan"] is not None and best else None
            x["gap_to_bound_pct"] = (round(100 * (x["makespan"] / lb - 1), 1)
                                     if x["makespan"] is not None and lb else None)
        rows += mine
    return rows


ROLLOUT_FIELDS = ["preset", "instance", "tasks", "robots", "kernels_s", "reference_s", "ms_per_decision",
                  "speedup", "same_schedule", "makespan", "baseline_s", "baseline_makespan", "speedup_vs_baseline"]
BASELINE = """
import json, sys, time
from robosched.generators import generate
from robosched.heuristics.temporal_list import problem_stn
from robosched.learning.temporal import dispatch_policy as dp
preset, k, seed = sys.argv[1], int(sys.argv[2]), int(sys.argv[3])
p = generate("temporal", preset, k + 1, seed=seed)[k]
net, _ = dp.load_model()
r = dp.rollout(p, net, base=problem_stn(p))
print(json.dumps([r.seconds, r.makespan if r.outcome.schedule is not None else None]))
"""


def baseline_rollout(tree: str, preset: str, k: int, seed: int) -> tuple[float, float | None]:
    """The greedy rollout of the source tree ``tree`` on instance ``k`` of ``preset``: (seconds, makespan)."""
    out = subprocess.run([sys.executable, "-c", BASELINE, preset, str(k), str(seed)], capture_output=True, text=True,
                         check=True, env={"PYTHONPATH": tree, "PATH": "/usr/bin:/bin"}, cwd=tree)
    seconds, makespan = json.loads(out.stdout.strip().splitlines()[-1])
    return seconds, makespan


def rollout_rows(preset: str, problems: list, baseline: str | None, seed: int) -> list[dict]:
    """The greedy rollout alone, by the kernels and by the numpy reference (and ``baseline``'s), on each instance."""
    net, _ = dispatch_policy.load_model()
    rows = []
    for k, p in enumerate(problems):
        base = problem_stn(p)
        fast = dispatch_policy.rollout(p, net, base=base)
        slow = dispatch_policy.rollout(p, net, base=base, reference=True)
        rows.append({"preset": preset, "instance": p.name, "tasks": len(p.tasks), "robots": len(p.robots),
                     "kernels_s": round(fast.seconds, 3), "reference_s": round(slow.seconds, 3),
                     "ms_per_decision": round(1000 * fast.seconds / max(1, fast.outcome.steps), 3),
                     "speedup": round(slow.seconds / fast.seconds, 2),
                     "same_schedule": fast.outcome.schedule == slow.outcome.schedule and fast.decisions == slow.decisions,
                     "makespan": fast.makespan if fast.outcome.schedule is not None else None})
        if baseline:
            seconds, makespan = baseline_rollout(baseline, preset, k, seed)
            rows[-1].update(baseline_s=round(seconds, 3), baseline_makespan=makespan,
                            speedup_vs_baseline=round(seconds / fast.seconds, 2))
        print(preset, p.name, "rollout", rows[-1], flush=True)
    return rows


def header(*columns: str) -> list[str]:
    """A markdown table's header and rule."""
    return ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


def by_preset(rows: list[dict]) -> Iterator[tuple[str, list[dict]]]:
    """Each preset (in first-seen order) with its rows."""
    for preset in dict.fromkeys(r["preset"] for r in rows):
        yield preset, [r for r in rows if r["preset"] == preset]


def rollout_table(rows: list[dict]) -> list[str]:
    out = header("preset", "greedy rollout, kernels (s)", "numpy reference (s)", "speed-up", "ms per decision",
                 "same schedule", "baseline tree (s)", "speed-up over it", "same makespan as it")
    for preset, sel in by_preset(rows):
        based = [r for r in sel if r.get("baseline_s") is not None]
        base = (f"{np.mean([r['baseline_s'] for r in based]):.2f} | "
                f"{np.mean([r['speedup_vs_baseline'] for r in based]):.2f}x | "
                f"{sum(r['baseline_makespan'] == r['makespan'] for r in based)}/{len(based)}") if based else "- | - | -"
        out.append(f"| {preset} | {np.mean([r['kernels_s'] for r in sel]):.2f} | "
                   f"{np.mean([r['reference_s'] for r in sel]):.2f} | {np.mean([r['speedup'] for r in sel]):.2f}x | "
                   f"{np.mean([r['ms_per_decision'] for r in sel]):.2f} | "
                   f"{sum(r['same_schedule'] for r in sel)}/{len(sel)} | {base} |")
    return out


def backtracks(sel: list[dict]) -> str:
    """Instances that needed the dispatcher's backtracking (and backtracks in all), or '-'."""
    used = [int(r["backtracks"]) for r in sel if r.get("backtracks")]
    return f"{len(used)} ({sum(used)})" if any(r.get("backtracks") is not None for r in sel) else "-"


def scale_table(rows: list[dict]) -> list[str]:
    out = header("preset", "method", "solved", "makespan / best known", "gap to bound", "mean time (s)",
                 "backtracked (backtracks)")
    for preset, mine in by_preset(rows):
        for method in dict.fromkeys(r["method"] for r in mine):
            sel = [r for r in mine if r["method"] == method]
            done = [r for r in sel if r["makespan"] is not None]
            ratio = f"{np.mean([r['ratio_to_best'] for r in done]):.3f}" if done else "-"
            gaps = [r["gap_to_bound_pct"] for r in done if r["gap_to_bound_pct"] is not None]
            gap = f"{np.mean(gaps):.1f}%" if gaps else "-"
            out.append(f"| {preset} | {method} | {len(done)}/{len(sel)} | {ratio} | {gap} | "
                       f"{np.mean([r['runtime_s'] for r in sel]):.2f} | {backtracks(sel)} |")
    return out


def small_table(rows: list[dict]) -> list[str]:
    out = header("preset", "method", "solved", "makespan / best of the three (all solved)", "mean time (s)",
                 "backtracked (backtracks)")
    for preset, sel in by_preset(rows):
        methods = list(dict.fromkeys(r["method"] for r in sel))
        common = [i for i in dict.fromkeys(r["instance"] for r in sel)
                  if all(r["makespan"] is not None for r in sel if r["instance"] == i)]
        for method in methods:
            mine = [r for r in sel if r["method"] == method]
            ratios = [r["ratio_to_best"] for r in mine if r["instance"] in common]
            ratio = f"{np.mean(ratios):.3f} ({len(common)})" if ratios else "-"
            solved = sum(r["makespan"] is not None for r in mine)
            out.append(f"| {preset} | {method} | {solved}/{len(mine)} | {ratio} | "
                       f"{np.mean([r['runtime_s'] for r in mine]):.2f} | {backtracks(mine)} |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scale", default="t1k-r50,t2k-r100,t10k-r200")
    ap.add_argument("--instances", type=int, default=2)
    ap.add_argument("--methods", default="dispatch,edf,priority")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--cpsat-on", default="t1k-r50")
    ap.add_argument("--cpsat-time", type=float, default=60.0)
    ap.add_argument("--small", default="small,medium,large")
    ap.add_argument("--small-instances", type=int, default=10)
    ap.add_argument("--seed", type=int, default=900)
    ap.add_argument("--baseline", default=None, help="a source tree whose greedy rollout to time on the same instances")
    args = ap.parse_args()
    rows: list[dict] = []
    speed: list[dict] = []
    for preset in filter(None, args.scale.split(",")):
        methods = [(m, args.time_limit) for m in args.methods.split(",")]
        if preset in args.cpsat_on.split(","):
            methods.append(("cpsat", args.cpsat_time))
        problems = generate("temporal", preset, args.instances, seed=args.seed)
        rows += run_rows("scale", preset, problems, methods, True)
        speed += rollout_rows(preset, problems, args.baseline, args.seed)
    scale_rows = list(rows)
    for preset in filter(None, args.small.split(",")):
        problems = generate("temporal", preset, args.small_instances, seed=args.seed)
        rows += run_rows("schedulenet", preset, problems, [("dispatch", 30.0), ("gnn", 30.0), ("edf", 30.0)], False)
    RESULTS.mkdir(exist_ok=True)
    with open(RESULTS / "temporal_dispatch.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    with open(RESULTS / "temporal_dispatch_rollout.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=ROLLOUT_FIELDS)
        writer.writeheader()
        writer.writerows(speed)
    text = ["## Scale", "", *scale_table(scale_rows), "", "## Greedy rollout", "", *rollout_table(speed), "",
            "## ScheduleNet sizes", "",
            *small_table([r for r in rows if r["part"] == "schedulenet"]), ""]
    (RESULTS / "temporal_dispatch.md").write_text("\n".join(text), encoding="utf-8")
    print("\n".join(text))


if __name__ == "__main__":
    main()
