"""CP-SAT at scale. Cold ``cpsat`` against ``gnn+cpsat`` on temporal instances
beyond ScheduleNet's sizes (presets ``xl-r10``, ``xl-r20``: 200 tasks; ``xxl-r10``,
``xxl-r20``: 500 tasks; the map grows with the task count, see
:mod:`robosched.generators.temporal`).

Why: on ScheduleNet's sizes cold CP-SAT finds good schedules in a second, so a learned
warm start has little room (docs/studies/temporal-gnn.md). The question is whether that still
holds where CP-SAT's search is slow. Both runs: the same limit, ``--threads`` workers,
the same CP-SAT seed, interleaved; the GNN stage of ``gnn+cpsat`` takes at most half of
the limit (``gnn_share``). Clock, measures (time to the first solution, to within 1% and
5% of the best of both runs, primal integral) and outputs: :mod:`handoff_study`.

    nice .venv/bin/python benchmarks/temporal_scale_handoff.py --sets xl-r10,xl-r20 --count 3
    nice .venv/bin/python benchmarks/temporal_scale_handoff.py --sets xxl-r10,xxl-r20 --count 3 --tag xxl
    nice .venv/bin/python benchmarks/temporal_scale_handoff.py --sets xxl-r10 --count 10 --first 3 --tag xxl_b
    .venv/bin/python benchmarks/temporal_scale_handoff.py --replot

Writes ``benchmarks/results/temporal_scale_handoff_{runs,summary}[_TAG].csv`` and ``.png``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse

import torch
from handoff_study import Study, replot, run_study

from robosched.cli.solve import parse_options
from robosched.generators import generate


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=3, help="instances per preset")
    ap.add_argument("--first", type=int, default=0,
                    help="skip the first N of the --count instances (extend an earlier run under a new tag)")
    ap.add_argument("--limit", type=float, default=60.0, help="seconds per run")
    ap.add_argument("--sets", default="xl-r10,xl-r20,xxl-r10,xxl-r20")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seed", type=int, default=777, help="generator seed (unseen in training)")
    ap.add_argument("--solver-seed", type=int, default=0)
    ap.add_argument("--tag", default="")
    ap.add_argument("--replot", action="store_true")
    ap.add_argument("--warm-option", action="append", default=[], metavar="KEY=VALUE",
                    help="an option for gnn+cpsat only, e.g. polish=true (repeatable)")
    ap.add_argument("--option", action="append", default=[], metavar="KEY=VALUE",
                    help="an option for both methods, e.g. lns_share=0 (repeatable)")
    args = ap.parse_args()
    common = parse_options(args.option)
    options = {**common, **parse_options(args.warm_option)}
    sets = [s for s in args.sets.split(",") if s]
    tag = args.tag + (f"{'_' if args.tag else ''}{args.threads}t" if args.threads != 1 else "")
    study = Study("temporal_scale_handoff", "gnn", {s: [] for s in sets}, args.limit, tag, args.solver_seed,
                  title=f"cold CP-SAT vs GNN warm start, {args.threads} thread(s)", threads=args.threads, options=options,
                  cold_options=common,
                  extra=lambda res: {"gnn_backtracks": res.metrics.get("backtracks", "")})
    if args.replot:
        replot(study)
        return
    torch.set_num_threads(1)
    study.problems = {s: generate("temporal", s, args.count, seed=args.seed)[args.first:] for s in sets}
    run_study(study, generate("temporal", "small-r2", 1, seed=1)[0])


if __name__ == "__main__":
    main()
