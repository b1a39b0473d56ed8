"""The CP-SAT neighbourhood search at warehouse scale: ``cpsat-lns`` against the full model
(``cpsat``) on ``t1k-r50`` instances, and ``workers=2`` against one worker.

Why: at 1,000 tasks x 50 robots the full model needs most of a minute for a first
schedule; ``cpsat-lns`` starts from a list schedule in about a second and improves it by
sub-models. Every run gets the same limit and one CP-SAT thread (``workers=2`` runs two
sub-models at once, in two processes). Measures per run: the first schedule's time, the
final makespan and its gap to ``makespan_lower_bound``, the primal integral over the limit
(the primal gap to the best of all runs on the instance, integrated over seconds; 1 before
a first schedule) and the time to within 1% of that best. The speed-up of two workers is
the ratio of their sub-models per second, measured in the same run of the script.

    nice .venv/bin/python benchmarks/temporal_lns.py --count 3 --limit 60
    .venv/bin/python benchmarks/temporal_lns.py --table

Writes ``benchmarks/results/temporal_lns_runs[_TAG].csv`` (one row per run, with its
curve), ``temporal_lns_summary[_TAG].csv`` and ``temporal_lns[_TAG].png`` (the anytime plot).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np
from handoff_study import WITHIN, incumbent, primal_gap, primal_integral, say, time_to

from robosched import progress
from robosched.generators import generate
from robosched.solve import solve
from robosched.validate import validate

RESULTS = Path(__file__).resolve().parent / "results"
#: (label, method, options)
RUNS = (("cpsat", "cpsat", {}), ("cpsat-lns", "cpsat-lns", {}), ("cpsat-lns w2", "cpsat-lns", {"workers": 2}))


def run(problem: Any, method: str, options: dict[str, Any], limit: float, seed: int) -> dict[str, Any]:
    """One solve; its incumbent curve on this clock (CP-SAT's through the progress events,
    the search's from its trace, which is on the method's clock)."""
    points: list[tuple[float, float]] = []
    t0 = time.perf_counter()

    def listen(p: progress.Progress) -> None:
        if p.objective is not None and p.source == "cpsat":
            points.append((time.perf_counter() - t0, float(p.objective)))

    with progress.listening(listen):
        res = solve(problem, method, time_limit=limit, threads=1, seed=seed, **options)
    wall = time.perf_counter() - t0
    if method != "cpsat":
        points = [(tp.time, float(tp.objective)) for tp in res.trace if tp.objective is not None]
    curve: list[tuple[float, float]] = []
    for t, o in sorted(points):
        if not curve or o < curve[-1][1] - 1e-9:
            curve.append((t, o))
    bad = validate(problem, res.schedule) if res.schedule is not None else None
    return {"result": res, "wall": wall, "curve": curve, "valid": None if bad is None else not bad,
            "load_1min": os.getloadavg()[0]}


def _round(x: float | None) -> float | None:
    return None if x is None else round(x, 2)


def _cell(text: str) -> str:
    """A CSV value for a table: a number to two decimals, nothing as a dash."""
    if not text:
        return "-"
    try:
        return f"{float(text):.2f}".rstrip("0").rstrip(".")
    except ValueError:
        return text


def rows_for(name: str, runs: dict[str, dict[str, Any]], limit: float) -> list[dict[str, Any]]:
    """The CSV rows of one instance's runs, against the best of them."""
    finals = [r["result"].objective for r in runs.values() if r["result"].objective is not None]
    best = min(finals) if finals else None
    rows = []
    for label, r in runs.items():
        res = r["result"]
        m = res.metrics
        rows.append({
            "instance": name, "method": label, "status": str(res.status), "objective": res.objective,
            "bound": res.bound, "gap_to_bound": None if res.gap is None else round(res.gap, 4),
            "best_of_all": best, "first_s": round(r["curve"][0][0], 2) if r["curve"] else None,
            "primal_integral": None if best is None else round(primal_integral(r["curve"], best, limit), 3),
            "t_within_1pct": _round(None if best is None else time_to(r["curve"], best * (1 + WITHIN))),
            "wall_s": round(r["wall"], 2), "valid": r["valid"], "start_makespan": m.get("start_makespan", ""),
            "rounds": m.get("lns_rounds", ""), "rounds_per_s": round(m["lns_rounds"] / m["lns_s"], 2)
            if m.get("lns_s") else "", "conflicts": m.get("lns_conflicts", ""), "load_1min": round(r["load_1min"], 2),
            "curve": json.dumps([[round(t, 3), o] for t, o in r["curve"]]),
        })
    return rows


def summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Medians per method, and the two-worker ratios per instance in this run."""
    out = []
    for label, _, _ in RUNS:
        mine = [r for r in rows if r["method"] == label]

        def med(key: str, mine: list[dict[str, Any]] = mine) -> float | None:
            vals = [float(r[key]) for r in mine if r[key] not in (None, "")]
            return round(float(np.median(vals)), 3) if vals else None

        out.append({"method": label, "runs": len(mine), "objective": med("objective"), "gap_to_bound": med("gap_to_bound"),
                    "first_s": med("first_s"), "primal_integral": med("primal_integral"),
                    "t_within_1pct": med("t_within_1pct"), "rounds_per_s": med("rounds_per_s")})
    by = {(r["instance"], r["method"]): r for r in rows}
    ratios = [float(by[i, "cpsat-lns w2"]["rounds_per_s"]) / float(by[i, "cpsat-lns"]["rounds_per_s"])
              for i in {r["instance"] for r in rows}
              if by.get((i, "cpsat-lns w2"), {}).get("rounds_per_s") and by.get((i, "cpsat-lns"), {}).get("rounds_per_s")]
    out.append({"method": "w2 / w1 sub-models per second", "runs": len(ratios),
                "objective": round(float(np.median(ratios)), 3) if ratios else None})
    return out


def plot(rows: list[dict[str, Any]], limit: float, path: Path, title: str | None = None) -> None:
    """The primal gap to the best of all runs over time, one panel per instance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = sorted({r["instance"] for r in rows})
    fig, axes = plt.subplots(1, len(names), figsize=(4 * len(names), 3.4), squeeze=False)
    grid = np.geomspace(0.1, limit, 200)
    for ax, name in zip(axes[0], names, strict=True):
        for r in (r for r in rows if r["instance"] == name):
            curve = [tuple(x) for x in json.loads(r["curve"])]
            ax.plot(grid, [primal_gap(incumbent(curve, t), r["best_of_all"]) for t in grid], label=r["method"])
        ax.axhline(WITHIN, color="grey", lw=0.6, ls=":")
        ax.set(xscale="log", xlabel="seconds", title=name, ylim=(0, 1.05))
        ax.set_yscale("symlog", linthresh=1e-2)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("primal gap to the best of all runs")
    fig.suptitle(title or f"cpsat-lns against the full model, 1 CP-SAT thread, {limit:g} s")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write(path: Path, rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    say(f"wrote {path}")


def table(suffix: str) -> None:
    """Print the study page's tables (Markdown) from the CSVs."""
    with (RESULTS / f"temporal_lns_runs{suffix}.csv").open() as f:
        rows = list(csv.DictReader(f))
    cols = ("instance", "method", "status", "objective", "bound", "gap_to_bound", "first_s", "primal_integral",
            "t_within_1pct", "rounds_per_s", "conflicts", "load_1min")
    print("| " + " | ".join(cols) + " |\n|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(_cell(r[c]) for c in cols) + " |")
    with (RESULTS / f"temporal_lns_summary{suffix}.csv").open() as f:
        rows = list(csv.DictReader(f))
    cols = tuple(rows[0])
    print("\n| " + " | ".join(cols) + " |\n|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join(_cell(r[c]) for c in cols) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="t1k-r50")
    ap.add_argument("--count", type=int, default=3)
    ap.add_argument("--seed", type=int, default=2027, help="generator seed")
    ap.add_argument("--limit", type=float, default=60.0)
    ap.add_argument("--solver-seed", type=int, default=0)
    ap.add_argument("--tag", default="")
    ap.add_argument("--table", action="store_true", help="print the Markdown tables of an earlier run")
    args = ap.parse_args()
    suffix = f"_{args.tag}" if args.tag else ""
    if args.table:
        table(suffix)
        return
    RESULTS.mkdir(exist_ok=True)
    rows: list[dict[str, Any]] = []
    for k, problem in enumerate(generate("temporal", args.preset, args.count, args.seed)):
        runs = {}
        for label, method, options in RUNS:
            say(f"[{k + 1}/{args.count}] {problem.name} {label} ...")
            runs[label] = run(problem, method, options, args.limit, args.solver_seed)
            say(f"    {runs[label]['result'].status} {runs[label]['result'].objective} in {runs[label]['wall']:.1f} s")
        rows += rows_for(problem.name, runs, args.limit)
        write(RESULTS / f"temporal_lns_runs{suffix}.csv", rows)
    write(RESULTS / f"temporal_lns_summary{suffix}.csv", summary(rows))
    plot(rows, args.limit, RESULTS / f"temporal_lns{suffix}.png")
    for r in summary(rows):
        print(r)


if __name__ == "__main__":
    main()
