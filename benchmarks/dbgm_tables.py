"""The DBGM paper's protocol (Table I, Table II, failure adaptation) with robosched's
exact column beside it; the speed of Fig. 4 is ``benchmarks/dbgm_speed.py`` and the
CP-SAT hand-off ``benchmarks/dbgm_handoff.py``.

* **Table I** on the ``dbgm-table1-*`` presets (unit tasks, one robot per task; see
  :mod:`robosched.generators.coalition`): 200 x 6r-18t, 20 x 6r-100t, 20 x 10r-100t, and
  today's ``6r-18t`` preset (random durations, pairs) for the 5% target. Per method the
  paper's MS, IR, RC, Eq. (7) objective (``paper_*`` metrics of
  :func:`robosched.validate.coalition.coalition_metrics`) and robosched's ``weighted``.
* **Table II**: each required payload 16..28 as its own one-task instance of
  :func:`robosched.generators.coalition.table2_instance` (the team a method forms for that
  task alone), with and without robot R1 failed (then teams of 3 are allowed: no pair
  carries 28 without R1), against the paper's minimum-payload answers and the
  minimum-payload teams computed here; then the seven tasks as one instance.
* **Failure adaptation**: 20 ``failure`` instances; each method plans without the
  failure, then robot R1 fails at the preset's time and the method re-plans: ``dbgm`` and
  ``cpsat`` (exact) through :func:`robosched.adapt.adapt`, the list
  heuristics on the same re-planning job (kept rows frozen, robots busy with kept tasks
  blocked) through :func:`robosched.learning.coalition.adapt.shifted_problem`.

Methods that are not registered (``robosched methods coalition``) are skipped with a note.

    .venv/bin/python benchmarks/dbgm_tables.py --quick     # ~10 min on one core
    .venv/bin/python benchmarks/dbgm_tables.py             # the full protocol (CP-SAT 60 s)
    .venv/bin/python benchmarks/dbgm_tables.py --only table1 --groups 6r-18t:200 --limit 20

Instances are drawn with ``--seed`` (default 2026): the shipped checkpoint was trained on
6r-18t instances of seed 0, which must not be the test set. Writes
``benchmarks/results/dbgm_table1_runs.csv``, ``dbgm_table1_summary.csv``,
``dbgm_table2.csv``, ``dbgm_adapt_runs.csv``, ``dbgm_adapt_summary.csv`` (``--tag`` adds a
suffix).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import csv
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

from robosched.generators import generate
from robosched.generators.coalition import (
    TABLE_II_PAPER_SUBTEAMS,
    TABLE_II_REQUIRED,
    table2_instance,
)
from robosched.problems.coalition import CoalitionProblem, RobotFailure
from robosched.problems.schedule import Assignment, Schedule
from robosched.solve import METHODS, solve
from robosched.validate import metrics, validate

RESULTS = Path(__file__).resolve().parent / "results"
TABLE_METHODS = ("rand", "grp", "priority", "dbgm", "dbgm+cpsat", "cpsat")
EXACT = ("cpsat", "dbgm+cpsat")
PAPER_TABLE_I = {  # the paper's Table I: (MS, IR, RC)
    "dbgm-table1-6r-18t": {"rand": (6.06, 18.36, 75.06), "grp": (5.83, 16.98, 59.15), "dbgm": (5.73, 16.38, 57.57)},
    "dbgm-table1-6r-100t": {"rand": (24.95, 49.72, 311.0), "grp": (22.10, 32.60, 274.4), "dbgm": (21.05, 26.30, 266.5)},
    "dbgm-table1-10r-100t": {
        "rand": (14.95, 49.49, 277.2),
        "grp": (14.00, 40.00, 236.35),
        "dbgm": (13.25, 32.50, 236.7),
    },
}


def say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


def available(methods: tuple[str, ...] | list[str]) -> list[str]:
    out = []
    for m in methods:
        if ("coalition", m) in METHODS:
            out.append(m)
        else:
            say(f"note: method {m!r} is not registered for coalition yet: skipped")
    return out


def one_core() -> None:
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass


def run_method(p: CoalitionProblem, method: str, limit: float) -> tuple[object, float]:
    t0 = time.perf_counter()
    try:
        res = solve(p, method, time_limit=limit, threads=1, seed=0)
    except Exception as exc:  # a method under construction must not stop the benchmark
        say(f"  {method} on {p.name} raised {type(exc).__name__}: {exc}")
        return None, time.perf_counter() - t0
    return res, time.perf_counter() - t0


def write(name: str, rows: list[dict], tag: str) -> Path:
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / (f"{name}_{tag}.csv" if tag else f"{name}.csv")
    if not rows:
        return path
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    with path.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    say(f"wrote {path}")
    return path


def mean(values: list) -> float | None:
    vals = [v for v in values if v is not None]
    return round(statistics.fmean(vals), 3) if vals else None


# ------------------------------------------------------------------ Table I
def table1(groups: list[tuple[str, int]], methods: list[str], limit: float, seed: int) -> tuple[list, list]:
    rows = []
    for preset, count in groups:
        for p in generate("coalition", preset, count, seed=seed):
            for method in methods:
                res, wall = run_method(p, method, limit if method in EXACT else 10.0)
                ok = res is not None and res.schedule is not None
                m = res.metrics if ok else {}
                rows.append(
                    {
                        "preset": preset,
                        "instance": p.name,
                        "method": method,
                        "status": str(res.status) if res is not None else "error",
                        "time_limit": limit if method in EXACT else "",
                        "runtime_s": round(wall, 4),
                        "MS": m.get("paper_ms"),
                        "IR": m.get("paper_ir"),
                        "RC": m.get("paper_rc"),
                        "eq7": m.get("paper_objective"),
                        "weighted": m.get("weighted"),
                        "idle_rate": m.get("idle_rate"),
                        "bound": res.bound if res is not None else None,
                    }
                )
            say(f"table1 {p.name} done")
    summary = []
    for preset, _ in groups:
        exact_w = {r["instance"]: r["weighted"] for r in rows if r["preset"] == preset and r["method"] == "cpsat"}
        for method in methods:
            rs = [r for r in rows if r["preset"] == preset and r["method"] == method]
            solved = [r for r in rs if r["weighted"] is not None]
            gaps = [
                (r["weighted"] - exact_w[r["instance"]]) / exact_w[r["instance"]]
                for r in solved
                if exact_w.get(r["instance"])
            ]
            paper = PAPER_TABLE_I.get(preset, {}).get(method)
            summary.append(
                {
                    "preset": preset,
                    "method": method,
                    "instances": len(rs),
                    "solved": len(solved),
                    "MS": mean([r["MS"] for r in solved]),
                    "IR": mean([r["IR"] for r in solved]),
                    "RC": mean([r["RC"] for r in solved]),
                    "eq7": mean([r["eq7"] for r in solved]),
                    "weighted": mean([r["weighted"] for r in solved]),
                    "weighted_vs_cpsat_pct": round(100 * statistics.fmean(gaps), 2) if gaps else None,
                    "mean_runtime_s": mean([r["runtime_s"] for r in rs]),
                    "paper_MS": paper[0] if paper else None,
                    "paper_IR": paper[1] if paper else None,
                    "paper_RC": paper[2] if paper else None,
                }
            )
    return rows, summary


# ------------------------------------------------------------------ Table II
def robot_numbers(team: tuple[str, ...] | list[str]) -> list[int]:
    return sorted(int(r[1:]) for r in team)


def table2(methods: list[str], limit: float) -> list[dict]:
    rows = []
    for failed in (False, True):
        for idx, required in enumerate(TABLE_II_REQUIRED):
            p = table2_instance(failed=failed, required=(required,))
            tid = p.tasks[0].id
            usable = [tm for tm in p.feasible_teams(tid) if not (failed and "R1" in tm)]
            best = min(usable, key=lambda tm: p.team_excess(tm, tid))
            for method in methods:
                res, wall = run_method(p, method, limit)
                team: list[int] = []
                if res is not None and res.schedule is not None:
                    team = robot_numbers(res.schedule.assignments[0].robots)
                payloads = [p.robots[i - 1].payload for i in team]
                rows.append(
                    {
                        "instance": "single task",
                        "r1_failed": failed,
                        "required": required,
                        "method": method,
                        "subteam": team,
                        "payloads": payloads,
                        "excess": sum(payloads) - required if team else None,
                        "min_payload_subteam": robot_numbers(best),
                        "is_min_payload": bool(team) and sum(payloads) == sum(p.robot(r).payload for r in best),
                        "paper_subteam": list(TABLE_II_PAPER_SUBTEAMS[idx]) if not failed else "",
                        "same_as_paper": team == list(TABLE_II_PAPER_SUBTEAMS[idx]) if not failed else "",
                        "runtime_s": round(wall, 4),
                    }
                )
        # the seven tasks together: teams now compete for robots and the makespan
        p = table2_instance(failed=failed)
        for method in methods:
            res, wall = run_method(p, method, limit)
            if res is None or res.schedule is None:
                continue
            by_task = res.schedule.by_task()
            for idx, t in enumerate(p.tasks):
                team = robot_numbers(by_task[t.id].robots)
                payloads = [p.robots[i - 1].payload for i in team]
                rows.append(
                    {
                        "instance": "seven tasks",
                        "r1_failed": failed,
                        "required": t.payload,
                        "method": method,
                        "subteam": team,
                        "payloads": payloads,
                        "excess": sum(payloads) - t.payload,
                        "paper_subteam": list(TABLE_II_PAPER_SUBTEAMS[idx]) if not failed else "",
                        "same_as_paper": team == list(TABLE_II_PAPER_SUBTEAMS[idx]) if not failed else "",
                        "makespan": res.metrics.get("makespan"),
                        "runtime_s": round(wall, 4),
                    }
                )
    return rows


# ------------------------------------------------------------------ failure adaptation
def heuristic_adapt(problem: CoalitionProblem, schedule: Schedule, failure: RobotFailure, method: str):
    """A list heuristic's re-plan: the same job as ``adapt`` (kept, restarted, re-planned),
    solved by ``method`` on the shifted problem with the busy blocks first in task order."""
    from robosched.adapt import split, with_failure
    from robosched.learning.coalition.adapt import shifted_problem

    new = with_failure(problem, failure)
    frozen, _restarted, replanned = split(problem, schedule, failure)
    dur = {t.id: t.duration for t in new.tasks}
    kept = [Assignment(t, robots, s, s + dur[t]) for t, (robots, s) in frozen.items()]
    if not replanned:
        return new, Schedule(tuple(kept)), ""
    shifted, busy = shifted_problem(new, frozen, replanned, failure.time)
    shifted = replace(shifted, tasks=tuple(sorted(shifted.tasks, key=lambda t: t.id not in busy)))
    res = solve(shifted, method, threads=1, seed=0)
    if res.schedule is None:
        return new, None, res.message
    rows = [
        Assignment(a.task, a.robots, a.start + failure.time, a.end + failure.time)
        for a in res.schedule.assignments
        if a.task not in busy
    ]
    sched = Schedule(tuple(sorted(kept + rows, key=lambda a: (a.start, a.task))))
    bad = validate(new, sched)
    return new, (None if bad else sched), (f"{len(bad)} violations after mapping back" if bad else "")


def adaptation(methods: list[str], count: int, limit: float, seed: int) -> tuple[list, list]:
    from robosched.adapt import adapt

    rows = []
    for p in generate("coalition", "failure", count, seed=seed):
        failure = p.failures[0]
        # Planned without knowing the failure, task T7 (28) may come after R1 fails, and no
        # pair without R1 carries 28: teams of up to 3 keep every re-plan possible.
        plain = replace(p, failures=(), max_team_size=3)
        for method in methods:
            res, _plan_s = run_method(plain, method, limit)
            row = {"instance": p.name, "method": method, "failure": f"{failure.robot}@{failure.time}"}
            if res is None or res.schedule is None:
                rows.append({**row, "status": "no initial plan"})
                continue
            row["plan_weighted"] = res.metrics.get("weighted")
            t0 = time.perf_counter()
            message = ""
            try:
                if method in ("cpsat", "dbgm"):
                    kind = "adapt"
                    out = adapt(plain, res.schedule, failure, method=method, time_limit=limit, threads=1)
                    new, sched, message = (replace(plain, failures=(failure,)), out.schedule, out.message)
                elif method == "dbgm+cpsat":
                    kind = "adapt (cpsat)"  # the DBGM plan, exact re-plan
                    out = adapt(plain, res.schedule, failure, method="cpsat", time_limit=limit, threads=1)
                    new, sched, message = (replace(plain, failures=(failure,)), out.schedule, out.message)
                elif method != "grp":
                    # The shifted job holds robots busy with kept tasks by blocks that must
                    # start at once; GRP takes them first (instance order), rand and priority
                    # choose otherwise, so their re-plan would not be the same job.
                    rows.append({**row, "adapt_by": "none", "status": "not adapted (no adaptation for this method)"})
                    continue
                else:
                    kind = "same job, heuristic"
                    new, sched, message = heuristic_adapt(plain, res.schedule, failure, method)
            except Exception as exc:
                sched, message, kind = None, f"{type(exc).__name__}: {exc}", "error"
                new = replace(plain, failures=(failure,))
            replan_s = time.perf_counter() - t0
            if sched is not None and validate(new, sched):
                sched, message = None, "re-plan fails the validator"
            m = metrics(new, sched) if sched is not None else {}
            rows.append(
                {
                    **row,
                    "adapt_by": kind,
                    "status": "adapted" if sched is not None else "failed",
                    "adapted_weighted": m.get("weighted"),
                    "adapted_MS": m.get("paper_ms"),
                    "adapted_RC": m.get("paper_rc"),
                    "adapted_eq7": m.get("paper_objective"),
                    "replan_s": round(replan_s, 4),
                    "message": message[:120] if sched is None else "",
                }
            )
        say(f"adapt {p.name} done")
    summary = []
    adapted_by_all = {
        inst
        for inst in {r["instance"] for r in rows}
        if all(r.get("status") == "adapted" for r in rows if r["instance"] == inst and r.get("adapt_by") != "none")
    }
    for method in methods:
        rs = [r for r in rows if r["method"] == method]
        ok = [r for r in rs if r.get("status") == "adapted"]
        common = [r for r in ok if r["instance"] in adapted_by_all]
        summary.append(
            {
                "method": method,
                "instances": len(rs),
                "adapted": len(ok),
                "mean_adapted_weighted_all_adapted": mean([r["adapted_weighted"] for r in ok]),
                "instances_adapted_by_every_method": len(adapted_by_all),
                "mean_adapted_weighted_common": mean([r["adapted_weighted"] for r in common]),
                "mean_adapted_eq7_common": mean([r["adapted_eq7"] for r in common]),
                "mean_replan_s": mean([r.get("replan_s") for r in ok]),
                "max_replan_s": max((r["replan_s"] for r in ok), default=None),
            }
        )
    return rows, summary


def print_table(title: str, rows: list[dict], cols: list[str]) -> None:
    print(f"\n## {title}\n")
    print("| " + " | ".join(cols) + " |")
    print("|" + "---|" * len(cols))
    for r in rows:
        print("| " + " | ".join("" if r.get(c) is None else str(r.get(c)) for c in cols) + " |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer instances, shorter CP-SAT limits")
    ap.add_argument("--only", default="table1,table2,adapt", help="comma-separated parts to run")
    ap.add_argument("--methods", default=",".join(TABLE_METHODS))
    ap.add_argument("--seed", type=int, default=2026, help="instance seed (the shipped checkpoint trained on seed 0)")
    ap.add_argument("--tag", default="", help="suffix for the result files")
    ap.add_argument("--groups", default="", help="Table I groups instead of the default: preset:count,...")
    ap.add_argument("--limit", type=float, default=None, help="CP-SAT seconds instead of the default (60; 5 quick)")
    args = ap.parse_args()
    one_core()
    parts = set(args.only.split(","))
    methods = available(args.methods.split(","))
    tag = args.tag or ("quick" if args.quick else "")
    if args.quick:
        groups = [("dbgm-table1-6r-18t", 10), ("dbgm-table1-6r-100t", 2), ("dbgm-table1-10r-100t", 2), ("6r-18t", 5)]
        limit, adapt_count = 5.0, 20
    else:
        groups = [
            ("dbgm-table1-6r-18t", 200),
            ("dbgm-table1-6r-100t", 20),
            ("dbgm-table1-10r-100t", 20),
            ("6r-18t", 200),
        ]
        limit, adapt_count = 60.0, 20
    if args.groups:
        groups = [(g.split(":")[0], int(g.split(":")[1])) for g in args.groups.split(",")]
    if args.limit is not None:
        limit = args.limit
    say(f"methods: {', '.join(methods)}; CP-SAT limit {limit:g} s, threads=1")
    if "table1" in parts:
        rows, summary = table1(groups, methods, limit, args.seed)
        write("dbgm_table1_runs", rows, tag)
        write("dbgm_table1_summary", summary, tag)
        print_table(
            "Table I (paper metrics; weighted = robosched's objective)",
            summary,
            [
                "preset",
                "method",
                "solved",
                "MS",
                "IR",
                "RC",
                "eq7",
                "weighted",
                "weighted_vs_cpsat_pct",
                "mean_runtime_s",
                "paper_MS",
                "paper_IR",
                "paper_RC",
            ],
        )
    if "table2" in parts:
        rows = table2(methods, limit)
        write("dbgm_table2", rows, tag)
        print_table(
            "Table II",
            rows,
            [
                "instance",
                "r1_failed",
                "required",
                "method",
                "subteam",
                "payloads",
                "min_payload_subteam",
                "is_min_payload",
                "paper_subteam",
                "same_as_paper",
            ],
        )
    if "adapt" in parts:
        rows, summary = adaptation(methods, adapt_count, limit, args.seed)
        write("dbgm_adapt_runs", rows, tag)
        write("dbgm_adapt_summary", summary, tag)
        print_table("Failure adaptation", summary, list(summary[0]) if summary else [])


if __name__ == "__main__":
    main()
