"""Every coalition method on the fleet-scale presets (50-200 robots, teams of 3-4, mixed objectives).

Why: the pieces that make coalitions scale (teams offered lazily, the objective-aware DBGM,
the CP-SAT neighbourhood search, the bound that lists no team) each have their own tests;
this study runs every method on the same instances, one thread each, so "which method, at
which fleet size, how far from optimal" is answered from one table. Instances are the
``50r-500t``, ``100r-1000t`` and ``200r-2000t`` presets
(:mod:`robosched.generators.coalition_scale`), drawn as ``robosched generate`` draws them;
each keeps its own objective (``makespan``, ``resource_cost`` or ``weighted``).
``--presets 6r-18t-mixed`` adds the held-out mixed-objective 6r-18t set of
``benchmarks/dbgm_objectives.py`` (:func:`robosched.learning.coalition.objectives.heldout_problem`,
under the same ``--seed``), where CP-SAT proves optima.

Each run is its own process with one thread for CP-SAT, HiGHS, torch and the numeric
libraries; the process reports its own high-water resident memory (``peak_rss_mib``: the
interpreter, the instance and the method) and is killed at twice its limit plus 120 s.
The solve and its incumbent curve are ``temporal_lns.run``'s (CP-SAT's incumbents as
emitted, else the method's trace; a method without a trace gets one point at its end); the
schedule is checked by the validator there.

Files (``benchmarks/results/``): ``coalition_fleet_runs.csv``, one row appended as each run
ends (a run already in the file is skipped, so an interrupted study resumes), and
``coalition_fleet_bounds.csv``, :func:`robosched.analysis.coalition_bounds.objective_lower_bound`
(10 s) once per instance.

``--table`` prints, per preset and method: coverage (a validated schedule within the limit
plus max(10%, 1 s)), the ratio of the final objective to the best known (the best of every
run on the instance in the file) and to the bound (both where the denominator is positive:
a ``resource_cost`` instance can have optimum and bound 0), the time to the first schedule,
the primal integral over the limit (the gap (obj - best) / max(obj, best) integrated over
seconds, 1 before a first schedule), how many runs reached within 1% of the best known,
the peak memory, and how many runs reported a bound of their own; then one row per
instance (objective, bound and its parts, best known). ``--plot`` draws the anytime curves.

    nice .venv/bin/python benchmarks/coalition_fleet.py --count 2 --limit 60
    nice .venv/bin/python benchmarks/coalition_fleet.py --presets 50r-500t --methods grp,dbgm --limit 30
    .venv/bin/python benchmarks/coalition_fleet.py --table --plot
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from handoff_study import incumbent, primal_gap, primal_integral, time_to
from temporal_warehouse import ONE_THREAD, _append, _curve_of, _f, _fmt, _markdown, _med, _read, _with_end, say

RESULTS = Path(__file__).resolve().parent / "results"
RUNS_CSV = RESULTS / "coalition_fleet_runs.csv"
BOUNDS_CSV = RESULTS / "coalition_fleet_bounds.csv"
PRESETS = ("50r-500t", "100r-1000t", "200r-2000t")
MIXED = "6r-18t-mixed"  # not a generator preset: see :func:`instance`
METHODS = ("rand", "grp", "priority", "dbgm", "cpsat", "milp", "cpsat-lns", "dbgm+lns")
FIELDS = ["head", "preset", "instance", "k", "gen_seed", "objective_kind", "tasks", "robots", "method", "limit_s", "status",
          "objective", "method_bound", "valid", "first_s", "wall_s", "within_limit", "peak_rss_mib", "load_1min",
          "message", "curve"]
BOUND_FIELDS = ["preset", "instance", "gen_seed", "objective_kind", "resource_weight", "bound", "bound_s", "parts"]
WITHIN = 0.01
#: the generator seed: its first two instances of each preset have two different objectives
#: (50r-500t weighted 0.25 and makespan, 100r-1000t resource_cost and makespan, 200r-2000t weighted 1 and makespan)
SEED = 3503


def instance(preset: str, seed: int, k: int) -> Any:
    """Instance ``k`` of ``preset`` under generator ``seed`` (the file ``robosched generate`` writes);
    :data:`MIXED` is the held-out mixed-objective 6r-18t set of ``benchmarks/dbgm_objectives.py``."""
    from robosched.generators import rng_for
    from robosched.generators.coalition import generate_one

    if preset == MIXED:
        from robosched.learning.coalition.objectives import heldout_problem

        return heldout_problem("6r-18t", seed, k)
    return generate_one(preset, rng_for(seed, k), f"{preset}-{k:04d}")


# ---------------------------------------------------------------- one run, in a child process


def child(spec: dict[str, Any], out: str) -> None:
    """One method on one instance; its row's fields, with this process's peak memory, to ``out``."""
    import resource

    from temporal_lns import run

    problem = instance(spec["preset"], spec["gen_seed"], spec["k"])
    r = run(problem, spec["method"], {}, spec["limit_s"], 0)
    res, wall, ok = r["result"], r["wall"], bool(r["valid"])
    curve = _with_end(r["curve"], res, wall) if ok else []
    fields = {
        "status": str(res.status), "objective": res.objective if ok else None, "method_bound": res.bound, "valid": ok,
        "first_s": curve[0][0] if curve else None, "wall_s": round(wall, 2),
        "within_limit": wall <= spec["limit_s"] + max(0.1 * spec["limit_s"], 1.0),
        "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024),
        "message": " ".join((res.message or "").split())[:160], "curve": json.dumps(curve),
    }
    Path(out).write_text(json.dumps(fields))


def in_process(spec: dict[str, Any]) -> dict[str, Any]:
    """:func:`child` in a fresh interpreter (this script with ``--child``), one thread; a crash
    or a kill leaves a row saying so with the tail of its stderr."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "row.json"
        cmd = [sys.executable, __file__, "--child", json.dumps(spec), str(out)]
        try:
            done = subprocess.run(cmd, env={**os.environ, **ONE_THREAD}, stdout=subprocess.DEVNULL,
                                  stderr=subprocess.PIPE, text=True, timeout=2 * spec["limit_s"] + 120, check=False)
            tail = " ".join(done.stderr.split()[-25:])
            code = done.returncode
        except subprocess.TimeoutExpired:
            tail, code = "killed at twice the limit plus 120 s", -9
        fields = json.loads(out.read_text()) if out.exists() else {"status": "crashed", "message": f"exit {code}: {tail}"}
    return {**fields, "load_1min": round(os.getloadavg()[0], 2)}


