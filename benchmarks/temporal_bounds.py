"""Item 4's makespan lower bound on the warehouse-scale presets, and its gap to schedules.

Why: at 1,000-10,000 tasks the full model gives a bound late or never, so the scale
results report their gap to :func:`robosched.analysis.temporal_bounds.makespan_lower_bound`;
this script says what that bound is worth: its parts, its time and memory on one instance
per preset, and how far it sits below the generator's witness schedule and the best
schedule of each method asked for (run once each, on the presets given to ``--solve``).

    nice .venv/bin/python benchmarks/temporal_bounds.py --solve t1k-r50 --methods cpsat,gnn+ls --time-limit 60

writes ``benchmarks/results/temporal_bounds.csv`` (``--table`` prints its markdown tables): one row per (preset, schedule), the
schedule being the generator's witness (feasible by construction, not in the file) or a
method's result; ``gap_pct`` is the schedule's makespan over the bound, less 1, in percent;
``method_bound`` is the method's own bound (CP-SAT's on the full model), where it has one.
The bound's memory is tracemalloc's peak (Python and numpy; HiGHS's own is not traced and
is not used when a greedy assignment already meets the rounded mean work).
"""

from __future__ import annotations

import argparse
import csv
import time
import tracemalloc
from pathlib import Path

from robosched.analysis.temporal_bounds import makespan_lower_bound
from robosched.generators import rng_for
from robosched.generators.temporal_scale import SCALE_PRESETS, draw_with_witness
from robosched.solve import solve

RESULTS = Path(__file__).resolve().parent / "results"
FIELDS = ["preset", "instance", "tasks", "robots", "bound", "wait_chains", "proximity_cliques", "workload_lp",
          "bound_s", "bound_peak_mib", "schedule", "status", "makespan", "method_bound", "runtime_s", "gap_pct"]


def gap_pct(makespan: float | None, bound: float) -> str:
    return "" if makespan is None else f"{100 * (makespan / bound - 1):.1f}"


def preset_rows(preset: str, seed: int, methods: list[str], time_limit: float, threads: int) -> list[dict[str, object]]:
    """The bound of ``preset``'s instance 0 under ``seed``, with the witness's row and one row per method."""
    n, r = SCALE_PRESETS[preset]
    problem, witness = draw_with_witness(rng_for(seed, 0), n, r, f"{preset}-0000")  # = generate(..., seed)[0]
    tracemalloc.start()
    t0 = time.perf_counter()
    bound = makespan_lower_bound(problem)
    elapsed = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    base = {"preset": preset, "instance": problem.name, "tasks": n, "robots": r, "bound": bound.value,
            **bound.parts, "bound_s": f"{elapsed:.2f}", "bound_peak_mib": f"{peak:.0f}"}
    made = float(witness.finish.max())
    rows = [{**base, "schedule": "witness", "status": "feasible", "makespan": made, "gap_pct": gap_pct(made, bound.value)}]
    for method in methods:
        res = solve(problem, method, time_limit=time_limit, threads=threads)
        rows.append({**base, "schedule": method, "status": str(res.status), "makespan": res.objective,
                     "method_bound": res.bound, "runtime_s": f"{res.runtime_s:.1f}",
                     "gap_pct": gap_pct(res.objective, bound.value)})
    return rows


def markdown(rows: list[dict[str, str]]) -> str:
    """The study page's two tables (the bound per preset; each schedule's gap) from the CSV's rows."""
    out = ["| preset | tasks x robots | bound | workload LP | wait chains | proximity cliques | time (s) | traced peak (MiB) |",
           "|---|---|---|---|---|---|---|---|"]
    for r in {r["preset"]: r for r in rows}.values():
        parts = " | ".join(f"{float(r[k]):.0f}" for k in ("bound", "workload_lp", "wait_chains", "proximity_cliques"))
        out.append(f"| `{r['preset']}` | {r['tasks']} x {r['robots']} | {parts} | {r['bound_s']} | {r['bound_peak_mib']} |")
    out += ["", "| preset | schedule | status | makespan | gap to the bound | its own bound | runtime (s) |",
            "|---|---|---|---|---|---|---|"]
    for r in rows:
        cells = [f"{float(r[k]):.0f}" if r[k] else "-" for k in ("makespan", "method_bound")]
        gap = f"{r['gap_pct']}%" if r["gap_pct"] else "-"
        out.append(f"| `{r['preset']}` | {r['schedule']} | {r['status']} | {cells[0]} | {gap} | {cells[1]} "
                   f"| {r['runtime_s'] or '-'} |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default=",".join(SCALE_PRESETS))
    ap.add_argument("--solve", default="t1k-r50", help="presets on which the methods run (comma-separated)")
    ap.add_argument("--methods", default="cpsat,gnn+ls")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=RESULTS / "temporal_bounds.csv")
    ap.add_argument("--table", action="store_true", help="print the markdown tables of --out's CSV and stop")
    args = ap.parse_args()
    if args.table:
        with args.out.open() as f:
            print(markdown(list(csv.DictReader(f))))
        return
    solve_on = set(filter(None, args.solve.split(",")))
    methods = [m for m in args.methods.split(",") if m]
    rows = []
    for preset in args.presets.split(","):
        rows += preset_rows(preset, args.seed, methods if preset in solve_on else [], args.time_limit, args.threads)
        for row in rows:
            if row["preset"] == preset:
                print({k: row.get(k, "") for k in ("preset", "bound", "bound_s", "schedule", "makespan", "gap_pct")},
                      flush=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS, restval="")
        writer.writeheader()
        writer.writerows(rows)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
