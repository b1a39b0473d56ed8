"""The engine of the hand-off studies: does a learned policy's schedule speed CP-SAT up?

Why one engine: ``dbgm_handoff.py`` (coalition) and ``transport_handoff.py`` (transport)
ask the same question of different kinds: cold ``cpsat`` against ``POLICY+cpsat`` on the
same instances, the same limit, one thread and the same CP-SAT seed, interleaved (cold
first on even instances, warm first on odd ones, so load drift hits both alike). The
scripts differ only in their instances and the policy's name.

Clock: both runs are timed from the call of ``solve`` on one clock. Every CP-SAT
incumbent is timestamped as it is emitted (a :mod:`robosched.progress` listener), so
model building counts for both (only the main model's incumbents, source ``cpsat``: a
sub-solve's objective, such as the transport relaxation's, is a bound); the policy's point of the warm run is its trace point
(stage ``POLICY``). ``cpsat``'s limit is CP-SAT's own search (building comes on top);
``POLICY+cpsat``'s covers the policy, building and search.

Per instance: best = best objective of either run; per run the time to the first
solution, the time to within 1% of best (``(obj - best) / best <= 0.01``; a run that
never gets there is censored at the limit and counted), and the primal integral over
[0, limit]: the integral of ``(obj(t) - best) / max(obj(t), best)``, 1 before the first
solution, in seconds (0 = optimal from t = 0; ``limit`` = nothing found).
"""

from __future__ import annotations

import csv
import json
import os
import statistics
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from robosched import progress
from robosched.solve import solve
from robosched.validate import validate

RESULTS = Path(__file__).resolve().parent / "results"
WITHIN = 0.01


@dataclass
class Study:
    """One hand-off study: ``name`` prefixes the output files; ``problems`` maps a set's
    name to its instances; ``policy`` is the learned stage (``POLICY+cpsat`` the warm method)."""

    name: str
    policy: str
    problems: dict[str, list[Any]]
    limit: float
    tag: str = ""
    solver_seed: int = 0
    options: dict[str, Any] = field(default_factory=dict)  # for the warm method only
    cold_options: dict[str, Any] = field(default_factory=dict)  # for cold ``cpsat`` only
    title: str = ""
    extra: Callable[[Any], dict[str, Any]] | None = None  # more columns per warm run, from its result
    threads: int = 1  # CP-SAT workers (and the policy's torch threads) for both runs

    @property
    def methods(self) -> tuple[str, str]:
        return ("cpsat", f"{self.policy}+cpsat")

    @property
    def suffix(self) -> str:
        return f"_{self.tag}" if self.tag else ""


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def run_one(problem: Any, method: str, study: Study) -> dict[str, Any]:
    """Solve and return the incumbent curve on the caller's clock: [(t, objective)]."""
    points: list[tuple[float, float]] = []
    started = time.strftime("%H:%M:%S")
    t0 = time.perf_counter()

    def listen(p: progress.Progress) -> None:
        # only the main model's incumbents: a sub-solve (the transport relaxation, source
        # "transport-relaxation") reports its own objective, which is a bound, not a schedule
        if p.objective is not None and p.source == "cpsat":
            points.append((time.perf_counter() - t0, float(p.objective)))

    opts = study.options if method != "cpsat" else study.cold_options
    with progress.listening(listen):
        res = solve(problem, method, time_limit=study.limit, threads=study.threads, seed=study.solver_seed, **opts)
    wall = time.perf_counter() - t0
    load = os.getloadavg()[0]
    # the policy's schedule and those of the local search that polishes it ("ls": gnn+cpsat
    # -O polish=true), on the same clock as CP-SAT's
    curve = [(tp.time, float(tp.objective)) for tp in res.trace if tp.stage in (study.policy, "ls") and tp.objective is not None]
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
        "result": res, "wall": wall, "curve": curve, "valid": None if bad is None else not bad,
        "load_1min": load, "started": started,
        "policy_s": res.metrics.get(f"{study.policy}_s"),
        # the policy's own objective (gnn+cpsat names it gnn_makespan)
        "policy_objective": res.metrics.get(f"{study.policy}_objective", res.metrics.get(f"{study.policy}_makespan")),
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