# ---------------------------------------------------------------- the driver


def ensure_bound(preset: str, seed: int, k: int, problem: Any) -> None:
    """The instance's lower bound (10 s at most), once per instance, kept in the bounds CSV."""
    if any(r["instance"] == problem.name and r["gen_seed"] == str(seed) for r in _read(BOUNDS_CSV)):
        return
    from robosched.analysis.coalition_bounds import objective_lower_bound

    t0 = time.perf_counter()
    b = objective_lower_bound(problem, time_limit=10.0)
    parts = {key: round(v, 3) for key, v in b.parts.items() if key != "seconds"}
    _append(BOUNDS_CSV, BOUND_FIELDS, {
        "preset": preset, "instance": problem.name, "gen_seed": seed, "objective_kind": problem.objective,
        "resource_weight": problem.resource_weight, "bound": b.value, "bound_s": round(time.perf_counter() - t0, 2),
        "parts": json.dumps(parts)})


def registered(methods: list[str]) -> list[str]:
    """The requested methods the coalition registry has now; the others are named and left out."""
    from robosched.methods.registry import methods_for

    have = set(methods_for("coalition"))
    missing = [m for m in methods if m not in have]
    if missing:
        say(f"not registered, not run: {', '.join(missing)}")
    return [m for m in methods if m in have]


