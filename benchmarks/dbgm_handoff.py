"""Does the DBGM schedule speed CP-SAT up? Cold ``cpsat`` against ``dbgm+cpsat``.

Why: ``dbgm+cpsat`` hands the DBGM rollout to CP-SAT as a complete hint. The claim to
check is that this gets CP-SAT near its best much sooner than a cold start (target: the
warm run within 1% of the best at least 2x sooner), on the 100-task coalition sets.

How: on each set (``6r-100t``, ``10r-100t``, ``dbgm-table1-6r-100t``,
``dbgm-table1-10r-100t``), N instances (seed 2026), each solved by cold ``cpsat`` and by
``dbgm+cpsat`` with the same limit, one thread, the same CP-SAT seed, interleaved (cold
first on even instances, warm first on odd ones, so load drift hits both alike).

Clock: both runs are timed from the call of ``solve`` on one clock. Every CP-SAT
incumbent is timestamped as it is emitted (a :mod:`robosched.progress` listener), so
model building counts for both; the DBGM point of the warm run is its ``dbgm`` trace
point. The limits differ slightly in what they cover: ``cpsat``'s limit is CP-SAT's own
search (building comes on top); ``dbgm+cpsat``'s covers DBGM, building and search.

Per instance: best = best objective of either run; per run the time to the first
solution, the time to within 1% of best (``(obj - best) / best <= 0.01``; a run that never
gets there is censored at the limit and counted), and the primal integral over
[0, limit]: the integral of ``(obj(t) - best) / max(obj(t), best)``, 1 before the first
solution, in seconds (0 = optimal from t = 0; ``limit`` = nothing found).

    .venv/bin/python benchmarks/dbgm_handoff.py --quick            # 2 per set, 10 s: ~3 min
    nice .venv/bin/python benchmarks/dbgm_handoff.py               # 10 per set, 60 s: ~40 min (table1 sets: ~1 s each)
    nice .venv/bin/python benchmarks/dbgm_handoff.py --count 5     # ~20 min
    .venv/bin/python benchmarks/dbgm_handoff.py --replot           # redraw the PNG from the runs CSV

Writes ``benchmarks/results/dbgm_handoff_runs[_TAG].csv`` (one row per run),
``dbgm_handoff_summary[_TAG].csv`` (per set) and ``dbgm_handoff[_TAG].png`` (the median
primal gap over time per set). ``--tag`` defaults to ``quick`` with ``--quick``.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import csv
import json
import statistics
import sys
import time
from pathlib import Path

import torch

from robosched import progress
from robosched.generators import generate
from robosched.generators.coalition import TABLE_I_SIZES
from robosched.solve import solve
from robosched.validate import validate

RESULTS = Path(__file__).resolve().parent / "results"
SETS = ("6r-100t", "10r-100t", *[s for s in TABLE_I_SIZES if s.endswith("-100t")])
METHODS = ("cpsat", "dbgm+cpsat")
WITHIN = 0.01


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


OPTIONS: dict = {}  # dbgm options for dbgm+cpsat (--samples)


def run_one(problem, method: str, limit: float, seed: int) -> dict:
    """Solve and return the incumbent curve on the caller's clock: [(t, objective)]."""
    points: list[tuple[float, float]] = []
    started = time.strftime("%H:%M:%S")
    t0 = time.perf_counter()

    def listen(p: progress.Progress) -> None:
        if p.objective is not None:
            points.append((time.perf_counter() - t0, float(p.objective)))

    with progress.listening(listen):
        res = solve(problem, method, time_limit=limit, threads=1, seed=seed, **(OPTIONS if method != "cpsat" else {}))
    wall = time.perf_counter() - t0
    load = os.getloadavg()[0]
    curve = []
    for tp in res.trace:
        if tp.stage == "dbgm" and tp.objective is not None:
            curve.append((tp.time, float(tp.objective)))
    curve += points
    curve.sort()
    improving: list[tuple[float, float]] = []
    for t, o in curve:  # keep the improvements only (bound events repeat the incumbent)
        if not improving or o < improving[-1][1] - 1e-9:
            improving.append((t, o))
    curve = improving
    if res.objective is not None and (not curve or res.objective < min(o for _, o in curve) - 1e-9):
        # the result's objective was never emitted (should not happen): count it at the end
        curve.append((wall, float(res.objective)))
    bad = validate(problem, res.schedule) if res.schedule is not None else None
    return {
        "result": res,
        "wall": wall,
        "curve": curve,
        "valid": None if bad is None else not bad,
        "load_1min": load,
        "started": started,
        "dbgm_s": res.metrics.get("dbgm_s"),
        "dbgm_objective": res.metrics.get("dbgm_objective"),
    }


