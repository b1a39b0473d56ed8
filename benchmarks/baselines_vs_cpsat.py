"""Temporal baselines normalised to CP-SAT's proven optima, from two runs' CSVs.

Joins ``heuristics_temporal.py --seed 2024 --exact-sizes ''`` (every heuristic on the
ScheduleNet presets) with ``temporal_exact.py --methods cpsat --time-limit 60`` (same
seed, so the same instances) and prints, per preset and method: the share solved among
the instances CP-SAT proved feasible, and the mean makespan over CP-SAT's (proven optimal
or best at 60 s) on the instances the method solved.

    .venv/bin/python benchmarks/heuristics_temporal.py --count 20 --seed 2024 --exact-sizes '' --tag heuristics_temporal_seed2024
    .venv/bin/python benchmarks/temporal_exact.py --methods cpsat --count 20 --time-limit 60 --checkpoints 10,60 --threads 1 --skip-00374 --tag temporal_exact_cpsat_full
    .venv/bin/python benchmarks/baselines_vs_cpsat.py
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

RESULTS = Path(__file__).resolve().parent / "results"


def table(heuristics: pd.DataFrame, exact: pd.DataFrame) -> pd.DataFrame:
    ref = exact[exact["status"].isin(["optimal", "feasible"])].set_index("instance")["objective"]
    rows = []
    for (preset, method), runs in heuristics.groupby(["preset", "method"], sort=False):
        feasible = runs[runs["instance"].isin(ref.index)]
        solved = feasible[feasible["status"].isin(["optimal", "feasible"])]
        ratio = solved["makespan"] / ref.loc[solved["instance"]].to_numpy()
        rows.append(
            {
                "preset": preset,
                "method": method,
                "cpsat_feasible": len(feasible),
                "solved": len(solved) / len(feasible) if len(feasible) else float("nan"),
                "normalised_makespan": ratio.mean() if len(ratio) else float("nan"),
                "worst": ratio.max() if len(ratio) else float("nan"),
                "mean_time_s": solved["runtime_s"].mean(),
            }
        )
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--heuristics", default=str(RESULTS / "heuristics_temporal_seed2024_runs.csv"))
    ap.add_argument("--exact", default=str(RESULTS / "temporal_exact_cpsat_full_runs.csv"))
    args = ap.parse_args()
    out = table(pd.read_csv(args.heuristics), pd.read_csv(args.exact))
    text = out.to_markdown(index=False, floatfmt=".3f") if _has_tabulate() else out.to_string(index=False)
    print(text)
    (RESULTS / "baselines_vs_cpsat.md").write_text(text + "\n")
    out.to_csv(RESULTS / "baselines_vs_cpsat.csv", index=False)


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
    except ImportError:
        return False
    return True


if __name__ == "__main__":
    main()
