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
interpreter, the instance and the method) and the CPU seconds of the solve and its check
(``cpu_s``: on a machine shared with other jobs the wall time is longer by the load), and is
killed at twice its limit plus 120 s.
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
instance (objective, bound and its parts, best known); then DBGM's decisions (matchings) per
second against the number of robots (the DBGM paper's Fig. 4, here up to 200 robots, teams of
3-4); then the fleet-scale targets, each with its measured value and whether it is met.
``--plot`` draws the anytime curves and the speed figure; ``--page`` writes the tables into
``docs/studies/coalition-fleet.md`` between its two ``fleet-tables`` markers, so the page's
numbers are always the CSV's.

Each row names the commit it ran on (``head``, with ``+dirty`` where the tree had uncommitted
changes under ``robosched/`` or ``benchmarks/``); a later run of the same instance, method and
limit at another commit replaces the earlier one in the tables (the best known still counts
every run). Runs at the current commit already in the file are skipped, so an interrupted
study resumes. ``--results DIR`` writes the CSVs and plots elsewhere (a smoke run). ``--at REV``
runs the study from commit ``REV`` exported to a temporary folder, so others' uncommitted work
in a shared tree does not enter it.

    nice -n 10 .venv/bin/python benchmarks/coalition_fleet.py --at HEAD --count 2 --limit 60
    nice -n 10 .venv/bin/python benchmarks/coalition_fleet.py --presets 50r-500t --methods grp,dbgm --limit 30
    .venv/bin/python benchmarks/coalition_fleet.py --table --plot --page
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from handoff_study import incumbent, primal_gap, primal_integral, time_to
from temporal_warehouse import ONE_THREAD, _curve_of, _f, _fmt, _markdown, _med, _read, _with_end, say

RESULTS = Path(__file__).resolve().parent / "results"
RUNS_CSV = RESULTS / "coalition_fleet_runs.csv"
BOUNDS_CSV = RESULTS / "coalition_fleet_bounds.csv"
PRESETS = ("50r-500t", "100r-1000t", "200r-2000t")
MIXED = "6r-18t-mixed"  # not a generator preset: see :func:`instance`
METHODS = ("rand", "grp", "priority", "dbgm", "cpsat", "milp", "cpsat-lns", "dbgm+lns", "dbgm+cpsat")
FIELDS = ["head", "preset", "instance", "k", "gen_seed", "objective_kind", "tasks", "robots", "max_team", "method",
          "limit_s", "status", "objective", "method_bound", "valid", "first_s", "wall_s", "within_limit", "peak_rss_mib",
          "cpu_s", "load_1min", "decisions", "rollouts", "policy_s", "message", "curve"]
BOUND_FIELDS = ["preset", "instance", "gen_seed", "objective_kind", "resource_weight", "bound", "bound_s", "parts"]
WITHIN = 0.01
PAGE = Path(__file__).resolve().parent.parent / "docs" / "studies" / "coalition-fleet.md"
MARKERS = ("<!-- fleet-tables:start (written by benchmarks/coalition_fleet.py --page) -->", "<!-- fleet-tables:end -->")
#: the fleet-scale targets: DBGM's time to a schedule per preset, its ratio to the best known and to GRP,
#: the exact path's coverage, the hand-off's primal integral and time to 1% against the exact path, memory
TARGET_S = {"50r-500t": 2.0, "100r-1000t": 5.0, "200r-2000t": 20.0}
EXACT = "cpsat-lns"  # the exact path started from GRP (its default start)
HANDOFFS = ("dbgm+lns", "dbgm+cpsat")
PEAK_MIB = 4096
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


def _append(path: Path, fields: list[str], row: dict[str, Any]) -> None:
    """``row`` added to the CSV at ``path``; a file written with other columns is first rewritten
    with ``fields`` (a column it lacks left empty), so rows of an older script still read."""
    rows = _read(path)
    if rows and list(rows[0]) != fields:
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore", restval="")
            w.writeheader()
            w.writerows(rows)
    new = not path.exists()
    with path.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore", restval="")
        if new:
            w.writeheader()
        w.writerow(row)


# ---------------------------------------------------------------- one run, in a child process


