"""How a plan holds up under 10% duration noise and one disruption, per re-planning
policy and budget, against a hindsight reference.

Settings (the same seeds for every policy and budget, so all meet the same noise and disruptions):

* **coalition**: the DBGM failure set-up (preset ``failure``: 6 robots, 18 tasks). The plan
  is CP-SAT's best (10 s) for the instance *without* its announced failure; during
  execution one random robot fails at a random time within the planned makespan.
  Policies: ``none``, ``greedy``, ``dbgm``; ``cpsat`` and ``dbgm+cpsat`` per budget.
* **temporal**: ScheduleNet medium-r5 (40-50 tasks, 5 robots); the plan is CP-SAT's best
  at 10 s; one random robot failure. Policies: ``none``, ``edf``, ``gnn``; ``cpsat`` and
  ``gnn+cpsat`` per budget.
* **transport**: the IFAC cell (``ifac-fixed``); the plan is the best of CP-SAT (10 s) and
  the DQN (both checkpoints); one random machine breakdown, repaired after a tenth of the
  planned makespan. Policies: ``none``, ``fifo``, ``priority``, ``dqn``, ``hopnet``;
  ``cpsat``, ``dqn+cpsat``, ``hopnet+cpsat`` and ``milp`` per budget.

Budgets: a heuristic or a learned policy has no time limit (it answers when done), so it
runs once and its latency says which budgets it meets; the CP-SAT policies (the budget
includes building the model) run at each of ``--budgets`` from 100 ms up (at 10 ms CP-SAT
cannot build its model on these instances, so it does not run there).

Hindsight reference, per run: CP-SAT for ``--hindsight`` seconds on the realised instance
(durations as they happened, the disruption known from the start; the issue asks for 60 s,
the default 10 s keeps the benchmark near a quarter of an hour), one thread; the
reference is the better of that and every valid executed makespan of the run ("best
known"). Every executed schedule is validated against its realised instance.

    nice .venv/bin/python benchmarks/execution_robustness.py                 # all kinds, ~15 min
    .venv/bin/python benchmarks/execution_robustness.py --kinds transport --quick

Writes ``benchmarks/results/execution_robustness_KIND_{runs,summary}.csv`` and
``execution_robustness_KIND.png`` (executed / best known against the budget, per policy).
"""

from __future__ import annotations

import argparse
import csv
from dataclasses import replace
from pathlib import Path

import numpy as np

from robosched.execution import Disturbances, simulate
from robosched.generators import generate
from robosched.solve import solve
from robosched.validate import makespan

RESULTS = Path(__file__).resolve().parent / "results"
# kind: (preset, budget-free policies, policies with a time budget, disturbances)
SETTINGS = {
    "coalition": ("failure", ("none", "greedy", "dbgm"), ("cpsat", "dbgm+cpsat"), {"random_failures": 1}),
    "temporal": ("medium-r5", ("none", "edf", "gnn"), ("cpsat", "gnn+cpsat"), {"random_failures": 1}),
    "transport": ("ifac-fixed", ("none", "fifo", "priority", "dqn", "hopnet"), ("cpsat", "dqn+cpsat", "hopnet+cpsat", "milp"),
                  {"random_breakdowns": 1}),
}


def plans(kind: str, preset: str, count: int, seed: int) -> list:
    """(problem, plan) for the first ``count`` instances planned within 10 s."""
    if kind == "transport":
        p = generate(kind, preset, 1, seed=seed)[0]
        found = [solve(p, "cpsat", time_limit=10.0, threads=1).schedule, solve(p, "dqn").schedule,
                 solve(p, "dqn", checkpoint="fixed").schedule]
        best = min((s for s in found if s is not None), key=lambda s: makespan(p, s))
        return [(p, best)]
    out = []
    i = 0
    while len(out) < count and i < 10 * count:
        p = replace(generate(kind, preset, 1, seed=seed + i)[0], name=f"{preset}-seed{seed + i}")
        i += 1
        if kind == "coalition":
            p = replace(p, failures=())  # planned without the failure: it is the disturbance
        r = solve(p, "cpsat", time_limit=10.0, threads=1)
        if r.schedule is not None:
            out.append((p, r.schedule))
    return out


