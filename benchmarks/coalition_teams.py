"""Coalition team enumeration: load + ``feasible_teams`` for every task, before and after.

*Before*: the eager enumeration ``CoalitionProblem`` used to run at load (every
combination of 1..max_team_size robots against every task, a drop-one minimality check),
kept verbatim as ``tests/helpers/legacy_teams.py``'s :func:`legacy_teams`. *After*: loading the instance (no team is
enumerated; each task's team existence is checked by a search that stops at the first
team), then ``feasible_teams`` for every task (pruned search, cached per requirement).

Instances: :func:`robosched.generators.coalition.scaling_instance` (DBGM Table I
distributions, unit tasks; ``heavy`` = 20% of the tasks need 21..10(k+1) payload, so a
subteam; ``light`` = none). Where the eager code would run past ``--legacy-budget``
seconds it is stopped and its time extrapolated linearly from the share of combinations
it went through (its cost per combination is uniform: every task is tested).

    .venv/bin/python benchmarks/coalition_teams.py            # ~3 min on one core
    .venv/bin/python benchmarks/coalition_teams.py --legacy-budget 3600   # full eager runs

Writes ``benchmarks/results/dbgm_coalition_teams.csv``.

``--heuristics BASE``: GRP and priority at fleet shapes, before and after the event core
was offered teams (:func:`robosched.problems.coalition_offers.offer_search`) instead of
listing them. The fleet presets ``50r-500t`` (teams of up to 3), ``100r-1000t`` and
``200r-2000t`` (4), and :func:`scaling_instance` at the same sizes (uniform, weighted,
20% of the tasks needing a subteam), are written to files; each (instance, method) is
solved in a process of the package at git revision ``BASE`` (``git archive``, read-only)
and in one of this tree, one thread, ``--limit`` seconds (a run at its limit is
``unknown``). Writes ``benchmarks/results/coalition_heuristics_scale.csv``:

    nice .venv/bin/python benchmarks/coalition_teams.py --heuristics 8df1de9 --limit 60   # ~15 min
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository root, for tests.helpers

from robosched.generators.coalition import scaling_instance
from robosched.problems.coalition import CoalitionProblem
from tests.helpers.legacy_teams import legacy_teams

RESULTS = Path(__file__).resolve().parent / "results"
# (robots, tasks, max_team_size)
CONFIGS = [(6, 18, 2), (10, 100, 2), (30, 100, 4), (50, 100, 3), (100, 100, 2), (100, 100, 3), (100, 100, 4)]


def measure(n_robots: int, n_tasks: int, k: int, heavy: bool, seed: int, budget: float) -> dict:
    rng = np.random.default_rng(seed)
    data = scaling_instance(rng, n_robots, n_tasks, k, "scale", heavy_share=0.2 if heavy else 0.0).to_dict()
    t0 = time.perf_counter()
    p = CoalitionProblem.from_dict(data)
    load_s = time.perf_counter() - t0
    teams = {t.id: p.feasible_teams(t.id) for t in p.tasks}
    after_s = time.perf_counter() - t0
    counts = [len(v) for v in teams.values()]
    # before: the same load without teams (the checks other than team existence), plus the eager teams
    legacy, legacy_s, share = legacy_teams(CoalitionProblem.from_dict(data), budget)
    before_s = load_s + (legacy_s if legacy is not None else legacy_s / share)
    if legacy is not None:
        assert legacy == teams, "pruned enumeration differs from the eager one"
    return {
        "robots": n_robots,
        "tasks": n_tasks,
        "max_team_size": k,
        "tasks_needing_subteams": "20%" if heavy else "0%",
        "combinations": sum(math.comb(n_robots, j) for j in range(1, min(k, n_robots) + 1)),
        "minimal_teams_total": sum(counts),
        "minimal_teams_max_per_task": max(counts),
        "distinct_requirements": len(p._team_cache),
        "after_load_s": round(load_s, 4),
        "after_load_plus_all_teams_s": round(after_s, 3),
        "before_s": round(before_s, 1),
        "before_measured": "full" if legacy is not None else f"extrapolated from {share:.2%}",
        "same_teams_checked": legacy is not None,
        "speedup": round(before_s / after_s, 1) if after_s > 0 else None,
    }


# (label, robots, tasks, max_team_size): the fleet presets' shapes
SHAPES = (("50r-500t", 50, 500, 3), ("100r-1000t", 100, 1000, 4), ("200r-2000t", 200, 2000, 4))
SOLVE = """
import json, resource, sys, time
from robosched.io import load_problem
from robosched.solve import solve
p = load_problem(sys.argv[1])
t0 = time.perf_counter()
r = solve(p, sys.argv[2], time_limit=float(sys.argv[3]), threads=1)
print(json.dumps({"status": r.status.value, "objective": r.objective, "seconds": time.perf_counter() - t0,
                  "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def solve_in(tree: Path, path: Path, method: str, limit: float) -> dict:
    """One solve in a fresh process of the package in ``tree`` (killed at twice the limit plus 60 s)."""
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    try:
        proc = subprocess.run([sys.executable, "-c", SOLVE, str(path), method, str(limit)], cwd=tree, env=env,
                              capture_output=True, text=True, timeout=2 * limit + 60, check=False)
    except subprocess.TimeoutExpired:
        return {"status": "killed", "objective": None, "seconds": 2 * limit + 60, "peak_rss_mib": None}
    lines = [line for line in proc.stdout.splitlines() if line.startswith("{")]
    if proc.returncode or not lines:
        raise SystemExit(f"solve in {tree} failed on {path.name} {method}:\n{proc.stderr[-2000:]}")
    return json.loads(lines[-1])


def heuristic_instances(folder: Path, seed: int) -> list[tuple[str, str, Path]]:
    """(shape, family, file) for each fleet preset and scaling instance, written to ``folder``."""
    from robosched.generators import generate
    from robosched.io import save_problem

    out = []
    for label, n_robots, n_tasks, k in SHAPES:
        for family, problem in (
            ("preset", generate("coalition", label, 1, seed=seed)[0]),
            ("scaling", scaling_instance(np.random.default_rng(seed), n_robots, n_tasks, k, f"scaling-{label}")),
        ):
            path = folder / f"{label}-{family}.json"
            save_problem(problem, path)
            out.append((label, family, path))
    return out


def heuristics(base: str, limit: float, seed: int) -> None:
    root = Path(__file__).resolve().parents[1]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        old = Path(tmp) / "base"
        old.mkdir()
        archive = subprocess.run(["git", "archive", base, "robosched"], cwd=root, capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive.stdout, check=True)
        for label, family, path in heuristic_instances(Path(tmp), seed):
            for method in ("grp", "priority"):
                before, after = solve_in(old, path, method, limit), solve_in(root, path, method, limit)
                rows.append({
                    "shape": label, "instance": family, "method": method, "limit_s": limit, "base": base,
                    "before_status": before["status"], "before_objective": before["objective"],
                    "before_s": round(before["seconds"], 2), "after_status": after["status"],
                    "after_objective": after["objective"], "after_s": round(after["seconds"], 2),
                    "after_peak_rss_mib": round(after["peak_rss_mib"]),
                })
                r = rows[-1]
                print(f"{label} {family} {method}: before {r['before_status']} {r['before_objective']} "
                      f"{r['before_s']} s; after {r['after_status']} {r['after_objective']} {r['after_s']} s "
                      f"({r['after_peak_rss_mib']} MiB)", flush=True)
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / "coalition_heuristics_scale.csv"
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--legacy-budget", type=float, default=15.0, help="seconds before the eager run is extrapolated")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--heuristics", metavar="BASE", help="time GRP and priority at fleet shapes against revision BASE")
    ap.add_argument("--limit", type=float, default=60.0, help="--heuristics: seconds per solve")
    args = ap.parse_args()
    if args.heuristics:
        heuristics(args.heuristics, args.limit, args.seed)
        return
    rows = []
    for n_robots, n_tasks, k in CONFIGS:
        for heavy in (False, True):
            row = measure(n_robots, n_tasks, k, heavy, args.seed, args.legacy_budget)
            rows.append(row)
            print(
                f"{n_robots:3d}r {n_tasks:3d}t k={k} subteam tasks {row['tasks_needing_subteams']:>3s}: "
                f"load {row['after_load_s']:.3f}s, load+all teams {row['after_load_plus_all_teams_s']:.2f}s "
                f"({row['minimal_teams_total']} teams, max {row['minimal_teams_max_per_task']}/task); "
                f"before {row['before_s']}s ({row['before_measured']}) x{row['speedup']}",
                flush=True,
            )
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / "dbgm_coalition_teams.csv"
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