def drive(presets: list[str], methods: list[str], count: int, seed: int, limit: float) -> None:
    """Every (preset, instance, method) not yet in the runs CSV, one process each."""
    RESULTS.mkdir(exist_ok=True)
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                          cwd=RESULTS.parent, check=False).stdout.strip()  # the commit the run saw (others may edit)
    for preset in presets:
        for k in range(count):
            problem = instance(preset, seed, k)
            ensure_bound(preset, seed, k, problem)
            seen = {(r["method"], float(r["limit_s"])) for r in _read(RUNS_CSV)
                    if r["instance"] == problem.name and r["gen_seed"] == str(seed)}
            for method in (m for m in methods if (m, limit) not in seen):
                spec = {"preset": preset, "gen_seed": seed, "k": k, "method": method, "limit_s": limit}
                say(f"{problem.name} ({problem.objective}) {method} {limit:g} s ...")
                fields = in_process(spec)
                say(f"    {fields['status']} {fields.get('objective')} in {fields.get('wall_s')} s, "
                    f"{fields.get('peak_rss_mib')} MiB")
                _append(RUNS_CSV, FIELDS, {**spec, "head": head, "instance": problem.name, "objective_kind": problem.objective,
                                           "tasks": len(problem.tasks), "robots": len(problem.robots), **fields})


# ---------------------------------------------------------------- tables and plots from the CSVs


def _ratio(value: float | None, to: float | None) -> float | None:
    """``value / to`` where both exist and ``to`` is positive (a zero optimum has no ratio)."""
    return None if value is None or not to or to <= 0 else value / to


def best_known(rows: list[dict[str, str]]) -> dict[str, float]:
    """Per instance, the best validated objective of any run in the file."""
    best: dict[str, float] = {}
    for r in rows:
        if r["valid"] == "True" and _f(r["objective"]) is not None:
            best[r["instance"]] = min(best.get(r["instance"], float(r["objective"])), float(r["objective"]))
    return best


def figures(row: dict[str, str], best: float | None, bound: float | None) -> dict[str, Any]:
    """One run against its instance's best known and bound."""
    limit, curve, obj = float(row["limit_s"]), _curve_of(row), _f(row["objective"])
    on_time = row["within_limit"] == "True"
    hit = None if best is None else time_to(curve, best * (1 + WITHIN))
    return {"covered": bool(curve) and on_time, "objective": obj, "first": curve[0][0] if curve else None,
            "to_best": _ratio(obj, best), "to_bound": _ratio(obj, bound),
            "pi": None if best is None else primal_integral(curve, best, limit), "hit": hit is not None,
            "rss": _f(row["peak_rss_mib"]), "on_time": on_time, "bounded": _f(row["method_bound"]) is not None}


def summary(rows: list[dict[str, str]], bounds: dict[str, float]) -> list[dict[str, str]]:
    """Per (preset, method, limit): medians over the instances, counts as ``k/n``."""
    best = best_known(rows)
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in rows:
        key = (r["preset"], r["method"], r["limit_s"])
        groups.setdefault(key, []).append(figures(r, best.get(r["instance"]), bounds.get(r["instance"])))
    order = {p: i for i, p in enumerate((MIXED, *PRESETS))} | {m: i for i, m in enumerate(METHODS)}
    out = []
    for (preset, method, limit), fs in sorted(groups.items(), key=lambda kv: (order.get(kv[0][0], 99),
                                                                             order.get(kv[0][1], 99))):
        n = len(fs)

        def count(key: str, fs: list[dict[str, Any]] = fs, n: int = n) -> str:
            return f"{sum(bool(f[key]) for f in fs)}/{n}"

        to_best = [f["to_best"] for f in fs if f["to_best"] is not None]
        out.append({
            "preset": preset, "method": method, "limit_s": _fmt(float(limit), digits=0), "coverage": count("covered"),
            "ratio_best": _fmt(_med(to_best), digits=3), "ratio_best_max": _fmt(max(to_best, default=None), digits=3),
            "ratio_bound": _fmt(_med([f["to_bound"] for f in fs]), digits=3),
            "first_s": _fmt(_med([f["first"] for f in fs]), digits=2),
            "primal_integral": _fmt(_med([f["pi"] for f in fs]), digits=2), "within_1pct": count("hit"),
            "peak_mib": _fmt(max((f["rss"] for f in fs if f["rss"] is not None), default=None), digits=0),
            "in_limit": count("on_time"), "own_bound": count("bounded")})
    return out