def hindsight(kind: str, record, problem, seconds: float) -> int | None:
    """CP-SAT's makespan on the realised instance, everything known from the start."""
    real = record.realised(problem)
    if kind == "coalition":
        real = replace(real, objective="makespan")
    r = solve(real, "cpsat", time_limit=seconds, threads=1)
    if r.schedule is None and kind == "temporal":  # deadlines the noise broke: the work, finished late
        real = replace(real, tasks=tuple(replace(t, deadline=None) for t in real.tasks))
        r = solve(real, "cpsat", time_limit=seconds, threads=1)
    return None if r.schedule is None else int(makespan(real, r.schedule))


def summarise(rows: list[dict], budgets: list[float]) -> list[dict]:
    """Per policy and budget: completion, makespan mean / p95, ratio to best known, latency."""
    out = []
    ok_runs = {(r["instance"], r["run"]) for r in rows if r["completed"] and r["policy"] != "none"}
    for (policy, budget) in dict.fromkeys((r["policy"], r["budget_s"]) for r in rows):
        rs = [r for r in rows if r["policy"] == policy and r["budget_s"] == budget]
        ok = [r for r in rs if r["completed"] and r["valid"]]
        ms = [r["makespan"] for r in ok]
        lat = [r["replan_latency_s"] for r in rs if r["replan_latency_s"] is not None]
        ratio = [r["makespan"] / r["best_known"] for r in ok if r["best_known"]]
        meets = [b for b in budgets if lat and float(np.percentile(lat, 95)) <= b]
        out.append({
            "policy": policy, "budget_s": budget, "runs": len(rs),
            "completed": round(sum(bool(r["completed"]) for r in rs) / len(rs), 4),
            # among runs with a feasible continuation: some re-planning policy completed the run
            # (where none did, the re-plans say why: e.g. no team left that can do a task)
            "completed_where_feasible": round(sum(bool(r["completed"]) for r in rs if (r["instance"], r["run"]) in ok_runs)
                                              / max(1, sum((r["instance"], r["run"]) in ok_runs for r in rs)), 4),
            "valid": round(len(ok) / len(rs), 4),
            "makespan_mean": round(float(np.mean(ms)), 2) if ms else None,
            "makespan_p95": round(float(np.percentile(ms, 95)), 2) if ms else None,
            "vs_best_known_mean": round(float(np.mean(ratio)), 4) if ratio else None,
            "vs_hindsight_mean": round(float(np.mean([r["makespan"] / r["hindsight"] for r in ok if r["hindsight"]])), 4)
            if ok else None,
            "latency_mean_s": round(float(np.mean(lat)), 4) if lat else None,
            "latency_p95_s": round(float(np.percentile(lat, 95)), 4) if lat else None,
            "meets_budgets_s": " ".join(str(b) for b in meets) if budget == "any" else "",
        })
    return out


