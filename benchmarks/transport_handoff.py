"""Does the DQN schedule speed CP-SAT up? Cold ``cpsat`` against ``dqn+cpsat`` on transport cells.

Why: ``dqn+cpsat`` hands the DQN's greedy schedule (about 15 ms) to CP-SAT as a complete
hint. The target: within 1% of the best at least 2x sooner than cold CP-SAT on
arbitrary cells. The IFAC cells are where CP-SAT is weak: blocking, buffers, two robots
in shared zones, and a horizon of a serial schedule, so a cold start often sits far
above the optimum for seconds (ifac-fixed: 1495 at 3 s against the DQN's 13 ms ~600).

``--policy hopnet``: the size-agnostic hop policy (``hopnet+cpsat``) instead, which also
runs on Taillard's shops (``--sets taillard-50x20``: the group's first ``--count``) and
the large cells (``cell-50j``).

How: ``--count`` unseen ``ifac-random`` cells (seed 777, never trained on: training used
seeds 0 and 1000) and, with ``--sets ifac-random,bilge-ulusoy``, the first ``--count``
Bilge-Ulusoy instances (no return trip) too; each solved by cold ``cpsat`` and by
``dqn+cpsat`` with the same limit, one thread, the same CP-SAT seed, interleaved. Clock,
measures and outputs: :mod:`handoff_study`.

    .venv/bin/python benchmarks/transport_handoff.py --quick       # 3 cells, 10 s: ~1 min
    nice .venv/bin/python benchmarks/transport_handoff.py          # 10 cells, 60 s: ~20 min
    nice .venv/bin/python benchmarks/transport_handoff.py --policy hopnet \
        --sets taillard-50x20,taillard-100x20,cell-50j --count 2 --limit 300 --tag hopnet300
    .venv/bin/python benchmarks/transport_handoff.py --replot

Writes ``benchmarks/results/transport_handoff_{runs,summary}[_TAG].csv`` and
``transport_handoff[_TAG].png``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
from pathlib import Path

import torch
from handoff_study import Study, replot, run_study

from robosched.generators import generate

BU_FILE = Path(__file__).resolve().parents[1] / ".." / "shared" / "benchmarks" / "bilge-ulusoy" / "jobsets_and_layouts.txt"


TAILLARD = Path(__file__).resolve().parents[1] / "instances" / "transport" / "taillard"


def problems(preset: str, count: int, seed: int) -> list:
    if preset.startswith("taillard-"):  # taillard-50x20: the group's first COUNT instances
        import csv

        from robosched.importers.jssp import read_jssp

        size = preset.removeprefix("taillard-")
        with (TAILLARD / "bounds.csv").open() as f:
            names = [r["instance"] for r in csv.DictReader(f) if r["size"] == size]
        return [read_jssp(TAILLARD / f"{n}.txt") for n in names[:count]]
    if preset == "bilge-ulusoy":
        from robosched.importers.bilge_ulusoy import instance_names, read_bilge_ulusoy

        return [read_bilge_ulusoy(BU_FILE, n) for n in instance_names(BU_FILE)[:count]]
    return generate("transport", preset, count, seed=seed)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="3 instances per set, 10 s limit")
    ap.add_argument("--count", type=int, default=None, help="instances per set (default 10, quick 3)")
    ap.add_argument("--limit", type=float, default=None, help="seconds per run (default 60, quick 10)")
    ap.add_argument("--sets", default="ifac-random",
                    help="comma-separated: transport presets, bilge-ulusoy and/or taillard-NxM (e.g. taillard-50x20)")
    ap.add_argument("--policy", default="dqn", choices=("dqn", "hopnet"), help="the learned stage (POLICY+cpsat)")
    ap.add_argument("--seed", type=int, default=777, help="generator seed (unseen in training)")
    ap.add_argument("--solver-seed", type=int, default=0, help="CP-SAT seed (the same for both runs)")
    ap.add_argument("--skip", type=int, default=0,
                    help="leave out each set's first SKIP instances (another run's; with --count: the next ones)")
    ap.add_argument("--tag", default=None)
    ap.add_argument("--replot", action="store_true", help="only redraw the PNG from the runs CSV")
    args = ap.parse_args()
    count = args.count if args.count is not None else (3 if args.quick else 10)
    limit = args.limit if args.limit is not None else (10.0 if args.quick else 60.0)
    tag = args.tag if args.tag is not None else ("quick" if args.quick else "")
    sets = [s for s in args.sets.split(",") if s]
    study = Study(
        "transport_handoff", args.policy, {s: [] for s in sets}, limit, tag, args.solver_seed,
        title=f"cold CP-SAT vs {args.policy} hint, 1 thread",
        extra=lambda res: {"hint": res.metrics.get("hint", ""), "buffers": res.metrics.get("buffers", "")},
    )
    if args.replot:
        replot(study)
        return
    torch.set_num_threads(1)
    study.problems = {s: problems(s, args.skip + count, args.seed)[args.skip:] for s in sets}
    run_study(study, generate("transport", "tiny", 1, seed=1)[0])


if __name__ == "__main__":
    main()
