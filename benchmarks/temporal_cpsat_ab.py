"""Cold ``cpsat`` against itself with other CP-SAT options: A/B on the same instances and clock.

Why: a default CP-SAT parameter of robosched's temporal model (``cp_model_probing_level``
from 150 tasks, see :func:`robosched.formulations.cpsat.temporal.probing_costs_more`) is
chosen by measurement, and the measurement should be one command. Each instance is
solved with option set A, then B, one after the other (interleaved, so a load change hits
both); the measures are those of the hand-off studies (:mod:`handoff_study`): the first
schedule, the time to within 1% of the best of both runs, the primal integral over the
limit, the final makespan, bound and status.

    nice .venv/bin/python benchmarks/temporal_cpsat_ab.py --preset xl-r20 --count 5 \\
        --a '{"cp_model_probing_level": 2}' --b '{"cp_model_probing_level": 0}' --tag probing_xl-r20
    .venv/bin/python benchmarks/temporal_cpsat_ab.py --summary probing_xl-r20 probing_xxl-r20

Writes ``benchmarks/results/temporal_cpsat_ab_<tag>.csv`` (one row per instance and arm);
``--summary`` prints one markdown row per file: medians of the per-instance measures and
counts of proofs and better finals.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import json
from pathlib import Path

import pandas as pd
from handoff_study import RESULTS, Study, primal_integral, run_one, say, time_to

from robosched.generators import generate


def measure(
    preset: str, count: int, seed: int, threads: int, limit: float, arms: dict[str, dict], out: Path, first: int = 0,
) -> None:
    """Solve every instance (from the ``first``-th of ``count``) with each arm's options, in
    turn; rewrite ``out`` after each instance."""
    studies = {k: Study("ab", "gnn", {}, limit, threads=threads, cold_options=o) for k, o in arms.items()}
    rows: list[dict] = []
    for p in generate("temporal", preset, count, seed=seed)[first:]:
        runs = {k: run_one(p, "cpsat", s) for k, s in studies.items()}
        found = [r["result"].objective for r in runs.values() if r["result"].objective is not None]
        best = min(found) if found else None  # None: no schedule in either arm (infeasible, or none in time)
        for arm, r in runs.items():
            res, curve = r["result"], r["curve"]
            rows.append({
                "preset": preset, "instance": p.name, "arm": arm, "options": json.dumps(arms[arm]),
                "threads": threads, "limit_s": limit, "status": res.status.value, "objective": res.objective, "bound": res.bound,
                "best_of_both": best, "valid": r["valid"], "wall_s": round(r["wall"], 3),
                "time_first_s": round(curve[0][0], 3) if curve else None,
                "first_objective": curve[0][1] if curve else None,
                "time_within_1pct_s": time_to(curve, best * 1.01) if best is not None else None,
                "primal_integral_s": round(primal_integral(curve, best, limit), 4) if best is not None else None,
                "load_1min": r["load_1min"],
            })
            say(f"{p.name} {arm}: {res.status.value} {res.objective} / {res.bound}; first {rows[-1]['time_first_s']} s "
                f"({rows[-1]['first_objective']}), PI {rows[-1]['primal_integral_s']}")
        pd.DataFrame(rows).to_csv(out, index=False)
    say(f"wrote {out}")


def seconds(x: float, digits: int = 1) -> str:
    """A median time, or "never" where no instance got there."""
    return "never" if pd.isna(x) else f"{x:.{digits}f} s"


def summary_row(d: pd.DataFrame) -> str:
    """One markdown row: per-instance medians, B's PI over A's, proofs and better finals."""
    a, b = (d[d.arm == k].set_index("instance") for k in ("A", "B"))
    both = a.index.intersection(b.index)
    both = both[a.loc[both].best_of_both.notna()]  # the instances with a schedule in either arm
    a, b = a.loc[both], b.loc[both]
    ratio = (b.primal_integral_s / a.primal_integral_s).median()
    better = (b.objective < a.objective) | (b.objective.notna() & a.objective.isna())
    worse = (b.objective > a.objective) | (a.objective.notna() & b.objective.isna())
    return (
        f"| {', '.join(sorted(set(d.preset)))}, {d.limit_s.iloc[0]:g} s, {int(d.threads.iloc[0])} thread(s) "
        f"| {len(both)} ({int(a.objective.notna().sum())} / {int(b.objective.notna().sum())}) "
        f"| {seconds(a.time_first_s.median(), 2)} / {seconds(b.time_first_s.median(), 2)} "
        f"| {seconds(a.time_within_1pct_s.median())} / {seconds(b.time_within_1pct_s.median())} "
        f"({int(a.time_within_1pct_s.notna().sum())} / {int(b.time_within_1pct_s.notna().sum())} reached) "
        f"| {a.primal_integral_s.median():.2f} / {b.primal_integral_s.median():.2f} s ({ratio:.2f}x) "
        f"| {int((a.status == 'optimal').sum())} / {int((b.status == 'optimal').sum())} "
        f"| {a.wall_s.median():.1f} / {b.wall_s.median():.1f} s "
        f"| {int(better.sum())} / {int(worse.sum())} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="xl-r10")
    ap.add_argument("--count", type=int, default=5)
    ap.add_argument("--first", type=int, default=0, help="skip the first instances (extend an earlier run)")
    ap.add_argument("--seed", type=int, default=777, help="generator seed (that of temporal_scale_handoff.py)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--limit", type=float, default=60.0)
    ap.add_argument("--a", default='{"cp_model_probing_level": 2}', help="arm A's options, JSON (2: CP-SAT's own default)")
    ap.add_argument("--b", default='{"cp_model_probing_level": 0}', help="arm B's options, JSON")
    ap.add_argument("--tag", default="")
    ap.add_argument("--summary", nargs="*", metavar="TAG",
                    help="print the table rows of saved runs and stop (TAG+TAG: one row of both files)")
    args = ap.parse_args()
    if args.summary is not None:
        print("| preset, limit, threads | instances (with a schedule A / B) | first A / B (median) | within 1% A / B | primal integral A / B (median of B/A) "
              "| proven A / B | run ended A / B (median; before the limit once proven) | finals B better / worse |")
        print("|---|---|---|---|---|---|---|---|")
        for tag in args.summary:
            print(summary_row(pd.concat([pd.read_csv(RESULTS / f"temporal_cpsat_ab_{t}.csv") for t in tag.split("+")])))
        return
    out = RESULTS / f"temporal_cpsat_ab_{args.tag or args.preset}.csv"
    measure(args.preset, args.count, args.seed, args.threads, args.limit,
            {"A": json.loads(args.a), "B": json.loads(args.b)}, out, args.first)


if __name__ == "__main__":
    main()