def plot(summary_rows: list[dict], budgets: list[float], path: Path, title: str) -> None:
    """Mean executed / best known against the re-plan budget: a line per CP-SAT policy, a
    level line per budget-free policy from the budget its p95 latency meets (policies
    that finish fewer than half of the runs are left out)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.2, 3.8))
    xs = budgets
    for pol in dict.fromkeys(r["policy"] for r in summary_rows):
        rs = [r for r in summary_rows if r["policy"] == pol and r["vs_best_known_mean"] is not None]
        if not rs or rs[0]["completed"] < 0.5:  # a mean over the few runs that finished would mislead
            continue
        label = f"{pol} ({rs[0]['completed']:.0%} finished)"
        if rs[0]["budget_s"] == "any":
            lat = rs[0]["latency_p95_s"]
            x = [b for b in xs if lat is None or lat <= b] or [xs[-1]]
            ax.plot(x, [rs[0]["vs_best_known_mean"]] * len(x), marker="s", ls="--", label=label)
        else:
            ax.plot([r["budget_s"] for r in rs], [r["vs_best_known_mean"] for r in rs], marker="o", label=label)
    ax.set_xscale("log")
    ax.set_xlabel("re-plan budget (s); budget-free policies from the budget their p95 latency meets")
    ax.set_ylabel("executed / best known makespan")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--instances", type=int, default=3)
    ap.add_argument("--runs", type=int, default=10, help="runs per instance (transport: the one cell, x instances)")
    ap.add_argument("--budgets", default="0.01,0.1,1.0")
    ap.add_argument("--hindsight", type=float, default=10.0)
    ap.add_argument("--noise", type=float, default=0.1)
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--kinds", default="coalition,temporal,transport")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--summarise-only", action="store_true", help="re-read the runs CSVs, rewrite summaries and plots")
    args = ap.parse_args()
    if args.quick:
        args.instances, args.runs, args.hindsight = 1, 3, 2.0
    budgets = [float(b) for b in args.budgets.split(",")]
    RESULTS.mkdir(exist_ok=True)
    for kind in args.kinds.split(","):
        preset, free, timed, extra = SETTINGS[kind]
        d = Disturbances(args.noise, "lognormal", **extra)
        runs = args.runs * (args.instances if kind == "transport" else 1)
        rows: list[dict] = []
        if args.summarise_only:
            rows = _read_runs(RESULTS / f"execution_robustness_{kind}_runs.csv")
        for p, plan in ([] if args.summarise_only else plans(kind, preset, args.instances, args.seed)):
            recs = [(r, "any") for r in simulate(p, plan, d, runs, args.seed, free, max(budgets))]
            for b in (b for b in budgets if b >= 0.1):
                recs += [(r, b) for r in simulate(p, plan, d, runs, args.seed, timed, b)]
            ref = {}
            for r, _ in recs:
                if r.policy == "none" and r.run not in ref:
                    ref[r.run] = hindsight(kind, r, p, args.hindsight)
            best = {}
            for r, _ in recs:
                cand = [x for x in (ref.get(r.run), r.makespan if r.completed and r.valid else None) if x is not None]
                best[r.run] = min([best.get(r.run, 10**9), *cand])
            for r, b in recs:
                lat = [x.latency_s for x in r.replans]
                rows.append({
                    "kind": kind, "instance": p.name, "policy": r.policy, "budget_s": b, "run": r.run,
                    "completed": r.completed, "valid": bool(r.valid), "makespan": r.makespan,
                    "planned_makespan": r.planned_makespan, "hindsight": ref.get(r.run), "best_known": best[r.run],
                    "replan_latency_s": round(max(lat), 4) if lat else None, "replans": len(r.replans),
                    "disruptions": " ".join([f"{f.robot}@{f.time}" for f in r.failures]
                                            + [f"{x.machine}@{x.time}+{x.repair}" for x in r.breakdowns]),
                    "broken": r.broken,
                })
            print(f"{kind} {p.name}: done", flush=True)
        table = summarise(rows, budgets)
        for s in table:
            print(f"  {kind:9s} {s['policy']:>10} @{s['budget_s']!s:>4}: completed {s['completed']:.0%} "
                  f"({s['completed_where_feasible']:.0%} where feasible), "
                  f"valid {s['valid']:.0%}, mean {s['makespan_mean']} (p95 {s['makespan_p95']}), vs best known "
                  f"{s['vs_best_known_mean']}, vs hindsight {s['vs_hindsight_mean']}, latency p95 {s['latency_p95_s']} s",
                  flush=True)
        plot(table, budgets, RESULTS / f"execution_robustness_{kind}.png",
             f"{preset}: noise {args.noise}, one {'breakdown' if kind == 'transport' else 'robot failure'}, "
             f"{len(rows) // max(1, len(free) + len(timed) * sum(b >= 0.1 for b in budgets))} runs per policy")
        for name, data in ((f"execution_robustness_{kind}_runs.csv", rows),
                           (f"execution_robustness_{kind}_summary.csv", table)):
            with open(RESULTS / name, "w", newline="") as f:
                w = csv.DictWriter(f, fieldnames=list(data[0]))
                w.writeheader()
                w.writerows(data)


def _read_runs(path: Path) -> list[dict]:
    """The runs CSV back as rows of the types :func:`summarise` takes."""
    import pandas as pd

    df = pd.read_csv(path)
    rows = []
    for rec in df.to_dict("records"):
        rec = {k: (None if isinstance(v, float) and np.isnan(v) else v) for k, v in rec.items()}
        rec["budget_s"] = "any" if rec["budget_s"] == "any" else float(rec["budget_s"])
        rows.append(rec)
    return rows


if __name__ == "__main__":
    main()
