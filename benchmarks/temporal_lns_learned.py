"""Learning pays, measured fairly: ``dispatch+lns -O steer=true`` (label ``dispatch+lns``:
the learned dispatcher's start, its regrets steering the neighbourhoods) against the same
neighbourhood search ``cpsat-lns`` from the best non-learned start with the engine's
default choice, and ``dispatch+lns -O steer=false`` (label ``dispatch+lns unsteered``: the
learned start alone, the method's default) to say what the steering adds.

Why these three: the start and the steering are the two things the policy brings; the
search, its sub-models and their limits are the same in every run. The non-learned start
is the better of ``priority`` and ``edf`` on each instance (both are run first, 10 s each,
and their makespans are in the CSV). Each instance's runs go in a rotated order
(interleaved, so a change in the shared machine's load falls on each method in turn); every
run gets the same limit and one thread. Measures per run (as ``temporal_lns.py``): final
makespan, gap to ``makespan_lower_bound``, the primal integral over the limit against the
best of all runs on the instance, and the time to within 1% of it; per instance the ratios
learned / baseline (integral) and baseline / learned (time to 1%).

    nice .venv/bin/python benchmarks/temporal_lns_learned.py --presets t1k-r50 t2k-r100 --count 3 --limit 60

Writes ``benchmarks/results/temporal_lns_runs_learned.csv``, ``temporal_lns_summary_learned.csv``
and one anytime plot per preset, ``temporal_lns_learned_PRESET.png``.
"""

from __future__ import annotations

import argparse
import csv
from typing import Any

import numpy as np
from handoff_study import say
from temporal_lns import RESULTS, plot, rows_for, run, table, write

from robosched.generators import generate
from robosched.solve import solve

NAME = "temporal_lns_learned"
#: the file suffix of temporal_lns.py's names (its --table reads them)
SUFFIX = "_learned"
LEARNED, UNSTEERED, BASELINE = "dispatch+lns", "dispatch+lns unsteered", "cpsat-lns"
#: the non-learned starts tried, and the seconds each may take
STARTS, START_LIMIT = ("priority", "edf"), 10.0


def best_start(problem: Any, seed: int) -> tuple[str, dict[str, float | None]]:
    """The non-learned start with the lower makespan (``priority`` on a tie), and each one's."""
    spans = {m: solve(problem, m, time_limit=START_LIMIT, threads=1, seed=seed).objective for m in STARTS}
    ranked = sorted((v, k, m) for k, (m, v) in enumerate(spans.items()) if v is not None)
    return (ranked[0][2] if ranked else STARTS[0]), spans


def warm_up(seed: int) -> None:
    """One short run of each method on a small instance, so that no measured run pays for
    the imports or the dispatcher's compiled kernels."""
    for problem in generate("temporal", "medium", 1, seed):
        for method in ("dispatch+lns", "cpsat-lns", *STARTS):
            solve(problem, method, time_limit=2.0, threads=1, seed=seed)


def ratio(a: Any, b: Any) -> float | None:
    """``a / b`` of two CSV values, ``None`` where either is missing or ``b`` is 0."""
    if a in (None, "") or b in (None, "") or float(b) == 0:
        return None
    return float(a) / float(b)