def instance_rows(rows: list[dict[str, str]], bound_rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """One row per instance: its objective, the bound and its parts, the best known and who found it."""
    best = best_known(rows)
    out = []
    for b in bound_rows:
        name = b["instance"]
        winners = sorted({r["method"] for r in rows if r["instance"] == name and _f(r["objective"]) == best.get(name)
                          and r["valid"] == "True"})
        own = [_f(r["method_bound"]) for r in rows if r["instance"] == name and _f(r["method_bound"]) is not None]
        weight = f" (w {float(b['resource_weight']):g})" if b["objective_kind"] == "weighted" else ""
        out.append({"instance": name, "objective": b["objective_kind"] + weight, "bound": _fmt(float(b["bound"]), digits=2),
                    "bound_s": b["bound_s"], "best_method_bound": _fmt(max(own, default=None), digits=2),
                    "best_known": _fmt(best.get(name), digits=2), "found_by": ", ".join(winners) or "-",
                    "parts": ", ".join(f"{k} {v:g}" for k, v in json.loads(b["parts"]).items())})
    return out


def table() -> None:
    """Print the study page's tables (Markdown) from the CSVs."""
    rows, bound_rows = _read(RUNS_CSV), _read(BOUNDS_CSV)
    summ = summary(rows, {r["instance"]: float(r["bound"]) for r in bound_rows})
    for preset in dict.fromkeys(r["preset"] for r in summ):
        print(f"\n#### {preset}\n")
        print(_markdown([r for r in summ if r["preset"] == preset], list(summ[0])[1:]))
    print("\n#### instances\n")
    inst = instance_rows(rows, bound_rows)
    print(_markdown(inst, list(inst[0]) if inst else []))
    failed = [r for r in rows if r["valid"] != "True"]
    if failed:
        print("\n#### runs without a validated schedule\n")
        print(_markdown(failed, ["instance", "method", "status", "wall_s", "peak_rss_mib", "message"]))


def plot() -> None:
    """Per preset, one anytime plot: each method's median primal gap to the best known over the
    preset's instances against time (1 = no schedule yet)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows = _read(RUNS_CSV)
    best = best_known(rows)
    for preset in dict.fromkeys(r["preset"] for r in rows):
        runs = [r for r in rows if r["preset"] == preset and r["instance"] in best]
        if not runs:
            continue
        fig, ax = plt.subplots(figsize=(6.5, 4.0))
        horizon = max(float(r["limit_s"]) for r in runs)
        grid = np.geomspace(0.05, horizon, 200)
        for method in dict.fromkeys(r["method"] for r in runs):
            gaps = [[primal_gap(incumbent(_curve_of(r), t), best[r["instance"]]) for t in grid]
                    for r in runs if r["method"] == method]
            ax.plot(grid, np.median(np.array(gaps), axis=0), label=f"{method} ({len(gaps)})")
        ax.set(xscale="log", xlabel="seconds", ylabel="median primal gap to the best known", ylim=(0, 1.05),
               title=f"{preset}: every coalition method, one thread")
        ax.set_yscale("symlog", linthresh=1e-2)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="lower left")
        fig.tight_layout()
        fig.savefig(RESULTS / f"coalition_fleet_{preset}.png", dpi=100)
        plt.close(fig)
        say(f"wrote {RESULTS / f'coalition_fleet_{preset}.png'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default=",".join(PRESETS), help="comma-separated fleet presets")
    ap.add_argument("--methods", default=",".join(METHODS), help="comma-separated coalition methods")
    ap.add_argument("--count", type=int, default=2, help="instances per preset")
    ap.add_argument("--seed", type=int, default=SEED, help="generator seed")
    ap.add_argument("--limit", type=float, default=60.0, help="seconds per run")
    ap.add_argument("--table", action="store_true", help="print the Markdown tables from the CSVs")
    ap.add_argument("--plot", action="store_true", help="draw the anytime plots from the CSV")
    ap.add_argument("--child", nargs=2, metavar=("SPEC", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(json.loads(args.child[0]), args.child[1])
    elif args.table or args.plot:
        if args.table:
            table()
        if args.plot:
            plot()
    else:
        presets = [p for p in args.presets.split(",") if p]
        drive(presets, registered(args.methods.split(",")), args.count, args.seed, args.limit)


if __name__ == "__main__":
    main()
