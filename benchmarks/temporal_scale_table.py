"""The per-preset tables of docs/studies/temporal-scale.md, from ``temporal_scale_handoff.py`` runs.

Why a script: the hand-off study's own summary gives ratios of medians; the page's
tables give the median of the per-instance ratios, how many instances meet the target
(warm at most 0.5x cold's primal integral), proofs, finals and first schedules, which a
reader should be able to recompute from the saved runs.

    .venv/bin/python benchmarks/temporal_scale_table.py xl-r10_refresh4_bound xxl-r10_refresh4_bound

Each argument is a tag (``benchmarks/results/temporal_scale_handoff_runs_<tag>.csv``) or
a CSV path, or several joined by ``+`` for one table of their runs together (a run and
its extension with ``--first``); a file with several presets gives one row per preset. "3x sooner" counts the
instances where the warm run was within 1% of the best in at most a third of cold's
time, or got there while cold never did (in brackets).
"""

from __future__ import annotations

import sys
from pathlib import Path

import pandas as pd

RESULTS = Path(__file__).resolve().parent / "results"


def row(d: pd.DataFrame) -> str:
    """One markdown table row for the runs ``d`` (one preset)."""
    cold = d[d.method == "cpsat"].set_index("instance")
    warm = d[d.method == "gnn+cpsat"].set_index("instance")
    both = cold.index.intersection(warm.index)
    cold, warm = cold.loc[both], warm.loc[both]
    ratio = warm.primal_integral_s / cold.primal_integral_s
    t_cold = cold.time_within_1pct_s.fillna(float("inf"))
    t_warm = warm.time_within_1pct_s.fillna(float("inf"))
    sooner = warm.reached_1pct & (3 * t_warm <= t_cold)
    never = sooner & ~cold.reached_1pct
    gnn_gap = 100 * (warm.first_objective / warm.best_of_both - 1).mean()
    preset = ", ".join(sorted(set(d.preset)))
    n = len(both)
    return (
        f"| {preset} | {ratio.median():.2f} ({int((ratio <= 0.5).sum())} of {n}) "
        f"| {cold.primal_integral_s.median():.2f} / {warm.primal_integral_s.median():.2f} s "
        f"| {int(cold.reached_1pct.sum())} / {int(warm.reached_1pct.sum())}; {int(sooner.sum())} ({int(never.sum())}) "
        f"| {int((cold.status == 'optimal').sum())} / {int((warm.status == 'optimal').sum())} "
        f"| {int((warm.objective < cold.objective).sum())} / {int((warm.objective > cold.objective).sum())} "
        f"| {cold.time_first_s.median():.2f} s; {warm.time_first_s.median():.2f} s, +{gnn_gap:.1f}% |"
    )


def main(args: list[str]) -> None:
    print("| preset | warm / cold PI, median (at most 0.5) | median PI cold / warm | within 1% reached cold / warm; "
          "3x sooner | proven cold / warm | finals warm better / worse | first: cold; GNN (median s, mean % above the best) |")
    print("|---|---|---|---|---|---|---|")
    for a in args:
        runs = pd.concat([pd.read_csv(Path(part) if part.endswith(".csv") else
                                      RESULTS / f"temporal_scale_handoff_runs_{part}.csv") for part in a.split("+")])
        for preset in dict.fromkeys(runs.preset):  # one row per preset, in the file's order
            print(row(runs[runs.preset == preset]))


if __name__ == "__main__":
    main(sys.argv[1:])