def incumbent(curve: list[tuple[float, float]], t: float) -> float | None:
    best = None
    for tt, o in curve:
        if tt > t:
            break
        best = o if best is None else min(best, o)
    return best


def primal_gap(obj: float | None, best: float) -> float:
    if obj is None:
        return 1.0
    den = max(abs(obj), abs(best))
    return 0.0 if den == 0 else (obj - best) / den


def primal_integral(curve: list[tuple[float, float]], best: float, horizon: float) -> float:
    total, last_t, cur = 0.0, 0.0, None
    for t, o in curve:
        t = min(t, horizon)
        total += primal_gap(cur, best) * (t - last_t)
        last_t = t
        cur = o if cur is None else min(cur, o)
    total += primal_gap(cur, best) * (horizon - last_t)
    return total


def time_to(curve: list[tuple[float, float]], target: float) -> float | None:
    cur = None
    for t, o in curve:
        cur = o if cur is None else min(cur, o)
        if cur <= target + 1e-9:
            return t
    return None


def median(values: list) -> float | None:
    vals = [v for v in values if v is not None]
    return round(statistics.median(vals), 3) if vals else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 instances per set, 10 s limit")
    ap.add_argument("--count", type=int, default=None, help="instances per set (default 10, quick 2)")
    ap.add_argument("--limit", type=float, default=None, help="seconds per run (default 60, quick 10)")
    ap.add_argument("--sets", default=",".join(SETS), help="comma-separated presets")
    ap.add_argument("--seed", type=int, default=2026, help="generator seed")
    ap.add_argument("--solver-seed", type=int, default=0, help="CP-SAT seed (the same for both runs)")
    ap.add_argument("--tag", default=None)
    ap.add_argument("--replot", action="store_true", help="only redraw the PNG from the runs CSV")
    ap.add_argument("--samples", default=None, help="dbgm+cpsat's samples option (default: the method's own)")
    args = ap.parse_args()
    if args.samples is not None:
        OPTIONS["samples"] = int(args.samples) if args.samples.isdigit() else args.samples
    count = args.count if args.count is not None else (2 if args.quick else 10)
    limit = args.limit if args.limit is not None else (10.0 if args.quick else 60.0)
    tag = args.tag if args.tag is not None else ("quick" if args.quick else "")
    sets = [s for s in args.sets.split(",") if s]
    if args.replot:
        replot(tag, limit)
        return
    torch.set_num_threads(1)

    # warm-up: import both methods and load the checkpoint before any clock starts
    warm = generate("coalition", "tiny", 1, seed=1)[0]
    solve(warm, "dbgm+cpsat", time_limit=1, threads=1, seed=0)
    solve(warm, "cpsat", time_limit=1, threads=1, seed=0)

    rows: list[dict] = []
    curves: dict[str, list[dict]] = {s: [] for s in sets}
    problems = {preset: generate("coalition", preset, count, seed=args.seed) for preset in sets}
    for i in range(count):  # sets interleaved: a run stopped early still covers every set
        for preset in sets:
            p = problems[preset][i]
            order = METHODS if i % 2 == 0 else METHODS[::-1]
            runs = {m: run_one(p, m, limit, args.solver_seed) for m in order}
            objs = [o for r in runs.values() for _, o in r["curve"]]
            best = min(objs) if objs else None
            entry = {"instance": p.name, "best": best}
            for m in METHODS:
                r = runs[m]
                res = r["result"]
                first = r["curve"][0][0] if r["curve"] else None
                t1 = time_to(r["curve"], best * (1 + WITHIN)) if best is not None else None
                pi = primal_integral(r["curve"], best, limit) if best is not None else limit
                entry[m] = r["curve"]
                rows.append(
                    {
                        "preset": preset,
                        "instance": p.name,
                        "method": m,
                        "order": order.index(m),
                        "status": str(res.status),
                        "objective": res.objective,
                        "bound": res.bound,
                        "best_of_both": best,
                        "valid": r["valid"],
                        "wall_s": round(r["wall"], 3),
                        "time_first_s": None if first is None else round(first, 3),
                        "first_objective": r["curve"][0][1] if r["curve"] else None,
                        "time_within_1pct_s": None if t1 is None else round(t1, 3),
                        "reached_1pct": t1 is not None,
                        "primal_integral_s": round(pi, 4),
                        "dbgm_s": None if r["dbgm_s"] is None else round(r["dbgm_s"], 4),
                        "dbgm_objective": r["dbgm_objective"],
                        "hint": res.metrics.get("warm_start", ""),
                        "dbgm_rollouts": res.metrics.get("rollouts", ""),
                        "started": r["started"],
                        "load_1min_after": round(r["load_1min"], 2),
                        "curve": json.dumps([(round(t, 3), o) for t, o in r["curve"]]),
                    }
                )
            curves[preset].append(entry)
            c, w = rows[-2:] if rows[-2]["method"] == "cpsat" else rows[-2:][::-1]
            say(
                f"{p.name}: best {best}; cold first {c['time_first_s']} s, 1% {c['time_within_1pct_s']} s, "
                f"PI {c['primal_integral_s']}; warm first {w['time_first_s']} s (dbgm {w['dbgm_objective']}), "
                f"1% {w['time_within_1pct_s']} s, PI {w['primal_integral_s']}"
            )
            write_outputs(rows, curves, sets, limit, tag, final=False)
    write_outputs(rows, curves, sets, limit, tag, final=True)


