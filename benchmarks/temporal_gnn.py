"""The shipped RoboGNN policy against heuristics and CP-SAT on held-out temporal instances.

Held-out instances: ``robosched.generators`` presets ``{small,medium,large}-r{2,5,10}`` with
seed 2026 (the checkpoint was trained on preset ``small`` with seed 0, a different random
stream). For every instance:

* reference: cold CP-SAT (1 worker) for ``--reference`` seconds (60 in the full run); its
  best makespan normalises every method, and its anytime trace gives cold CP-SAT's time
  to reach within 1% of that best;
* ``gnn`` (shipped checkpoint, default backtracking search), ``gnn-greedy`` (the same
  policy with ``max_backtracks=0``), ``edf`` and ``tercio`` (if registered), ``cpsat`` at 1 s;
* ``gnn+cpsat`` for ``--reference`` seconds: time to reach within 1% of the reference best
  (the GNN's own time included).

Per group: share of the instances CP-SAT proves feasible (reference found a schedule)
that each method solves, mean makespan / reference best over the solved ones, mean and
max time per schedule, and mean time-to-1% for cold cpsat and gnn+cpsat (instances
where neither ever reached the target are left out of both). Times of the anytime traces
start when CP-SAT starts searching (model building excluded, the same for both).

    .venv/bin/python benchmarks/temporal_gnn.py --quick    # 10 per group, 10 s reference
    .venv/bin/python benchmarks/temporal_gnn.py            # 50 per group, 60 s reference

The rows of the methods that do not use the checkpoint are cached under
``.robosched-cache/bench-temporal-gnn`` (``--baselines-only`` fills that cache, e.g. while
training runs). Writes ``benchmarks/results/temporal_gnn_runs.csv`` and ``temporal_gnn_summary.csv``
(``_quick`` suffix in quick mode) and prints the summary table.

``--handoff-study`` compares how the GNN schedule is handed to CP-SAT (pipeline option
``handoff``; a ``+interleave`` suffix adds CP-SAT's ``interleave_search``, ``+polish`` the
local search between the GNN and CP-SAT) against cold
CP-SAT, all with 1 thread, run one after the other per instance so machine load hits
all alike; writes ``temporal_gnn_handoff_runs.csv`` and prints, per group and variant,
the median time to within 1% of a ``--reference`` s cold run (never reached = inf) and
the share reaching it within ``--limit`` s::

    .venv/bin/python benchmarks/temporal_gnn.py --handoff-study --groups medium-r5 large-r5 \
        --instances 8 --reference 30
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
import time
from pathlib import Path

from robosched.generators import generate
from robosched.result import Result
from robosched.solve import METHODS, solve

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
GROUPS = ["small-r2", "small-r5", "small-r10", "medium-r2", "medium-r5", "medium-r10", "large-r2", "large-r5", "large-r10"]
HELD_OUT_SEED = 2026
TARGET = 1.01


def time_to_target(result: Result, target: float) -> float | None:
    """First trace time with an incumbent <= target (None: never)."""
    for p in result.trace:
        if p.objective is not None and p.objective <= target + 1e-9:
            return p.time
    return None


BASELINES = ("edf", "tercio", "cpsat")  # methods that do not depend on the checkpoint


def _cached(cache: Path | None, key: str, compute):  # type: ignore[no-untyped-def]
    """Rows of methods that do not use the checkpoint are cached, so retraining reruns only gnn."""
    if cache is None:
        return compute()
    f = cache / f"{key}.json"
    if f.exists():
        return json.loads(f.read_text())
    row = compute()
    cache.mkdir(parents=True, exist_ok=True)
    f.write_text(json.dumps(row))
    return row


def run_instance(problem, reference: float, methods: list[str], cache: Path | None,  # type: ignore[no-untyped-def]
                 checkpoint: Path | None = None) -> list[dict]:
    base = {"instance": problem.name, "tasks": len(problem.tasks), "robots": len(problem.robots)}

    def reference_row() -> dict:
        ref = solve(problem, "cpsat", time_limit=reference, threads=1, seed=0)
        best = ref.objective
        return {**base, "method": f"cpsat@{reference:g}s", "status": str(ref.status), "makespan": best,
                "seconds": ref.runtime_s, "t_1pct": time_to_target(ref, TARGET * best) if best else None}

    rows = [_cached(cache, f"{problem.name}-ref{reference:g}", reference_row)]
    best = rows[0]["makespan"]
    for m in methods:
        limit = 1.0 if m == "cpsat" else reference

        def run(m: str = m, limit: float = limit) -> dict:
            t0 = time.perf_counter()
            learned = {"checkpoint": str(checkpoint)} if checkpoint is not None and m not in BASELINES else {}
            if m == "gnn-greedy":
                r = solve(problem, "gnn", time_limit=limit, threads=1, seed=0, max_backtracks=0, **learned)
            else:
                r = solve(problem, m, time_limit=limit, threads=1, seed=0, **learned)
            secs = time.perf_counter() - t0
            return {**base, "method": "cpsat@1s" if m == "cpsat" else m, "status": str(r.status),
                    "makespan": r.objective, "seconds": secs,
                    "t_1pct": time_to_target(r, TARGET * best) if (m == "gnn+cpsat" and best) else None}

        rows.append(_cached(cache, f"{problem.name}-{m}", run) if m in BASELINES else run())
    for row in rows:
        row["normalised"] = (row["makespan"] / best) if (best and row["makespan"] is not None) else None
    return rows


def rollout_timing(count: int, checkpoint: Path | None = None) -> list[dict]:
    """The one-core speed target: gnn rollouts on 100-task, 5-robot instances."""
    import torch

    from robosched.generators import rng_for
    from robosched.generators.temporal import sample
    from robosched.learning.temporal.policy import load_model
    from robosched.learning.temporal.rollout import DEFAULT_BACKTRACKS, rollout

    torch.set_num_threads(1)
    model, _ = load_model(checkpoint)
    rows = []
    for label, budget in (("gnn_rollout_timing", DEFAULT_BACKTRACKS), ("gnn-greedy_rollout_timing", 0)):
        times, done, used = [], 0, []
        for i in range(count):
            p = sample(rng_for(HELD_OUT_SEED + 7, i), 100, 5, f"t100r5-{i}")
            out = rollout(p, model, threads=1, max_backtracks=budget)
            times.append(out.seconds)
            done += out.schedule is not None
            used.append(out.backtracks)
        rows.append({"group": "t100-r5", "method": label, "instances": count, "completed": done,
                     "mean_seconds": round(statistics.mean(times), 4), "max_seconds": round(max(times), 4),
                     "mean_backtracks": round(statistics.mean(used), 1)})
    return rows


def summarise(rows: list[dict], reference: float) -> list[dict]:
    out = []
    ref_name = f"cpsat@{reference:g}s"
    for group in GROUPS:
        g = [r for r in rows if r["group"] == group]
        feasible = {r["instance"] for r in g if r["method"] == ref_name and r["makespan"] is not None}
        for method in dict.fromkeys(r["method"] for r in g):
            mr = [r for r in g if r["method"] == method and r["instance"] in feasible]
            solved = [r for r in mr if r["makespan"] is not None]
            row = {
                "group": group, "method": method, "instances": len({r["instance"] for r in g}),
                "cpsat_feasible": len(feasible),
                "solved_share": round(len(solved) / len(feasible), 3) if feasible else None,
                "mean_normalised": round(statistics.mean(r["normalised"] for r in solved), 3) if solved else None,
                "mean_seconds": round(statistics.mean(r["seconds"] for r in mr), 4) if mr else None,
                "max_seconds": round(max(r["seconds"] for r in mr), 4) if mr else None,
            }
            out.append(row)
        # time to within 1% of the reference best: cold cpsat vs gnn+cpsat, paired
        cold = {r["instance"]: r["t_1pct"] for r in g if r["method"] == ref_name}
        warm = {r["instance"]: r["t_1pct"] for r in g if r["method"] == "gnn+cpsat"}
        pairs = [(cold[i], warm[i]) for i in feasible if i in warm]
        both = [(c if c is not None else reference, w if w is not None else reference)
                for c, w in pairs if c is not None or w is not None]
        if both:
            mc = statistics.mean(c for c, _ in both)
            mw = statistics.mean(w for _, w in both)
            out.append({
                "group": group, "method": "time_to_1pct", "instances": len(both), "cpsat_feasible": len(feasible),
                "cold_cpsat_s": round(mc, 3), "gnn_cpsat_s": round(mw, 3),
                "speedup": round(mc / mw, 2) if mw > 0 else None,
                "warm_never": sum(w is None for _, w in pairs), "cold_never": sum(c is None for c, _ in pairs),
            })
    return out


def handoff_study(groups: list[str], n: int, reference: float, limit: float, variants: list[str], tag: str = "") -> int:
    """Time to within 1% of a cold reference: cold cpsat vs gnn+cpsat hand-off variants."""
    solve(generate("temporal", "small-r2", 1, seed=HELD_OUT_SEED + 1)[0], "gnn")  # load torch off the clock
    rows: list[dict] = []
    for group in groups:
        for p in generate("temporal", group, n, seed=HELD_OUT_SEED):
            ref = solve(p, "cpsat", time_limit=reference, threads=1, seed=0)
            if ref.objective is None:
                print(group, p.name, "reference:", ref.status, file=sys.stderr, flush=True)
                continue
            for v in variants:
                name, *extra = v.split("+")
                opts: dict = {"interleave_search": True} if "interleave" in extra else {}
                if name == "cpsat":
                    r = solve(p, "cpsat", time_limit=limit, threads=1, seed=0, **opts)
                else:
                    if "polish" in extra:  # the local search between the GNN and CP-SAT
                        opts["polish"] = True
                    r = solve(p, "gnn+cpsat", time_limit=limit, threads=1, seed=0, handoff=name, **opts)
                rows.append({"group": group, "instance": p.name, "tasks": len(p.tasks), "variant": v,
                             "status": str(r.status), "makespan": r.objective, "reference": ref.objective,
                             "gnn_makespan": r.metrics.get("gnn_makespan"), "seconds": r.runtime_s,
                             "t_1pct": time_to_target(r, TARGET * ref.objective)})
            print(group, p.name, " ".join(f"{x['variant']}={x['t_1pct']}" for x in rows if x["instance"] == p.name),
                  file=sys.stderr, flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / f"temporal_gnn_handoff_runs{'_' + tag if tag else ''}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["group"])
        w.writeheader()
        w.writerows(rows)
    for group in groups:
        for v in variants:
            ts = [r["t_1pct"] if r["t_1pct"] is not None else float("inf")
                  for r in rows if r["group"] == group and r["variant"] == v]
            if ts:
                print(f"{group} {v}: n={len(ts)} median_t_1pct={statistics.median(ts):.3f} "
                      f"within_{limit:g}s={sum(t <= limit for t in ts)}/{len(ts)}")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="10 instances per group, 10 s reference")
    ap.add_argument("--instances", type=int, default=None, help="instances per group (default 50; quick 10)")
    ap.add_argument("--reference", type=float, default=None, help="reference CP-SAT seconds (60; quick 10)")
    ap.add_argument("--groups", nargs="*", default=GROUPS)
    ap.add_argument("--baselines-only", action="store_true", help="only fill the cache of non-gnn methods")
    ap.add_argument("--tag", default="", help="output suffix (default: _quick in quick mode, none otherwise)")
    ap.add_argument("--skip", nargs="*", default=[], help="methods to leave out (e.g. gnn+cpsat)")
    ap.add_argument("--cache", type=Path, default=ROOT / ".robosched-cache" / "bench-temporal-gnn",
                    help="cache of the non-gnn rows (reference, cpsat@1s, edf, tercio)")
    ap.add_argument("--checkpoint", type=Path, default=None,
                    help="a RoboGNN checkpoint to measure instead of the shipped one (gnn, gnn-greedy, gnn+cpsat)")
    ap.add_argument("--handoff-study", action="store_true", help="cold cpsat vs gnn+cpsat hand-off variants")
    ap.add_argument("--limit", type=float, default=10.0, help="seconds per run in --handoff-study")
    ap.add_argument("--variants", nargs="*", default=["cpsat", "hint", "bound", "cut", "hint-cut"],
                    help="--handoff-study: cpsat or a gnn+cpsat handoff, optionally +interleave and/or +polish")
    args = ap.parse_args(argv)
    if args.handoff_study:
        groups = args.groups if args.groups != GROUPS else ["medium-r5", "large-r5"]
        return handoff_study(groups, args.instances or 8, args.reference or 30.0, args.limit, args.variants, args.tag)
    n = args.instances or (10 if args.quick else 50)
    reference = args.reference or (10.0 if args.quick else 60.0)
    methods = ["gnn", "gnn-greedy"] + [m for m in ("edf", "tercio") if ("temporal", m) in METHODS] + ["cpsat", "gnn+cpsat"]
    methods = [m for m in methods if m not in args.skip]
    if args.baselines_only:
        methods = [m for m in methods if m in BASELINES]
    suffix = f"_{args.tag}" if args.tag else ("_quick" if args.quick else "")
    rows: list[dict] = []
    if "gnn" in methods:  # import torch and load the checkpoint once, off the clock
        solve(generate("temporal", "small-r2", 1, seed=HELD_OUT_SEED + 1)[0], "gnn",
              **({"checkpoint": str(args.checkpoint)} if args.checkpoint else {}))
    for group in args.groups:
        for p in generate("temporal", group, n, seed=HELD_OUT_SEED):
            t0 = time.perf_counter()
            for row in run_instance(p, reference, methods, args.cache, args.checkpoint):
                rows.append({"group": group, **row})
            print(f"{group} {p.name} ({len(p.tasks)} tasks) done in {time.perf_counter() - t0:.1f} s", file=sys.stderr,
                  flush=True)
    if args.baselines_only:
        return 0
    summary_extra = rollout_timing(5 if args.quick else 20, args.checkpoint)
    RESULTS.mkdir(parents=True, exist_ok=True)
    fields = ["group", "instance", "tasks", "robots", "method", "status", "makespan", "normalised", "seconds", "t_1pct"]
    with open(RESULTS / f"temporal_gnn_runs{suffix}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    summary = summarise(rows, reference) + summary_extra
    keys = list(dict.fromkeys(k for r in summary for k in r))
    with open(RESULTS / f"temporal_gnn_summary{suffix}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(summary)
    for r in summary:
        print("  ".join(f"{k}={v}" for k, v in r.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