def child(spec: dict[str, Any], out: str) -> None:
    """One method on one instance; its row's fields, with this process's peak memory, to ``out``."""
    import resource

    from temporal_lns import run

    problem = instance(spec["preset"], spec["gen_seed"], spec["k"])
    cpu0 = time.process_time()
    r = run(problem, spec["method"], {}, spec["limit_s"], 0)
    cpu = time.process_time() - cpu0  # the solve's and validation's CPU seconds: load on a shared machine aside
    res, wall, ok = r["result"], r["wall"], bool(r["valid"])
    curve = _with_end(r["curve"], res, wall) if ok else []
    fields = {
        "status": str(res.status), "objective": res.objective if ok else None, "method_bound": res.bound, "valid": ok,
        "first_s": curve[0][0] if curve else None, "wall_s": round(wall, 2),
        "within_limit": wall <= spec["limit_s"] + max(0.1 * spec["limit_s"], 1.0),
        "peak_rss_mib": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024),
        "cpu_s": round(cpu, 2),
        "decisions": res.metrics.get("decisions"), "rollouts": res.metrics.get("rollouts"),
        "policy_s": None if res.metrics.get("policy_s") is None else round(res.metrics["policy_s"], 3),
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


def source_head(root: Path) -> str:
    """The commit the runs see: ``git rev-parse --short HEAD`` of ``root``, with ``+dirty`` where
    ``robosched/`` or ``benchmarks/`` has uncommitted changes (the tree is the code that runs)."""
    git = ["git", "-C", str(root)]
    head = subprocess.run([*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False)
    if head.returncode:
        return "unknown"
    dirty = subprocess.run([*git, "status", "--porcelain", "--", "robosched", "benchmarks"], capture_output=True,
                           text=True, check=False).stdout.strip()
    return head.stdout.strip() + ("+dirty" if dirty else "")


def at_commit(rev: str, argv: list[str], results: Path) -> int:
    """This study as of commit ``rev``: the commit exported (``git archive``) to a temporary
    folder and this script's command line run from there (its ``robosched`` first on the path),
    so uncommitted work in a shared tree does not enter the runs; rows are labelled ``rev``."""
    root = Path(__file__).resolve().parent.parent
    sha = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", rev], capture_output=True, text=True,
                         check=True).stdout.strip()
    with tempfile.TemporaryDirectory(prefix=f"fleet-{sha}-") as tmp:
        archive = subprocess.run(["git", "-C", str(root), "archive", sha], capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", tmp], input=archive, check=True)
        say(f"running from commit {sha} exported to {tmp}")
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([tmp, *filter(None, [os.environ.get("PYTHONPATH")])])}
        cmd = [sys.executable, str(Path(tmp) / "benchmarks" / Path(__file__).name), *argv,
               "--results", str(results.resolve()), "--head", sha]
        return subprocess.run(cmd, env=env, check=False).returncode