def summarize(rows: list[dict], sets: list[str], limit: float) -> list[dict]:
    summary = []
    for preset in sets:
        cold = [r for r in rows if r["preset"] == preset and r["method"] == "cpsat"]
        warm = [r for r in rows if r["preset"] == preset and r["method"] == "dbgm+cpsat"]
        if not cold:
            continue

        def censored(rs: list[dict]) -> list[float]:
            return [r["time_within_1pct_s"] if r["reached_1pct"] else limit for r in rs]

        ratios = [c / w for c, w in zip(censored(cold), censored(warm), strict=True) if w > 0]
        mc, mw = median(censored(cold)), median(censored(warm))
        summary.append(
            {
                "preset": preset,
                "instances": len(cold),
                "limit_s": limit,
                "cold_first_s": median([r["time_first_s"] for r in cold]),
                "warm_first_s": median([r["time_first_s"] for r in warm]),
                "cold_1pct_s": mc,
                "warm_1pct_s": mw,
                "cold_reached_1pct": sum(r["reached_1pct"] for r in cold),
                "warm_reached_1pct": sum(r["reached_1pct"] for r in warm),
                "ratio_of_medians_cold_over_warm": round(mc / mw, 2) if mc and mw else None,
                "median_ratio_cold_over_warm": median(ratios),
                "warm_2x_sooner": sum(x >= 2 for x in ratios),
                "cold_primal_integral_s": median([r["primal_integral_s"] for r in cold]),
                "warm_primal_integral_s": median([r["primal_integral_s"] for r in warm]),
                "cold_mean_primal_integral_s": round(statistics.fmean(r["primal_integral_s"] for r in cold), 3),
                "warm_mean_primal_integral_s": round(statistics.fmean(r["primal_integral_s"] for r in warm), 3),
                "dbgm_gap_to_best_pct": median(
                    [
                        100 * (r["dbgm_objective"] - r["best_of_both"]) / r["best_of_both"]
                        for r in warm
                        if r["dbgm_objective"] is not None and r["best_of_both"]
                    ]
                ),
                "median_dbgm_s": median([r["dbgm_s"] for r in warm]),
                "all_valid": all(r["valid"] for r in cold + warm),
                "warm_better_final": sum(
                    (w["objective"] or 1e18) < (c["objective"] or 1e18) - 1e-9 for c, w in zip(cold, warm, strict=True)
                ),
                "cold_better_final": sum(
                    (c["objective"] or 1e18) < (w["objective"] or 1e18) - 1e-9 for c, w in zip(cold, warm, strict=True)
                ),
            }
        )
    return summary


