"""Temporal baselines on the ScheduleNet presets: proportion solved and normalised makespan.

Runs EDF, Tercio and the priority rules (and, on ``--exact-sizes``, CP-SAT) on
``--count`` generated instances of each ``{small,medium,large}-r{2,5}`` preset, as the
RoboGNN paper's Fig. 4 (proportion solved, runtime) and Fig. 5 (makespan normalised to
the exact solver's best). The reference of an instance is CP-SAT's best makespan when
CP-SAT ran on that size, else the best makespan any method found on it (marked ``best``).
Normalised means are over the instances that both the method and the reference solved.

    .venv/bin/python benchmarks/heuristics_temporal.py --count 20

writes ``benchmarks/results/heuristics_temporal_runs.csv`` (one row per run),
``..._summary.csv`` and ``..._summary.md``. Everything runs in this one process,
threads=1, so ratios compare like with like.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import time
from pathlib import Path

from robosched.generators import generate
from robosched.solve import solve

RESULTS = Path(__file__).resolve().parent / "results"

METHODS: list[tuple[str, str, dict]] = [
    ("edf", "edf", {}),
    ("edf-finish", "edf", {"key": "finish"}),
    ("tercio", "tercio", {}),
    ("priority-est", "priority", {"rule": "est"}),
    ("priority-edd", "priority", {"rule": "edd"}),
    ("priority-mwkr", "priority", {"rule": "mwkr"}),
]


def run(
    count: int, sizes: list[str], robots: list[int], exact_sizes: set[str], time_limit: float, seed: int
) -> list[dict]:
    rows = []
    for size in sizes:
        for r in robots:
            preset = f"{size}-r{r}"
            methods = list(METHODS)
            if size in exact_sizes:
                methods.append(("cpsat", "cpsat", {}))
            for p in generate("temporal", preset, count, seed=seed):
                for label, method, options in methods:
                    t0 = time.perf_counter()
                    res = solve(p, method, time_limit=time_limit, threads=1, seed=0, **options)
                    rows.append(
                        {
                            "preset": preset,
                            "instance": p.name,
                            "method": label,
                            "status": str(res.status),
                            "makespan": res.objective,
                            "bound": res.bound,
                            "runtime_s": time.perf_counter() - t0,
                        }
                    )
                print(f"{preset} {p.name} done", flush=True)
    return rows


def summarise(rows: list[dict]) -> list[dict]:
    by_instance: dict[tuple[str, str], dict[str, dict]] = {}
    for row in rows:
        by_instance.setdefault((row["preset"], row["instance"]), {})[row["method"]] = row
    ref: dict[tuple[str, str], tuple[float | None, str]] = {}
    for key, runs in by_instance.items():
        if "cpsat" in runs:
            ref[key] = (runs["cpsat"]["makespan"], "cpsat")
        else:
            vals = [r["makespan"] for r in runs.values() if r["makespan"] is not None]
            ref[key] = (min(vals) if vals else None, "best")
    out = []
    presets = sorted(
        {k[0] for k in by_instance}, key=lambda s: (["small", "medium", "large"].index(s.split("-")[0]), s)
    )
    labels = list(dict.fromkeys(r["method"] for r in rows))
    for preset in presets:
        keys = [k for k in by_instance if k[0] == preset]
        for label in labels:
            runs = [by_instance[k][label] for k in keys if label in by_instance[k]]
            if not runs:
                continue
            solved = [r for r in runs if r["makespan"] is not None]
            norm = [r["makespan"] / ref[(preset, r["instance"])][0] for r in solved if ref[(preset, r["instance"])][0]]
            times = [r["runtime_s"] for r in solved]
            out.append(
                {
                    "preset": preset,
                    "method": label,
                    "instances": len(runs),
                    "solved": len(solved) / len(runs),
                    "mean_makespan": statistics.fmean(r["makespan"] for r in solved) if solved else None,
                    "normalised": statistics.fmean(norm) if norm else None,
                    "reference": ref[keys[0]][1],
                    "mean_time_s": statistics.fmean(times) if times else None,
                    "std_time_s": statistics.pstdev(times) if len(times) > 1 else 0.0,
                }
            )
    return out


def markdown(summary: list[dict]) -> str:
    def f(v: float | None, fmt: str) -> str:
        return "-" if v is None else format(v, fmt)

    lines = [
        "| preset | method | n | solved | mean makespan | normalised (ref) | time s (std) |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in summary:
        lines.append(
            f"| {s['preset']} | {s['method']} | {s['instances']} | {s['solved']:.0%} | {f(s['mean_makespan'], '.1f')} "
            f"| {f(s['normalised'], '.3f')} ({s['reference']}) | {f(s['mean_time_s'], '.3f')} ({f(s['std_time_s'], '.3f')}) |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--sizes", default="small,medium,large")
    ap.add_argument("--robots", default="2,5")
    ap.add_argument("--exact-sizes", default="small", help="sizes on which CP-SAT gives the reference ('' for none)")
    ap.add_argument("--time-limit", type=float, default=10.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tag", default="heuristics_temporal", help="output file prefix under benchmarks/results/")
    args = ap.parse_args()
    rows = run(
        args.count,
        args.sizes.split(","),
        [int(r) for r in args.robots.split(",")],
        set(filter(None, args.exact_sizes.split(","))),
        args.time_limit,
        args.seed,
    )
    write(rows, args.tag)


def write_csv(path: Path, rows: list[dict]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def write(rows: list[dict], tag: str) -> None:
    """Save the runs and their summary under ``benchmarks/results/`` and print the table."""
    summary = summarise(rows)
    table = markdown(summary)
    print(table)
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_csv(RESULTS / f"{tag}_runs.csv", rows)
    write_csv(RESULTS / f"{tag}_summary.csv", summary)
    (RESULTS / f"{tag}_summary.md").write_text(table + "\n")


if __name__ == "__main__":
    main()
