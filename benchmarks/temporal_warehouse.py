"""Every temporal method on the warehouse-scale presets and xl/xxl: the overall benchmark.

Why: the warehouse-scale pieces (the sparse list core, the CP-SAT neighbourhood search, the
learned dispatcher, the cheap bound) each have their own study; this one runs every method
on the same instances, one thread each, so the question "which method, at which size" is
answered from one table. Each run is its own process (``peak_rss_mib`` is that process's
high-water resident memory, read by the parent from ``os.wait4``: the interpreter, the
instance and the method), with one thread for CP-SAT, torch and the numeric libraries.

Per run (``benchmarks/results/temporal_warehouse_runs.csv``, one row appended as each run
ends; a run already in the file is skipped, so an interrupted run resumes):
the status, the validated final makespan, the incumbent curve (the method's trace, or CP-SAT's
incumbents as emitted; a method with no trace gets one point at its end), the wall time and
whether it stayed within ``limit + max(10%, 1 s)``. The lower bound of
:func:`robosched.analysis.temporal_bounds.makespan_lower_bound` (10 s) is computed once per
instance (``temporal_warehouse_bounds.csv``). Runs a method cannot do (the full model and
RoboGNN's dense state beyond 2,000 tasks) get a ``skipped`` row with the reason.

The tables (``--table``) are computed from the CSVs: per preset and method, coverage (a
validated schedule within the preset's coverage limit: 10 s at 1k and xl/xxl, 30 s at 2k,
60 s at 5k, 120 s at 10k), the final gap to the best known (the best of every run on the
instance in the file) and to the bound, the time to the first schedule, the primal
integral over the run's limit (the primal gap to the best known integrated over seconds, 1
before a first schedule), the time to within 1% of the best known (never: counted at the
limit) and the peak memory. ``--plot`` draws one anytime plot per preset
(``temporal_warehouse_PRESET.png``).

    nice .venv/bin/python benchmarks/temporal_warehouse.py --presets t1k-r50,t2k-r100 --count 2 --limit 60
    nice .venv/bin/python benchmarks/temporal_warehouse.py --presets t10k-r200 --limit 120 \\
        --methods edf,priority,dispatch,cpsat-lns
    .venv/bin/python benchmarks/temporal_warehouse.py --table --plot
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"
RUNS_CSV = RESULTS / "temporal_warehouse_runs.csv"
BOUNDS_CSV = RESULTS / "temporal_warehouse_bounds.csv"
PRESETS = ("t1k-r50", "t2k-r100", "t5k-r100", "t10k-r200", "xl-r10", "xxl-r20")
#: seconds within which a validated schedule counts as coverage (the targets'; xl/xxl as 1k)
COVER = {"t1k-r50": 10.0, "t2k-r100": 30.0, "t5k-r100": 60.0, "t10k-r200": 120.0}
COVER_DEFAULT = 10.0
#: the most instances drawn one panel each; above, one panel of the median gap
MAX_PANELS = 4
METHODS = ("edf", "priority", "tercio", "dispatch", "cpsat-lns", "dispatch+lns", "cpsat", "gnn+ls", "gnn")
#: method -> (first task count it is not run at, why)
SKIP = {
    "cpsat": (5000, "full model: no schedule in 60 s at 2,000 tasks (see the t2k-r100 rows), "
              "so it is not run at 5,000+"),
    "gnn": (5000, "RoboGNN's state is the dense all-pairs STN (O(n^2) memory and work per commit), "
            "and its rollout dead-ends at 1,000-2,000 tasks (see those rows)"),
    "gnn+ls": (5000, "starts from RoboGNN's rollout on the dense all-pairs STN (O(n^2)), "
               "which dead-ends at 1,000-2,000 tasks (see those rows)"),
}
FIELDS = ["preset", "instance", "k", "gen_seed", "tasks", "robots", "method", "limit_s", "status", "objective",
          "valid", "first_s", "wall_s", "within_limit", "peak_rss_mib", "instance_rss_mib", "load_1min", "message",
          "curve"]
ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
WITHIN = 0.01


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def instance(preset: str, seed: int, k: int) -> Any:
    """Instance ``k`` of ``preset`` under generator ``seed`` (the same as ``robosched generate``'s)."""
    from robosched.generators import rng_for
    from robosched.generators.temporal import generate_one

    return generate_one(preset, rng_for(seed, k), f"{preset}-{k:04d}")


# ---------------------------------------------------------------- one run, in a child process


def _with_end(points: list[tuple[float, float]], res: Any, wall: float) -> list[tuple[float, float]]:
    """The improving incumbents of ``points``, ending at the result (a method without a trace
    has its one schedule at its end)."""
    if res.objective is not None and res.schedule is not None:
        points = [*points, (min(wall, res.runtime_s or wall), float(res.objective))]
    curve: list[tuple[float, float]] = []
    for t, o in sorted(points):
        if not curve or o < curve[-1][1] - 1e-9:
            curve.append((round(t, 3), o))
    return curve


def child(spec: dict[str, Any], out: str) -> None:
    """Run one method on one instance and write its row's fields to ``out`` (JSON): the solve and
    its incumbent curve are ``temporal_lns.run``'s (CP-SAT's incumbents as emitted, else the trace)."""
    import resource

    from temporal_lns import run

    problem = instance(spec["preset"], spec["gen_seed"], spec["k"])
    instance_rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    r = run(problem, spec["method"], {}, spec["limit_s"], 0)
    res, wall, valid = r["result"], r["wall"], r["valid"]
    row = {"status": str(res.status), "objective": res.objective if valid else None, "valid": valid,
           "wall_s": round(wall, 2), "within_limit": wall <= spec["limit_s"] + max(0.1 * spec["limit_s"], 1.0),
           "instance_rss_mib": round(instance_rss), "message": (res.message or "")[:160].replace("\n", " "),
           "curve": json.dumps(_with_end(r["curve"], res, wall) if valid else [])}
    Path(out).write_text(json.dumps(row))


def run_child(spec: dict[str, Any]) -> dict[str, Any]:
    """``child`` in its own process; its peak memory from ``wait4``; killed well past its limit."""
    with tempfile.TemporaryDirectory() as tmp:
        out, err = Path(tmp) / "row.json", Path(tmp) / "stderr"
        env = {**os.environ, **ONE_THREAD}
        with err.open("w") as ef:
            proc = subprocess.Popen([sys.executable, __file__, "--child", json.dumps(spec), str(out)],
                                    stdout=subprocess.DEVNULL, stderr=ef, env=env)
            timer = threading.Timer(2 * spec["limit_s"] + 120, proc.kill)
            timer.start()
            _, status, usage = os.wait4(proc.pid, 0)
            timer.cancel()
            proc.returncode = os.waitstatus_to_exitcode(status)
        row = json.loads(out.read_text()) if out.exists() else {
            "status": "crashed", "message": f"exit {proc.returncode}: " + " ".join(err.read_text().split()[-25:])}
    return {**row, "peak_rss_mib": round(usage.ru_maxrss / 1024), "load_1min": round(os.getloadavg()[0], 2)}


# ---------------------------------------------------------------- the driver


def _read(path: Path) -> list[dict[str, str]]:
    if not path.exists():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


def _append(path: Path, fields: list[str], row: dict[str, Any]) -> None:
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
        if new:
            w.writeheader()
        w.writerow(row)


def ensure_bound(preset: str, seed: int, k: int, problem: Any) -> None:
    """The instance's lower bound, computed once (10 s for the LP) and kept in the bounds CSV."""
    name = f"{preset}-{k:04d}"
    if any(r["instance"] == name and r["gen_seed"] == str(seed) for r in _read(BOUNDS_CSV)):
        return
    from robosched.analysis.temporal_bounds import makespan_lower_bound

    t0 = time.perf_counter()
    b = makespan_lower_bound(problem, time_limit=10.0)
    _append(BOUNDS_CSV, ["preset", "instance", "gen_seed", "bound", "bound_s", "parts"],
            {"preset": preset, "instance": name, "gen_seed": seed, "bound": b.value,
             "bound_s": round(time.perf_counter() - t0, 2), "parts": json.dumps(b.parts)})


def available(methods: list[str]) -> list[str]:
    """The requested methods the registry has now (``dispatch+lns`` may not be registered yet)."""
    from robosched.methods.registry import methods_for

    have = set(methods_for("temporal"))
    for m in methods:
        if m not in have:
            say(f"not registered, not run: {m}")
    return [m for m in methods if m in have]


def drive(presets: list[str], methods: list[str], count: int, seed: int, limits: dict[str, float]) -> None:
    """Every (preset, instance, method) not yet in the runs CSV, one process each."""
    RESULTS.mkdir(exist_ok=True)
    for preset in presets:
        limit = limits.get(preset, limits["*"])
        for k in range(count):
            problem = instance(preset, seed, k)
            ensure_bound(preset, seed, k, problem)
            done = {(r["method"], float(r["limit_s"])) for r in _read(RUNS_CSV)
                    if r["instance"] == problem.name and r["gen_seed"] == str(seed)}
            for method in methods:
                if (method, limit) in done:
                    continue
                base = {"preset": preset, "instance": problem.name, "k": k, "gen_seed": seed,
                        "tasks": len(problem.tasks), "robots": len(problem.robots), "method": method, "limit_s": limit}
                lo, why = SKIP.get(method, (None, ""))
                if lo is not None and len(problem.tasks) >= lo:
                    _append(RUNS_CSV, FIELDS, {**base, "status": "skipped", "message": why, "curve": "[]"})
                    continue
                say(f"{problem.name} {method} {limit:g} s ...")
                row = run_child({"preset": preset, "gen_seed": seed, "k": k, "method": method, "limit_s": limit})
                say(f"    {row['status']} {row.get('objective')} wall {row.get('wall_s')} s, {row['peak_rss_mib']} MiB")
                _append(RUNS_CSV, FIELDS, {**base, **row})


# ---------------------------------------------------------------- tables and plots from the CSVs


def _f(x: str | None) -> float | None:
    return None if x in (None, "", "None") else float(x)


def _curve_of(row: dict[str, str]) -> list[tuple[float, float]]:
    return [(float(t), float(o)) for t, o in json.loads(row["curve"] or "[]")]


def best_known(rows: list[dict[str, str]]) -> dict[str, float]:
    """Per instance, the best validated makespan of every run in the file."""
    best: dict[str, float] = {}
    for r in rows:
        o = _f(r["objective"])
        if o is not None and r["valid"] == "True":
            best[r["instance"]] = min(best.get(r["instance"], o), o)
    return best


def measures(row: dict[str, str], best: float | None, bound: float | None) -> dict[str, Any]:
    """One run's figures against its instance's best known and bound."""
    from handoff_study import primal_integral, time_to

    limit, curve, obj = float(row["limit_s"]), _curve_of(row), _f(row["objective"])
    first = curve[0][0] if curve else None
    cover = COVER.get(row["preset"], COVER_DEFAULT)
    hit = None if best is None else time_to(curve, best * (1 + WITHIN))
    return {"covered": first is not None and first <= cover, "first_s": first, "objective": obj,
            "gap_best": None if obj is None or best is None else (obj - best) / best,
            "gap_bound": None if obj is None or bound is None else (obj - bound) / obj,
            "pi": None if best is None else primal_integral(curve, best, limit),
            "t1": hit if hit is not None else limit, "hit": hit is not None,
            "rss": _f(row["peak_rss_mib"]), "within": row["within_limit"] == "True", "limit": limit}


def _med(vals: list[float | None]) -> float | None:
    import statistics

    vals = [v for v in vals if v is not None]
    return statistics.median(vals) if vals else None


def _fmt(x: float | None, pct: bool = False, digits: int = 1) -> str:
    if x is None:
        return "-"
    return f"{100 * x:.1f}%" if pct else f"{x:.{digits}f}"


def summary(rows: list[dict[str, str]], bounds: dict[str, float]) -> list[dict[str, str]]:
    """Per (preset, method, limit): the table's row (medians over instances; coverage and 1% as counts)."""
    best = best_known(rows)
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        if r["status"] != "skipped":
            groups.setdefault((r["preset"], r["method"], r["limit_s"]), []).append(
                measures(r, best.get(r["instance"]), bounds.get(r["instance"])))
    out = []
    for (preset, method, limit), ms in groups.items():
        n = len(ms)
        gaps = [m["gap_best"] for m in ms if m["gap_best"] is not None]
        out.append({
            "preset": preset, "method": method, "limit_s": _fmt(float(limit), digits=0),
            "solved": f"{sum(m['objective'] is not None for m in ms)}/{n}",
            "coverage": f"{sum(m['covered'] for m in ms)}/{n}", "first_s": _fmt(_med([m["first_s"] for m in ms]), digits=2),
            "makespan": _fmt(_med([m["objective"] for m in ms])), "gap_best": _fmt(_med(gaps), pct=True),
            "gap_best_max": _fmt(max(gaps) if len(gaps) == n else None, pct=True),
            "gap_bound": _fmt(_med([m["gap_bound"] for m in ms]), pct=True),
            "primal_integral": _fmt(_med([m["pi"] for m in ms]), digits=2),
            "within_1pct": f"{sum(m['hit'] for m in ms)}/{n}", "t_1pct_s": _fmt(_med([m["t1"] for m in ms])),
            "peak_mib": _fmt(max((m["rss"] for m in ms if m["rss"] is not None), default=None), digits=0),
            "in_limit": f"{sum(m['within'] for m in ms)}/{n}"})
    order = {p: i for i, p in enumerate(PRESETS)}
    meth = {m: i for i, m in enumerate(METHODS)}
    return sorted(out, key=lambda r: (order.get(r["preset"], 99), meth.get(r["method"], 99), float(r["limit_s"])))


def _markdown(rows: list[dict[str, str]], cols: list[str]) -> str:
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


#: (learned, non-learned) pairs compared instance by instance: the learned pipeline against the same search
#: from the default non-learned start, and the policy alone against the rule that start is
PAIRS = (("dispatch+lns", "cpsat-lns"), ("dispatch", "priority"))


def pair_rows(rows: list[dict[str, str]], bounds: dict[str, float]) -> list[dict[str, str]]:
    """Per preset and pair, the instances both ran, the median ratio of primal integrals (learned over
    the other) and of times to within 1% (never: the limit), and on how many the learned final was shorter."""
    best = best_known(rows)
    by = {(r["instance"], r["method"]): (r, measures(r, best.get(r["instance"]), bounds.get(r["instance"])))
          for r in rows if r["status"] != "skipped" and r["instance"] in best}
    out = []
    for preset in dict.fromkeys(r["preset"] for r in rows):
        for a, b in PAIRS:
            both = [(by[i, a][1], by[i, b][1]) for i in dict.fromkeys(r["instance"] for r in rows
                    if r["preset"] == preset) if (i, a) in by and (i, b) in by]
            if not both:
                continue
            pi = [x["pi"] / y["pi"] for x, y in both if y["pi"]]
            t1 = [x["t1"] / y["t1"] for x, y in both if y["t1"]]
            shorter = sum(x["objective"] is not None and (y["objective"] is None or x["objective"] < y["objective"])
                          for x, y in both)
            longer = sum(y["objective"] is not None and (x["objective"] is None or x["objective"] > y["objective"])
                         for x, y in both)
            out.append({"preset": preset, "learned": a, "against": b, "instances": str(len(both)),
                        "primal_integral_ratio": _fmt(_med(pi), digits=2), "t_1pct_ratio": _fmt(_med(t1), digits=2),
                        "finals_shorter_longer": f"{shorter} / {longer}"})
    return out


def table() -> None:
    """Print the study page's tables (Markdown) from the CSVs."""
    rows = _read(RUNS_CSV)
    bound_rows = _read(BOUNDS_CSV)
    bounds = {r["instance"]: float(r["bound"]) for r in bound_rows}
    summ = summary(rows, bounds)
    for preset in dict.fromkeys(r["preset"] for r in summ):
        print(f"\n#### {preset}\n")
        print(_markdown([r for r in summ if r["preset"] == preset], list(summ[0])[1:]))
    skipped = [{"preset": r["preset"], "method": r["method"], "reason": r["message"]} for r in rows
               if r["status"] == "skipped"]
    if skipped:
        print("\n#### not run\n")
        print(_markdown(list({(r["preset"], r["method"]): r for r in skipped}.values()), ["preset", "method", "reason"]))
    failed = [r for r in rows if r["status"] != "skipped" and r["valid"] != "True"]
    if failed:
        print("\n#### runs without a validated schedule\n")
        print(_markdown(failed, ["instance", "method", "limit_s", "status", "wall_s", "peak_rss_mib", "message"]))
    best = best_known(rows)
    for r in bound_rows:
        r["best_known"] = _fmt(best.get(r["instance"]), digits=0)
        r["gap"] = _fmt(None if r["instance"] not in best else (best[r["instance"]] - float(r["bound"]))
                        / best[r["instance"]], pct=True)
    pairs = pair_rows(rows, bounds)
    if pairs:
        print("\n#### learned against non-learned, instance by instance\n")
        print(_markdown(pairs, list(pairs[0])))
    print("\n#### bounds\n")
    print(_markdown(bound_rows, ["instance", "bound", "bound_s", "best_known", "gap", "parts"]))


def plot() -> None:
    """One anytime plot per preset: the primal gap to the best known over time, a panel per instance."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    from handoff_study import incumbent, primal_gap

    rows = [r for r in _read(RUNS_CSV) if r["status"] != "skipped"]
    best = best_known(rows)
    suffix = RUNS_CSV.stem.removeprefix("temporal_warehouse_runs")  # "" or "_TAG"
    def gap_axes(ax: Any) -> None:  # the y axis every panel shares: primal gap, 1 = no schedule
        ax.axhline(WITHIN, color="grey", lw=0.6, ls=":")
        ax.set(xscale="log", xlabel="seconds", ylim=(0, 1.05))
        ax.set_yscale("symlog", linthresh=1e-2)
        ax.grid(True, which="both", alpha=0.3)

    for preset in dict.fromkeys(r["preset"] for r in rows):
        mine = [r for r in rows if r["preset"] == preset]
        names = sorted({r["instance"] for r in mine})
        if len(names) > MAX_PANELS:  # one panel: each method's median gap over the instances
            fig, ax = plt.subplots(figsize=(6.5, 4.0))
            for method in dict.fromkeys(r["method"] for r in mine):
                runs = [r for r in mine if r["method"] == method and r["instance"] in best]
                if not runs:
                    continue
                grid = np.geomspace(0.05, max(float(r["limit_s"]) for r in runs), 200)
                gaps = np.array([[primal_gap(incumbent(_curve_of(r), t), best[r["instance"]]) for t in grid]
                                 for r in runs])
                ax.plot(grid, np.median(gaps, axis=0), label=f"{method} ({len(runs)} runs)")
            gap_axes(ax)
            ax.set_ylabel("median primal gap to the best known")
            ax.legend(fontsize=7, loc="upper right")
            ax.set_title(f"{preset}: median over {len(names)} instances, one thread (1 = no schedule yet)", fontsize=9)
        else:
            fig, axes = plt.subplots(1, len(names), figsize=(4.5 * len(names), 3.6), squeeze=False)
            for ax, name in zip(axes[0], names, strict=True):
                for r in (r for r in mine if r["instance"] == name and name in best):
                    grid = np.geomspace(0.05, float(r["limit_s"]), 200)
                    curve = _curve_of(r)
                    ax.plot(grid, [primal_gap(incumbent(curve, t), best[name]) for t in grid],
                            label=f"{r['method']} ({float(r['limit_s']):g} s)")
                gap_axes(ax)
                ax.set_title(name)
            axes[0][0].set_ylabel("primal gap to the best known")
            axes[0][-1].legend(fontsize=7, loc="upper right")
            fig.suptitle(f"{preset}: every temporal method, one thread (1 = no schedule yet)")
        fig.tight_layout()
        path = RESULTS / f"temporal_warehouse_{preset}{suffix}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        say(f"wrote {path}")


def main() -> None:
    if len(sys.argv) == 4 and sys.argv[1] == "--child":
        child(json.loads(sys.argv[2]), sys.argv[3])
        return
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default=",".join(PRESETS[:4]))
    ap.add_argument("--methods", default=",".join(METHODS))
    ap.add_argument("--count", type=int, default=2, help="instances per preset")
    ap.add_argument("--seed", type=int, default=3400, help="generator seed")
    ap.add_argument("--limit", default="60", help="seconds per run: one number, or PRESET=S,...,*=S")
    ap.add_argument("--table", action="store_true", help="print the Markdown tables from the CSVs")
    ap.add_argument("--plot", action="store_true", help="draw the anytime plots from the CSV")
    ap.add_argument("--tag", default="", help="runs into temporal_warehouse_runs_TAG.csv (a new set beside the "
                    "earlier one; the bounds stay shared)")
    args = ap.parse_args()
    if args.tag:
        global RUNS_CSV
        RUNS_CSV = RESULTS / f"temporal_warehouse_runs_{args.tag}.csv"
    if args.table or args.plot:
        if args.table:
            table()
        if args.plot:
            plot()
        return
    limits = {"*": float(args.limit)} if "=" not in args.limit else {
        k: float(v) for k, v in (p.split("=") for p in args.limit.split(","))}
    limits.setdefault("*", 60.0)
    drive([p for p in args.presets.split(",") if p], available(args.methods.split(",")), args.count, args.seed, limits)


if __name__ == "__main__":
    main()
