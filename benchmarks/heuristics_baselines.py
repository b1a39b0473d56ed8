"""Coalition and transport baselines against CP-SAT: proportion solved, objective ratio.

For each (kind, preset) it runs every heuristic of the kind and CP-SAT (``--time-limit``,
threads=1) on ``--count`` generated instances, and prints the mean objective of each
method normalised to CP-SAT's best objective on the same instance (over instances both
solved), with the share of instances CP-SAT proved optimal. Coalition adds the DBGM
metrics MS, RC and IR. One process, so ratios compare like with like.

    .venv/bin/python benchmarks/heuristics_baselines.py --count 5

prints a Markdown table and saves it as ``benchmarks/results/heuristics_baselines.md``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from robosched.generators import generate
from robosched.solve import solve

RESULTS = Path(__file__).resolve().parent / "results"

CASES: dict[str, list[tuple[str, str, dict]]] = {
    "coalition": [
        ("rand", "rand", {}),
        ("grp", "grp", {}),
        ("priority-cp", "priority", {"rule": "cp"}),
    ],
    "transport": [
        ("fifo", "fifo", {}),
        ("priority-mwkr", "priority", {"rule": "mwkr"}),
        ("priority-spt", "priority", {"rule": "spt"}),
    ],
}
PRESETS = {"coalition": ["6r-18t", "failure"], "transport": ["tiny", "ifac-random"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=10)
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    lines = [
        "| kind | preset | method | solved | mean objective | / cpsat | MS | RC | IR | time s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    print("\n".join(lines), flush=True)
    for kind, methods in CASES.items():
        for preset in PRESETS[kind]:
            problems = generate(kind, preset, args.count, seed=args.seed)
            runs: dict[str, list] = {label: [] for label, _, _ in methods}
            runs["cpsat"] = []
            for p in problems:
                for label, method, options in [*methods, ("cpsat", "cpsat", {})]:
                    t0 = time.perf_counter()
                    r = solve(p, method, time_limit=args.time_limit, threads=1, **options)
                    runs[label].append((r, time.perf_counter() - t0))
            ref = [r.objective for r, _ in runs["cpsat"]]
            optimal = sum(str(r.status) == "optimal" for r, _ in runs["cpsat"])
            for label, items in runs.items():
                solved = [(i, r, dt) for i, (r, dt) in enumerate(items) if r.objective is not None]
                ratios = [r.objective / ref[i] for i, r, _ in solved if ref[i]]

                def mean(key: str, rows: list = solved) -> str:
                    vals = [r.metrics[key] for _, r, _ in rows if key in r.metrics]
                    return f"{statistics.fmean(vals):.2f}" if vals else "-"

                obj = f"{statistics.fmean(r.objective for _, r, _ in solved):.1f}" if solved else "-"
                ratio = f"{statistics.fmean(ratios):.3f}" if ratios else "-"
                extra = (
                    f"{mean('makespan')} | {mean('resource_cost')} | {mean('idle_rate')}"
                    if kind == "coalition"
                    else "- | - | -"
                )
                note = f" ({optimal}/{len(items)} optimal)" if label == "cpsat" else ""
                t = statistics.fmean(dt for _, _, dt in solved) if solved else 0.0
                lines.append(
                    f"| {kind} | {preset} | {label}{note} | {len(solved)}/{len(items)} | {obj} | {ratio} | {extra} | {t:.3f} |"
                )
                print(lines[-1], flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / "heuristics_baselines.md").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