def run_study(study: Study, warm_up: Any) -> list[dict[str, Any]]:
    """Run every instance of every set (sets interleaved, so a run stopped early still
    covers every set), rewriting the outputs after each instance; the summary rows."""
    for m in study.methods:  # import both methods and load the checkpoint before any clock starts
        solve(warm_up, m, time_limit=1, threads=1, seed=0, **(study.options if m != "cpsat" else study.cold_options))
    rows: list[dict[str, Any]] = []
    curves: dict[str, list[dict]] = {s: [] for s in study.problems}
    count = max(len(ps) for ps in study.problems.values())
    for i in range(count):
        for preset, problems in study.problems.items():
            if i >= len(problems):
                continue
            p = problems[i]
            order = study.methods if i % 2 == 0 else study.methods[::-1]
            runs = {m: run_one(p, m, study) for m in order}
            objs = [o for r in runs.values() for _, o in r["curve"]]
            best = min(objs) if objs else None
            entry: dict[str, Any] = {"instance": p.name, "best": best}
            for m in study.methods:
                r = runs[m]
                res = r["result"]
                first = r["curve"][0][0] if r["curve"] else None
                t1 = time_to(r["curve"], best * (1 + WITHIN)) if best is not None else None
                t5 = time_to(r["curve"], best * 1.05) if best is not None else None
                pi = primal_integral(r["curve"], best, study.limit) if best is not None else study.limit
                entry[m] = r["curve"]
                row = {
                    "preset": preset, "instance": p.name, "method": m, "order": order.index(m),
                    "status": str(res.status), "objective": res.objective, "bound": res.bound, "best_of_both": best,
                    "valid": r["valid"], "wall_s": round(r["wall"], 3),
                    "time_first_s": None if first is None else round(first, 3),
                    "first_objective": r["curve"][0][1] if r["curve"] else None,
                    "time_within_1pct_s": None if t1 is None else round(t1, 3), "reached_1pct": t1 is not None,
                    "time_within_5pct_s": None if t5 is None else round(t5, 3),
                    "primal_integral_s": round(pi, 4),
                    "policy_s": None if r["policy_s"] is None else round(r["policy_s"], 4),
                    "policy_objective": r["policy_objective"],
                    **(study.extra(res) if study.extra else {}),
                    "started": r["started"], "load_1min_after": round(r["load_1min"], 2),
                    "curve": json.dumps([(round(t, 3), o) for t, o in r["curve"]]),
                }
                rows.append(row)
            curves[preset].append(entry)
            c, w = (rows[-2], rows[-1]) if rows[-2]["method"] == "cpsat" else (rows[-1], rows[-2])
            say(
                f"{p.name}: best {best}; cold first {c['time_first_s']} s, 1% {c['time_within_1pct_s']} s, "
                f"PI {c['primal_integral_s']}; warm first {w['time_first_s']} s ({study.policy} "
                f"{w['policy_objective']}), 1% {w['time_within_1pct_s']} s, PI {w['primal_integral_s']}"
            )
            write_outputs(study, rows, curves, final=False)
    return write_outputs(study, rows, curves, final=True)


def summarize(study: Study, rows: list[dict]) -> list[dict]:
    cold_m, warm_m = study.methods
    limit = study.limit
    summary = []
    for preset in study.problems:
        cold = [r for r in rows if r["preset"] == preset and r["method"] == cold_m]
        warm = [r for r in rows if r["preset"] == preset and r["method"] == warm_m]
        if not cold or len(cold) != len(warm):
            continue

        def censored(rs: list[dict]) -> list[float]:
            return [r["time_within_1pct_s"] if r["reached_1pct"] else limit for r in rs]

        ratios = [c / w for c, w in zip(censored(cold), censored(warm), strict=True) if w > 0]
        mc, mw = median(censored(cold)), median(censored(warm))
        pairs = list(zip(cold, warm, strict=True))
        summary.append({
            "preset": preset, "instances": len(cold), "limit_s": limit,
            "cold_first_s": median([r["time_first_s"] for r in cold]),
            "warm_first_s": median([r["time_first_s"] for r in warm]),
            "cold_1pct_s": mc, "warm_1pct_s": mw,
            "cold_reached_1pct": sum(r["reached_1pct"] for r in cold),
            "warm_reached_1pct": sum(r["reached_1pct"] for r in warm),
            "ratio_of_medians_cold_over_warm": round(mc / mw, 2) if mc and mw else None,
            "median_ratio_cold_over_warm": median(ratios),
            "warm_2x_sooner": sum(x >= 2 for x in ratios),
            "cold_primal_integral_s": median([r["primal_integral_s"] for r in cold]),
            "warm_primal_integral_s": median([r["primal_integral_s"] for r in warm]),
            "cold_mean_primal_integral_s": round(statistics.fmean(r["primal_integral_s"] for r in cold), 3),
            "warm_mean_primal_integral_s": round(statistics.fmean(r["primal_integral_s"] for r in warm), 3),
            "policy_gap_to_best_pct": median([
                100 * (r["policy_objective"] - r["best_of_both"]) / r["best_of_both"]
                for r in warm if r["policy_objective"] is not None and r["best_of_both"]
            ]),
            "median_policy_s": median([r["policy_s"] for r in warm]),
            "all_valid": all(r["valid"] for r in cold + warm),
            "warm_better_final": sum((w["objective"] or 1e18) < (c["objective"] or 1e18) - 1e-9 for c, w in pairs),
            "cold_better_final": sum((c["objective"] or 1e18) < (w["objective"] or 1e18) - 1e-9 for c, w in pairs),
        })
    return summary