def ensure_bound(preset: str, seed: int, k: int, problem: Any, results: Path) -> None:
    """The instance's lower bound (10 s at most), once per instance, kept in the bounds CSV."""
    path = results / BOUNDS_CSV.name
    if any(r["instance"] == problem.name and r["gen_seed"] == str(seed) for r in _read(path)):
        return
    from robosched.analysis.coalition_bounds import objective_lower_bound

    t0 = time.perf_counter()
    b = objective_lower_bound(problem, time_limit=10.0)
    parts = {key: round(v, 3) for key, v in b.parts.items() if key != "seconds"}
    _append(path, BOUND_FIELDS, {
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


def drive(presets: list[str], methods: list[str], count: int, seed: int, limit: float, results: Path,
          head: str) -> None:
    """Every (preset, instance, method) not yet in the runs CSV at ``head``, one process each,
    instance by instance (so a cut-off study has every method on its first instances)."""
    results.mkdir(parents=True, exist_ok=True)
    runs_csv = results / RUNS_CSV.name
    for preset in presets:
        for k in range(count):
            try:
                problem = instance(preset, seed, k)
            except ImportError as exc:  # the mixed set needs the objective-aware DBGM's module
                say(f"{preset}: no instances here ({exc})")
                break
            ensure_bound(preset, seed, k, problem, results)
            seen = {(r["method"], float(r["limit_s"])) for r in _read(runs_csv)
                    if r["instance"] == problem.name and r["gen_seed"] == str(seed) and r["head"] == head}
            for method in (m for m in methods if (m, limit) not in seen):
                spec = {"preset": preset, "gen_seed": seed, "k": k, "method": method, "limit_s": limit}
                say(f"{problem.name} ({problem.objective}) {method} {limit:g} s ...")
                fields = in_process(spec)
                say(f"    {fields['status']} {fields.get('objective')} in {fields.get('wall_s')} s, "
                    f"{fields.get('peak_rss_mib')} MiB")
                _append(runs_csv, FIELDS, {**spec, "head": head, "instance": problem.name,
                                           "objective_kind": problem.objective, "tasks": len(problem.tasks),
                                           "robots": len(problem.robots), "max_team": problem.max_team_size, **fields})


# ---------------------------------------------------------------- tables and plots from the CSVs


def _ratio(value: float | None, to: float | None) -> float | None:
    """``value / to`` where both exist and ``to`` is positive (a zero optimum has no ratio)."""
    return None if value is None or not to or to <= 0 else value / to


def latest(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """The last row of each (instance, seed, method, limit): a rerun at a later commit replaces
    the earlier one in the tables."""
    last: dict[tuple[str, str, str, str], dict[str, str]] = {}
    for r in rows:
        last[(r["instance"], r["gen_seed"], r["method"], r["limit_s"])] = r
    return list(last.values())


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
    own = _f(row["method_bound"])
    return {"instance": row["instance"], "method": row["method"], "limit": limit,
            "covered": bool(curve) and on_time, "objective": obj, "first": curve[0][0] if curve else None,
            "to_best": _ratio(obj, best), "to_bound": _ratio(obj, bound),
            "own_gap": None if obj is None or own is None or obj <= 0 else (obj - own) / obj,
            "pi": None if best is None else primal_integral(curve, best, limit), "hit": hit is not None,
            "t1": hit, "rss": _f(row["peak_rss_mib"]), "cpu": _f(row.get("cpu_s")), "on_time": on_time, "bounded": own is not None}


def all_figures(rows: list[dict[str, str]], bounds: dict[str, float]) -> dict[tuple[str, str, str], list[dict]]:
    """The latest runs' :func:`figures`, grouped by (preset, method, limit), presets and methods in
    the study's order; the best known is over every run in the file."""
    best = best_known(rows)
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in latest(rows):
        groups.setdefault((r["preset"], r["method"], r["limit_s"]), []).append(
            figures(r, best.get(r["instance"]), bounds.get(r["instance"])))
    order = {p: i for i, p in enumerate((MIXED, *PRESETS))} | {m: i for i, m in enumerate(METHODS)}
    return dict(sorted(groups.items(), key=lambda kv: (order.get(kv[0][0], 99), order.get(kv[0][1], 99),
                                                       float(kv[0][2]))))


def summary(rows: list[dict[str, str]], bounds: dict[str, float]) -> list[dict[str, str]]:
    """Per (preset, method, limit): medians over the instances, counts as ``k/n``."""
    out = []
    for (preset, method, limit), fs in all_figures(rows, bounds).items():
        n = len(fs)

        def count(key: str, fs: list[dict[str, Any]] = fs, n: int = n) -> str:
            return f"{sum(bool(f[key]) for f in fs)}/{n}"

        to_best = [f["to_best"] for f in fs if f["to_best"] is not None]
        out.append({
            "preset": preset, "method": method, "limit_s": _fmt(float(limit), digits=0), "coverage": count("covered"),
            "ratio_best": _fmt(_med(to_best), digits=3), "ratio_best_max": _fmt(max(to_best, default=None), digits=3),
            "ratio_bound": _fmt(_med([f["to_bound"] for f in fs]), digits=3),
            "first_s": _fmt(_med([f["first"] for f in fs]), digits=2),
            "cpu_s": _fmt(_med([f["cpu"] for f in fs]), digits=1),
            "primal_integral": _fmt(_med([f["pi"] for f in fs]), digits=2), "within_1pct": count("hit"),
            "peak_mib": _fmt(max((f["rss"] for f in fs if f["rss"] is not None), default=None), digits=0),
            "in_limit": count("on_time"), "own_bound": count("bounded"),
            "own_gap": _fmt(_med([f["own_gap"] for f in fs]), pct=True)})
    return out


def objective_rows(rows: list[dict[str, str]], bounds: dict[str, float]) -> list[dict[str, str]]:
    """Per (preset, objective, method): the median and worst ratio to the best known, and on
    instances whose best known is 0 (a resource_cost optimum) how many runs are at 0. Why:
    the methods rank differently by objective (a list rule and DBGM on makespan against
    resource cost), which a median over mixed objectives hides."""
    kind = {r["instance"]: r["objective_kind"] for r in rows}
    out = []
    for (preset, method, limit), fs in all_figures(rows, bounds).items():
        for objective in dict.fromkeys(kind[f["instance"]] for f in fs):
            sel = [f for f in fs if kind[f["instance"]] == objective]
            ratios = [f["to_best"] for f in sel if f["to_best"] is not None]
            zero = [f for f in sel if f["objective"] is not None and f["to_best"] is None]
            out.append({"preset": preset, "objective": objective, "method": method, "limit_s": _fmt(float(limit), digits=0),
                        "instances": str(len(sel)), "scheduled": f"{sum(f['objective'] is not None for f in sel)}/{len(sel)}",
                        "ratio_best": _fmt(_med(ratios), digits=3), "ratio_best_max": _fmt(max(ratios, default=None), digits=3),
                        "at_zero_best": f"{sum(f['objective'] == 0 for f in zero)}/{len(zero)}" if zero else "-"})
    order = {o: i for i, o in enumerate(("makespan", "weighted", "resource_cost"))}
    presets = {p: i for i, p in enumerate((MIXED, *PRESETS))}
    return sorted(out, key=lambda r: (presets.get(r["preset"], 99), order.get(r["objective"], 9)))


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


def _sig(x: float | None) -> str:
    """Three significant digits (speeds span 0.01 to 1,000 per second)."""
    return "-" if x is None else f"{x:.3g}"


def speed_rows(rows: list[dict[str, str]]) -> list[dict[str, str]]:
    """DBGM's speed per preset, fewest robots first (the paper's Fig. 4): medians over the
    instances of decisions (matchings) per rollout, seconds per rollout, decisions per second
    over the whole solve (checkpoint load, team offers and validation in it) and per second
    of the policy's own share (``metrics["policy_s"]``: scoring, masks, matching). A run stopped
    at its limit before its rollout ended counts the decisions it made (``scheduled`` says how
    many ended with a schedule)."""
    groups: dict[str, list[dict[str, str]]] = {}
    for r in latest(rows):
        if r["method"] == "dbgm" and _f(r["decisions"]) and _f(r["rollouts"]):
            groups.setdefault(r["preset"], []).append(r)
    out = []
    for preset, rs in sorted(groups.items(), key=lambda kv: _med([_f(r["robots"]) for r in kv[1]]) or 0):
        dec, roll = [float(r["decisions"]) for r in rs], [float(r["rollouts"]) for r in rs]
        wall, pol = [float(r["wall_s"]) for r in rs], [_f(r["policy_s"]) for r in rs]
        out.append({
            "preset": preset, "robots": rs[0]["robots"], "tasks": rs[0]["tasks"], "max_team": rs[0].get("max_team", "-"),
            "instances": str(len(rs)), "scheduled": f"{sum(r['valid'] == 'True' for r in rs)}/{len(rs)}",
            "rollouts": _fmt(_med(roll), digits=0),
            "decisions_per_rollout": _fmt(_med([d / n for d, n in zip(dec, roll, strict=True)]), digits=0),
            "s_per_rollout": _fmt(_med([w / n for w, n in zip(wall, roll, strict=True)]), digits=2),
            "decisions_per_s": _sig(_med([d / w for d, w in zip(dec, wall, strict=True) if w > 0])),
            "policy_decisions_per_s": _sig(_med([d / p for d, p in zip(dec, pol, strict=True) if p]))})
    return out


def _verdict(value: float | None, ok: bool | None) -> str:
    return "-" if value is None or ok is None else ("met" if ok else "missed")


def target_rows(rows: list[dict[str, str]], bounds: dict[str, float]) -> list[dict[str, str]]:
    """The fleet-scale targets per preset, each with the measured value (worst instance where
    the target says "every", the median ratio where it compares methods) and met or missed."""
    figs = all_figures(rows, bounds)
    out: list[dict[str, str]] = []

    def add(preset: str, target: str, value: float | None, shown: str, ok: bool | None, n: int) -> None:
        out.append({"preset": preset, "target": target, "measured": shown if value is not None else "-",
                    "instances": str(n), "verdict": _verdict(value, ok)})

    for preset in PRESETS:
        by_method: dict[str, dict[str, dict[str, Any]]] = {}
        for (p, method, _), fs in figs.items():
            if p == preset:
                by_method.setdefault(method, {}).update({f["instance"]: f for f in fs})
        if not by_method:
            continue
        dbgm, grp, exact = by_method.get("dbgm", {}), by_method.get("grp", {}), by_method.get(EXACT, {})
        firsts = [f["first"] for f in dbgm.values()]
        lost = f"no schedule on {firsts.count(None)}/{len(firsts)}"
        worst = None if not firsts else max(firsts, key=lambda t: float("inf") if t is None else t)
        add(preset, f"dbgm schedule in <= {TARGET_S[preset]:g} s (slowest, wall)", len(firsts) or None,
            lost if None in firsts else f"{worst or 0:.2f} s",
            bool(firsts) and None not in firsts and worst <= TARGET_S[preset], len(dbgm))
        cpus = [f["cpu"] for f in dbgm.values()]
        slowest = None if not cpus or None in cpus or None in firsts else max(cpus)
        add(preset, f"dbgm schedule in <= {TARGET_S[preset]:g} CPU s (slowest; the load aside)", slowest,
            f"{slowest or 0:.2f} CPU s", slowest is not None and slowest <= TARGET_S[preset], len(dbgm))
        # a zero best known (a resource_cost optimum of 0) has no ratio: within 5% there is 0 itself
        ratios = [f["to_best"] for f in dbgm.values() if f["to_best"] is not None]
        zero = [f for f in dbgm.values() if f["objective"] is not None and f["to_best"] is None]
        above = sum(f["objective"] > 0 for f in zero)
        worst = max(ratios, default=None)
        shown = f"{worst or 0:.3f}" + (f"; best known 0 on {len(zero)}, dbgm above it on {above}" if zero else "")
        add(preset, "dbgm within 5% of the best known (worst)", len(dbgm) or None,
            lost if None in firsts else shown, None not in firsts and (worst or 0) <= 1.05 and not above, len(dbgm))
        pairs = [dbgm[i]["objective"] / grp[i]["objective"] for i in dbgm
                 if i in grp and dbgm[i]["objective"] is not None and grp[i]["objective"]]
        worst = max(pairs, default=None)
        add(preset, "dbgm >= 25% better than grp (dbgm/grp <= 0.75, worst)", worst, f"{worst or 0:.3f}",
            worst is not None and worst <= 0.75, len(pairs))
        both = [f["covered"] and f["bounded"] for f in exact.values()]
        share = sum(both) / len(both) if both else None
        gaps = [f["own_gap"] for f in exact.values() if f["own_gap"] is not None]
        add(preset, f"{EXACT}: schedule and bound on 100% (median final gap to its bound)", share,
            f"{sum(both)}/{len(both)}, gap {_fmt(_med(gaps), pct=True)}", share is not None and share >= 1.0, len(both))
        for hand in HANDOFFS:
            learned = by_method.get(hand, {})
            common = [i for i in learned if i in exact and exact[i]["pi"]]
            ratio = _med([learned[i]["pi"] / exact[i]["pi"] for i in common]) if common else None
            add(preset, f"{hand} primal integral <= 0.5x {EXACT} (median ratio)", ratio, f"{ratio or 0:.2f}",
                ratio is not None and ratio <= 0.5, len(common))
            sooner = [(exact[i]["t1"] or exact[i]["limit"]) / max(learned[i]["t1"], 1e-3) for i in common
                      if learned[i]["t1"] is not None]
            never = len(common) - len(sooner)
            fast = _med(sooner) if not never else None
            add(preset, f"{hand} within 1% >= 3x sooner than {EXACT} (median factor)", len(common) or None,
                f"never within 1% on {never}/{len(common)}" if never else f"{fast or 0:.1f}x",
                fast is not None and fast >= 3.0, len(common))
        peaks = [(f["rss"], m) for m, fs in by_method.items() for f in fs.values() if f["rss"] is not None]
        peak = max(peaks, default=None)
        add(preset, f"peak memory <= {PEAK_MIB} MiB (largest run)", None if peak is None else peak[0],
            f"{peak[0]:.0f} MiB ({peak[1]})" if peak else "", peak is not None and peak[0] <= PEAK_MIB,
            sum(len(fs) for fs in by_method.values()))
    return out


def tables(results: Path) -> str:
    """The study page's tables (Markdown) from the CSVs in ``results``."""
    rows, bound_rows = _read(results / RUNS_CSV.name), _read(results / BOUNDS_CSV.name)
    bounds = {r["instance"]: float(r["bound"]) for r in bound_rows}
    summ = summary(rows, bounds)
    heads = sorted({r["head"] for r in latest(rows)})
    parts = [f"Runs at commit {', '.join(heads) or '-'}; {len(rows)} rows in `{RUNS_CSV.name}`."]
    for preset in dict.fromkeys(r["preset"] for r in summ):
        parts += [f"#### {preset}", _markdown([r for r in summ if r["preset"] == preset], list(summ[0])[1:])]
    by_objective = objective_rows(rows, bounds)
    if by_objective:
        parts += ["#### ratio to the best known by objective", _markdown(by_objective, list(by_objective[0]))]
    inst = instance_rows(rows, bound_rows)
    if inst:
        parts += ["#### instances", _markdown(inst, list(inst[0]))]
    speed = speed_rows(rows)
    if speed:
        parts += ["#### DBGM decisions per second against robots", _markdown(speed, list(speed[0]))]
    targets = target_rows(rows, bounds)
    if targets:
        parts += ["#### targets", _markdown(targets, list(targets[0]))]
    failed = [r for r in latest(rows) if r["valid"] != "True"]
    if failed:
        parts += ["#### runs without a validated schedule",
                  _markdown(failed, ["instance", "method", "status", "wall_s", "peak_rss_mib", "message"])]
    return "\n\n".join(parts) + "\n"


def write_page(text: str, page: Path = PAGE) -> None:
    """Replace what lies between the page's two markers with ``text``."""
    doc = page.read_text()
    start, end = doc.index(MARKERS[0]) + len(MARKERS[0]), doc.index(MARKERS[1])
    page.write_text(doc[:start] + "\n\n" + text + "\n" + doc[end:])
    say(f"wrote the tables into {page}")


def plot(results: Path) -> None:
    """Per preset, one anytime plot: each method's median primal gap to the best known over the
    preset's instances against time (1 = no schedule yet); and DBGM's decisions per second
    against robots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    all_rows = _read(results / RUNS_CSV.name)
    best, rows = best_known(all_rows), latest(all_rows)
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
        fig.savefig(results / f"coalition_fleet_{preset}.png", dpi=100)
        plt.close(fig)
        say(f"wrote {results / f'coalition_fleet_{preset}.png'}")
    speed = speed_rows(all_rows)
    if speed:
        fig, ax = plt.subplots(figsize=(5.5, 3.6))
        robots = [int(r["robots"]) for r in speed]
        for key, label in (("decisions_per_s", "whole solve"), ("policy_decisions_per_s", "policy share")):
            ax.plot(robots, [_f(r[key]) if r[key] != "-" else np.nan for r in speed], "o-", label=label)
        ax.set(xscale="log", yscale="log", xlabel="robots", ylabel="DBGM decisions per second",
               title="DBGM speed against robots, one thread")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(results / "coalition_fleet_speed.png", dpi=100)
        plt.close(fig)
        say(f"wrote {results / 'coalition_fleet_speed.png'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default=",".join(PRESETS), help="comma-separated fleet presets")
    ap.add_argument("--methods", default=",".join(METHODS), help="comma-separated coalition methods")
    ap.add_argument("--count", type=int, default=2, help="instances per preset")
    ap.add_argument("--seed", type=int, default=SEED, help="generator seed")
    ap.add_argument("--limit", type=float, default=60.0, help="seconds per run")
    ap.add_argument("--results", type=Path, default=RESULTS, help="folder of the CSVs and plots")
    ap.add_argument("--head", help="the commit label of the runs (default: this tree's, see source_head)")
    ap.add_argument("--at", metavar="REV", help="run from commit REV exported to a temporary folder (see at_commit)")
    ap.add_argument("--table", action="store_true", help="print the Markdown tables from the CSVs")
    ap.add_argument("--plot", action="store_true", help="draw the anytime and speed plots from the CSV")
    ap.add_argument("--page", action="store_true", help="write the tables into docs/studies/coalition-fleet.md")
    ap.add_argument("--child", nargs=2, metavar=("SPEC", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(json.loads(args.child[0]), args.child[1])
    elif args.table or args.plot or args.page:
        text = tables(args.results)
        if args.table:
            print(text)
        if args.page:
            write_page(text)
        if args.plot:
            plot(args.results)
    elif args.at:
        keep = ("--presets", "--methods", "--count", "--seed", "--limit")
        argv = [f"{flag}={getattr(args, flag[2:])}" for flag in keep]
        sys.exit(at_commit(args.at, argv, args.results))
    else:
        presets = [p for p in args.presets.split(",") if p]
        head = args.head or source_head(Path(__file__).resolve().parent.parent)
        drive(presets, registered(args.methods.split(",")), args.count, args.seed, args.limit, args.results, head)


if __name__ == "__main__":
    main()
