"""Failure adaptation at fleet scale: ``adapt`` and ``simulate --replan`` on the fleet presets.

Why: at fleet scale re-planning has its own targets, apart from planning: ``adapt --method
dbgm`` should re-plan a ``100r-1000t`` plan after a robot failure in at most 1 s, and
``simulate`` with ``--replan dbgm`` at a 100 ms budget should finish every run where a
continuation exists.
The fleet study (``coalition_fleet.py``) times planning only; this script times the
re-plans, on the same instances (the fleet presets under seed 3503).

Per instance: the plan is DBGM's schedule (``solve(..., "dbgm")``). The failing robot is the
one with the most planned work starting after the failure time, a third of the planned
makespan (so the re-plan has the most to move), and:

* **adapt**: :func:`robosched.adapt.adapt` with each method in ``--methods`` (in this process,
  after one warm-up re-plan, so the time is the re-plan's and not the import of torch), and
  the ``robosched adapt`` command in a fresh process (``cli_s``: the wall time a user waits,
  interpreter and imports included). Every adapted schedule is checked by the validator on
  the instance with the failure added.
* **simulate**: :func:`robosched.execution.simulate` with 10% lognormal duration noise, the
  same failure, ``--runs`` runs per policy and a ``--budget`` per re-plan (100 ms by default),
  policies ``none`` (keep the plan: a continuation without re-planning may not exist, since
  the failed robot's tasks are lost), ``greedy`` and ``dbgm``. A run "finishes" when every
  task finished and the executed schedule is valid.

Files (``benchmarks/results/``): ``coalition_fleet_adapt.csv`` and
``coalition_fleet_simulate.csv``, one row per (instance, method) and (instance, policy).

    nice .venv/bin/python benchmarks/coalition_fleet_adapt.py --presets 100r-1000t --count 3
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

from coalition_fleet import _append  # the fleet study's CSV writer (a changed column set is rewritten)

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

RESULTS = Path(__file__).resolve().parent / "results"
SEED = 3503
ADAPT_FIELDS = ["preset", "instance", "objective_kind", "plan_objective", "robot", "at", "replanned", "method",
                "limit_s", "status", "objective", "valid", "adapt_s", "cli_s", "dbgm_tasks", "message"]
SIM_FIELDS = ["preset", "instance", "robot", "at", "policy", "budget_s", "runs", "completed", "valid",
              "makespan_mean", "planned_makespan", "replans_mean", "replan_latency_mean_s", "replan_latency_max_s"]


def say(msg: str) -> None:
    print(msg, flush=True)


def failure_for(problem: Any, plan: Any) -> tuple[str, int]:
    """The robot with the most planned work starting after a third of the planned makespan, and that time."""
    from robosched.validate import makespan

    at = max(1, makespan(problem, plan) // 3)
    work: dict[str, int] = {}
    for a in plan.assignments:
        if a.start >= at:
            for r in a.robots:
                work[r] = work.get(r, 0) + a.end - a.start
    return max(sorted(work), key=lambda r: work[r]), at


def cli_seconds(problem: Any, planned: Any, robot: str, at: int, method: str, limit: float) -> float:
    """Wall seconds of ``robosched adapt`` in a fresh process (interpreter and imports included)."""
    from robosched.io import save_problem, save_result

    with tempfile.TemporaryDirectory() as tmp:
        inst, sched = Path(tmp) / "inst.json", Path(tmp) / "plan.json"
        save_problem(problem, inst)
        save_result(planned, sched)
        exe = Path(sys.executable).parent / "robosched"
        t0 = time.perf_counter()
        subprocess.run([str(exe), "adapt", str(inst), str(sched), "--robot", robot, "--at", str(at), "-m", method,
                        "-t", str(limit), "--threads", "1", "-q", "-o", str(Path(tmp) / "out.json")],
                       check=True, capture_output=True)
        return round(time.perf_counter() - t0, 3)


def run(presets: list[str], count: int, methods: list[str], limit: float, runs: int, budget: float,
        results: Path) -> None:
    from robosched.adapt import adapt, with_failure
    from robosched.execution import Disturbances
    from robosched.execution import simulate as simulate_all
    from robosched.execution.disturbances import RobotDown
    from robosched.execution.simulate import summary
    from robosched.generators import rng_for
    from robosched.generators.coalition import generate_one
    from robosched.problems import RobotFailure
    from robosched.solve import solve
    from robosched.validate import validate

    results.mkdir(parents=True, exist_ok=True)
    warm = False
    for preset in presets:
        for k in range(count):
            problem = generate_one(preset, rng_for(SEED, k), f"{preset}-{k:04d}")
            planned = solve(problem, "dbgm", time_limit=60, threads=1)
            assert planned.schedule is not None, planned.message
            robot, at = failure_for(problem, planned.schedule)
            failure = RobotFailure(robot, at)
            failed = with_failure(problem, failure)
            base = {"preset": preset, "instance": problem.name, "objective_kind": problem.objective,
                    "plan_objective": planned.objective, "robot": robot, "at": at}
            if not warm:  # the first re-plan of a process loads the network: not a re-plan's time
                adapt(problem, planned.schedule, failure, method="dbgm", time_limit=limit, threads=1)
                warm = True
            for method in methods:
                t0 = time.perf_counter()
                res = adapt(problem, planned.schedule, failure, method=method, time_limit=limit, threads=1)
                took = round(time.perf_counter() - t0, 3)
                ok = res.schedule is not None and validate(failed, res.schedule) == []
                meta = res.schedule.metadata if res.schedule is not None else {}
                row = {**base, "replanned": len(meta.get("replanned", [])), "method": method, "limit_s": limit,
                       "status": res.status.value, "objective": res.objective, "valid": ok, "adapt_s": took,
                       "cli_s": cli_seconds(problem, planned, robot, at, method, limit),
                       "dbgm_tasks": res.metrics.get("dbgm_tasks", ""), "message": (res.message or "")[:160]}
                say(json.dumps({k: row[k] for k in ("instance", "method", "status", "objective", "valid", "adapt_s",
                                                    "cli_s", "dbgm_tasks")}))
                _append(results / "coalition_fleet_adapt.csv", ADAPT_FIELDS, row)
            d = Disturbances(noise=0.1, failures=(RobotDown(robot, at),))
            records = simulate_all(problem, planned.schedule, d, runs, 0, ["none", "greedy", "dbgm"], budget)
            for s in summary(records):
                row = {"preset": preset, "instance": problem.name, "robot": robot, "at": at, "budget_s": budget, **s}
                say(json.dumps({k: row.get(k) for k in ("instance", "policy", "completed", "valid", "makespan_mean",
                                                        "replan_latency_max_s")}))
                _append(results / "coalition_fleet_simulate.csv", SIM_FIELDS, row)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="100r-1000t")
    ap.add_argument("--count", type=int, default=3, help="instances per preset")
    ap.add_argument("--methods", default="dbgm,greedy", help="adapt methods")
    ap.add_argument("--limit", type=float, default=10.0, help="adapt's time limit (the command's default)")
    ap.add_argument("--runs", type=int, default=10, help="simulated runs per policy")
    ap.add_argument("--budget", type=float, default=0.1, help="seconds per re-plan in the simulation")
    ap.add_argument("--results", type=Path, default=RESULTS)
    a = ap.parse_args()
    run(a.presets.split(","), a.count, a.methods.split(","), a.limit, a.runs, a.budget, a.results)


if __name__ == "__main__":
    main()