def write_outputs(rows: list[dict], curves: dict, sets: list[str], limit: float, tag: str, final: bool) -> None:
    """CSVs and the plot (rewritten after every instance, so a stopped run keeps its rows)."""
    summary = summarize(rows, sets, limit)
    RESULTS.mkdir(exist_ok=True)
    suffix = f"_{tag}" if tag else ""
    for name, data in ((f"dbgm_handoff_runs{suffix}.csv", rows), (f"dbgm_handoff_summary{suffix}.csv", summary)):
        with (RESULTS / name).open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(data[0]))
            w.writeheader()
            w.writerows(data)
        if final:
            say(f"wrote {RESULTS / name}")
    plot(curves, limit, RESULTS / f"dbgm_handoff{suffix}.png", final)
    if not final:
        return
    for s in summary:
        print(
            f"{s['preset']:>22} n={s['instances']}: first {s['cold_first_s']} vs {s['warm_first_s']} s; "
            f"1% {s['cold_1pct_s']} vs {s['warm_1pct_s']} s (ratio {s['ratio_of_medians_cold_over_warm']}, "
            f"median per-instance {s['median_ratio_cold_over_warm']}, 2x on {s['warm_2x_sooner']}); "
            f"PI {s['cold_primal_integral_s']} vs {s['warm_primal_integral_s']} s; "
            f"dbgm +{s['dbgm_gap_to_best_pct']}% in {s['median_dbgm_s']} s; valid {s['all_valid']}"
        )


def replot(tag: str, limit: float) -> None:
    suffix = f"_{tag}" if tag else ""
    curves: dict[str, list[dict]] = {}
    entries: dict[str, dict] = {}
    with (RESULTS / f"dbgm_handoff_runs{suffix}.csv").open() as f:
        for r in csv.DictReader(f):
            e = entries.get(r["instance"])
            if e is None:
                best = float(r["best_of_both"]) if r["best_of_both"] else None
                e = entries[r["instance"]] = {"instance": r["instance"], "best": best}
                curves.setdefault(r["preset"], []).append(e)
            e[r["method"]] = [tuple(x) for x in json.loads(r["curve"])]
    plot(curves, limit, RESULTS / f"dbgm_handoff{suffix}.png")


def plot(curves: dict[str, list[dict]], limit: float, path: Path, final: bool = True) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, len(curves), figsize=(4 * len(curves), 3.6), squeeze=False)
    grid = np.geomspace(0.01, limit, 200)
    for ax, (preset, entries) in zip(axes[0], curves.items(), strict=True):
        for m, style in zip(METHODS, ("-", "--"), strict=True):
            gaps = [[primal_gap(incumbent(e[m], t), e["best"]) for t in grid] for e in entries if e["best"]]
            if gaps:
                ax.plot(grid, np.median(gaps, axis=0), style, label=m)
        ax.axhline(WITHIN, color="grey", lw=0.6, ls=":")
        ax.set(xscale="log", yscale="symlog", xlabel="seconds", title=f"{preset} (n={len(entries)})")
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.set_ylim(0, 1.1)
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    axes[0][0].set_ylabel("median primal gap to best")
    fig.suptitle("cold CP-SAT vs DBGM hint, 1 thread")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    if final:
        say(f"wrote {path}")


if __name__ == "__main__":
    main()