def write_outputs(study: Study, rows: list[dict], curves: dict, final: bool) -> list[dict]:
    """CSVs and the plot (rewritten after every instance, so a stopped run keeps its rows)."""
    summary = summarize(study, rows)
    RESULTS.mkdir(exist_ok=True)
    for name, data in ((f"{study.name}_runs{study.suffix}.csv", rows), (f"{study.name}_summary{study.suffix}.csv", summary)):
        if not data:
            continue
        with (RESULTS / name).open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(data[0]))
            w.writeheader()
            w.writerows(data)
        if final:
            say(f"wrote {RESULTS / name}")
    plot(study, curves, RESULTS / f"{study.name}{study.suffix}.png", final)
    if final:
        for s in summary:
            print(
                f"{s['preset']:>22} n={s['instances']}: first {s['cold_first_s']} vs {s['warm_first_s']} s; "
                f"1% {s['cold_1pct_s']} vs {s['warm_1pct_s']} s (ratio {s['ratio_of_medians_cold_over_warm']}, "
                f"median per-instance {s['median_ratio_cold_over_warm']}, 2x on {s['warm_2x_sooner']}); "
                f"PI {s['cold_primal_integral_s']} vs {s['warm_primal_integral_s']} s; "
                f"{study.policy} +{s['policy_gap_to_best_pct']}% in {s['median_policy_s']} s; valid {s['all_valid']}"
            )
    return summary


def replot(study: Study) -> None:
    """Redraw the PNG from the runs CSV (``study.problems`` only names the sets)."""
    curves: dict[str, list[dict]] = {}
    entries: dict[str, dict] = {}
    with (RESULTS / f"{study.name}_runs{study.suffix}.csv").open() as f:
        for r in csv.DictReader(f):
            e = entries.get(r["instance"])
            if e is None:
                best = float(r["best_of_both"]) if r["best_of_both"] else None
                e = entries[r["instance"]] = {"instance": r["instance"], "best": best}
                curves.setdefault(r["preset"], []).append(e)
            e[r["method"]] = [tuple(x) for x in json.loads(r["curve"])]
    plot(study, curves, RESULTS / f"{study.name}{study.suffix}.png")


def plot(study: Study, curves: dict[str, list[dict]], path: Path, final: bool = True) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, len(curves), figsize=(4 * len(curves), 3.6), squeeze=False)
    grid = np.geomspace(0.01, study.limit, 200)
    for ax, (preset, entries) in zip(axes[0], curves.items(), strict=True):
        for m, style in zip(study.methods, ("-", "--"), strict=True):
            gaps = [[primal_gap(incumbent(e[m], t), e["best"]) for t in grid] for e in entries if e["best"] and m in e]
            if gaps:
                ax.plot(grid, np.median(gaps, axis=0), style, label=m)
        ax.axhline(WITHIN, color="grey", lw=0.6, ls=":")
        ax.set(xscale="log", xlabel="seconds", title=f"{preset} (n={len(entries)})")
        ax.set_yscale("symlog", linthresh=1e-3)
        ax.set_ylim(0, 1.1)
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
    axes[0][0].set_ylabel("median primal gap to best")
    fig.suptitle(study.title or f"cold CP-SAT vs {study.policy} hint, 1 thread")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    if final:
        say(f"wrote {path}")