def summary(rows: list[dict[str, Any]], limit: float) -> list[dict[str, Any]]:
    """Per preset and pair of methods: median ratios of the primal integral and of the time to
    within 1% (a run that never got there counts as the limit, so the ratio is a lower bound)."""
    out = []
    by = {(r["instance"], r["method"]): r for r in rows}
    for preset in sorted({r["preset"] for r in rows}):
        names = sorted({r["instance"] for r in rows if r["preset"] == preset})
        for mine, other in ((LEARNED, BASELINE), (UNSTEERED, BASELINE), (LEARNED, UNSTEERED)):
            pis, t1s, reached = [], [], 0
            for n in names:
                a, b = by.get((n, mine)), by.get((n, other))
                if a is None or b is None:
                    continue
                pi = ratio(a["primal_integral"], b["primal_integral"])
                if pi is not None:
                    pis.append(pi)
                ta = a["t_within_1pct"] if a["t_within_1pct"] is not None else limit
                tb = b["t_within_1pct"] if b["t_within_1pct"] is not None else limit
                reached += a["t_within_1pct"] is not None
                t1 = ratio(tb, ta)
                if t1 is not None:
                    t1s.append(t1)
            out.append({"preset": preset, "method": mine, "against": other, "instances": len(names),
                        "primal_integral_ratio": round(float(np.median(pis)), 3) if pis else None,
                        "within_1pct_speedup": round(float(np.median(t1s)), 3) if t1s else None,
                        "reached_1pct": reached})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", nargs="+", default=["t1k-r50", "t2k-r100"])
    ap.add_argument("--count", type=int, default=3)
    ap.add_argument("--seed", type=int, default=2027, help="generator seed")
    ap.add_argument("--limit", type=float, default=60.0)
    ap.add_argument("--solver-seed", type=int, default=0)
    ap.add_argument("--tag", default="", help="appended to the file names (a run beside the earlier ones)")
    ap.add_argument("--arms", default=f"{LEARNED},{UNSTEERED},{BASELINE}",
                    help="the labels to run, comma-separated (e.g. leave out the steered arm for time)")
    ap.add_argument("--table", action="store_true", help="print the Markdown tables of an earlier run")
    ap.add_argument("--plot", action="store_true", help="draw the plots of an earlier run again")
    args = ap.parse_args()
    suffix = SUFFIX + (f"_{args.tag}" if args.tag else "")
    if args.table:
        table(suffix)
        return
    if args.plot:
        replot(args.limit, suffix)
        return
    RESULTS.mkdir(exist_ok=True)
    warm_up(args.solver_seed)
    rows: list[dict[str, Any]] = []
    turn = 0
    for preset in args.presets:
        for k, problem in enumerate(generate("temporal", preset, args.count, args.seed)):
            start, spans = best_start(problem, args.solver_seed)
            plan = [(LEARNED, "dispatch+lns", {"steer": True}), (UNSTEERED, "dispatch+lns", {"steer": False}),
                    (BASELINE, "cpsat-lns", {"start": start})]
            plan = [arm for arm in plan if arm[0] in args.arms.split(",")]
            plan = plan[turn % len(plan):] + plan[:turn % len(plan)]
            turn += 1
            runs = {}
            for label, method, options in plan:
                say(f"[{preset} {k + 1}/{args.count}] {problem.name} {label} {options} ...")
                runs[label] = run(problem, method, options, args.limit, args.solver_seed)
                say(f"    {runs[label]['result'].status} {runs[label]['result'].objective} "
                    f"in {runs[label]['wall']:.1f} s")
            for row in rows_for(problem.name, runs, args.limit):
                m = runs[row["method"]]["result"].metrics
                rows.append({"preset": preset, **row, "start": m.get("start", ""), "steered": m.get("steered", ""),
                             "runtime_s": round(runs[row["method"]]["result"].runtime_s, 2),
                             **{f"{s}_makespan": spans[s] for s in STARTS}})
            write(RESULTS / f"temporal_lns_runs{suffix}.csv", rows)
    write(RESULTS / f"temporal_lns_summary{suffix}.csv", summary(rows, args.limit))
    plots(rows, args.limit, suffix)
    for r in summary(rows, args.limit):
        print(r)


def plots(rows: list[dict[str, Any]], limit: float, suffix: str = SUFFIX) -> None:
    """One anytime plot per preset, each method in the same place (and colour) in every panel."""
    order = {LEARNED: 0, UNSTEERED: 1, BASELINE: 2}
    for preset in sorted({r["preset"] for r in rows}):
        mine = sorted((r for r in rows if r["preset"] == preset), key=lambda r: (r["instance"], order[r["method"]]))
        plot(mine, limit, RESULTS / f"{NAME}{suffix.removeprefix(SUFFIX)}_{preset}.png",
             title=f"{preset}: dispatch+lns against cpsat-lns from the best list start, 1 thread, {limit:g} s")


def replot(limit: float, suffix: str = SUFFIX) -> None:
    """The plots again from the runs' CSV."""
    with (RESULTS / f"temporal_lns_runs{suffix}.csv").open() as f:
        rows = [{**r, "best_of_all": float(r["best_of_all"])} for r in csv.DictReader(f)]
    plots(rows, limit, suffix)


if __name__ == "__main__":
    main()
