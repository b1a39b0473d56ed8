"""robosched's transport ``cpsat`` against a textbook CP-SAT job-shop model on classic instances.

Why: robosched's model once proved fewer optima than a 40-line textbook model on classic
job shops (no robots). This script is that comparison, reproducible:
both models on the same instances, one thread, the same time limit, interleaved in one
run (per instance the order alternates, so machine load hits both alike). Instances and
their optima (or best known bounds, for the few open ones) come from job_shop_lib's
bundled benchmark set, a benchmark-only extra::

    .venv/bin/pip install --no-deps job-shop-lib==1.7.2   # it pins ortools<9.13; robosched needs newer

Every robosched schedule passes the contract (``robosched.solve``); the textbook model's
schedules are checked by the same validator.

    .venv/bin/python benchmarks/transport_classic.py --quick             # 6 instances, 5 s
    nice .venv/bin/python benchmarks/transport_classic.py                # 24 instances, 30 s (~30 min)
    .venv/bin/python benchmarks/transport_classic.py --rules             # dispatch rules vs job_shop_lib's
    .venv/bin/python benchmarks/transport_classic.py --overhead          # one solve call vs PyJobShop

Writes ``benchmarks/results/transport_classic[_quick]{_runs,_summary}.csv`` (``--rules``:
``transport_classic_rules.csv``, ``--overhead``: ``transport_classic_overhead.csv``). ``--models`` picks among :data:`MODELS`; a model
``cpsat:key=value,...`` passes CP-SAT options to robosched's method (separate models
with ``;`` when one has several options).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from collections.abc import Callable
from itertools import pairwise
from pathlib import Path
from typing import Any

from ortools.sat.python import cp_model

from robosched.formulations.cpsat.transport.bounds import minimise_latest_end
from robosched.problems.schedule import OperationRun, Schedule
from robosched.problems.transport import Job, Operation, Station, TransportProblem
from robosched.solve import solve
from robosched.validate import makespan, validate

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"

# ft, la, abz, orb, swv, yn and ta, from 36 to 400 operations: some proven in seconds,
# some open at 30 s, so both proof counts and gaps say something
FULL = [
    "ft06", "ft10", "ft20", "la05", "la10", "la16", "la20", "la24", "la29", "la36", "la40", "abz5",
    "abz7", "orb01", "orb05", "orb10", "swv01", "swv06", "swv11", "yn1", "ta01", "ta11", "ta21", "ta41",
]
QUICK = ["ft06", "la16", "orb01", "abz5", "ft10", "la36"]


# ---------------------------------------------------------------------- instances
def load(name: str) -> tuple[TransportProblem, int, int]:
    """The instance as a robot-free TransportProblem (as ``read_jssp`` builds it), and
    (reference makespan, lower bound): the optimum where known, else the best known upper
    bound and job_shop_lib's lower bound."""
    try:
        from job_shop_lib.benchmarking import load_benchmark_instance
    except ImportError:
        sys.exit("job_shop_lib is needed: .venv/bin/pip install --no-deps job-shop-lib==1.7.2")
    inst = load_benchmark_instance(name)
    stations = tuple(Station(f"M{m}", "machine") for m in range(inst.num_machines))
    jobs = tuple(
        Job(f"J{j + 1}", tuple(Operation(tuple(f"M{m}" for m in op.machines), op.duration) for op in ops))
        for j, ops in enumerate(inst.jobs)
    )
    meta = inst.metadata
    ref = meta.get("optimum") or meta["upper_bound"]
    return TransportProblem(stations=stations, jobs=jobs, name=name), int(ref), int(meta["lower_bound"])


# ---------------------------------------------------------------------- the textbook model
def textbook(problem: TransportProblem, time_limit: float, seed: int) -> dict[str, Any]:
    """The OR-Tools job-shop example: one interval per operation, NoOverlap per machine,
    precedences within a job, makespan = max of job ends, minimised. Nothing else."""
    m = cp_model.CpModel()
    horizon = sum(op.processing for job in problem.jobs for op in job.operations)
    by_machine: dict[str, list[cp_model.IntervalVar]] = {}
    starts: dict[tuple[int, int], cp_model.IntVar] = {}
    ends = []
    for j, job in enumerate(problem.jobs):
        prev = None
        for k, op in enumerate(job.operations):
            s = m.new_int_var(0, horizon, f"s{j}_{k}")
            iv = m.new_fixed_size_interval_var(s, op.processing, f"i{j}_{k}")
            by_machine.setdefault(op.machines[0], []).append(iv)
            starts[(j, k)] = s
            if prev is not None:
                m.add(s >= prev)
            prev = s + op.processing
        ends.append(prev)
    minimise_latest_end(m, by_machine, ends, horizon)  # NoOverlap per machine, makespan minimised
    solver = cp_model.CpSolver()
    solver.parameters.max_time_in_seconds = time_limit
    solver.parameters.num_workers = 1
    solver.parameters.random_seed = seed
    t0 = time.perf_counter()
    code = solver.solve(m)
    wall = time.perf_counter() - t0
    if code not in (cp_model.OPTIMAL, cp_model.FEASIBLE):
        return {"status": "unknown", "makespan": None, "bound": solver.best_objective_bound, "time_s": wall}
    runs = tuple(
        OperationRun(job.id, k, op.machines[0], solver.value(starts[(j, k)]), solver.value(starts[(j, k)]) + op.processing)
        for j, job in enumerate(problem.jobs)
        for k, op in enumerate(job.operations)
    )
    sched = Schedule(operations=runs)
    problems = validate(problem, sched)
    if problems:  # never expected; a benchmark must not count a wrong schedule
        raise RuntimeError(f"textbook schedule rejected on {problem.name}: {problems[:3]}")
    value = makespan(problem, sched)
    assert value == round(solver.objective_value)
    status = "optimal" if code == cp_model.OPTIMAL else "feasible"
    return {"status": status, "makespan": value, "bound": math.ceil(solver.best_objective_bound - 1e-6), "time_s": wall}


def robosched_cpsat(options: dict[str, Any]) -> Callable[[TransportProblem, float, int], dict[str, Any]]:
    def run(problem: TransportProblem, time_limit: float, seed: int) -> dict[str, Any]:
        t0 = time.perf_counter()
        res = solve(problem, "cpsat", time_limit=time_limit, threads=1, seed=seed, **options)
        wall = time.perf_counter() - t0
        first = next((t.time for t in res.trace if t.objective is not None), None)
        return {
            "status": str(res.status), "makespan": res.objective, "bound": res.bound, "time_s": wall,
            "first_solution_s": first, "relaxation": res.metrics.get("relaxation", ""),
        }

    return run


MODELS: dict[str, Callable[[TransportProblem, float, int], dict[str, Any]]] = {
    "textbook": textbook,
    "cpsat": robosched_cpsat({}),
}


def model(name: str) -> Callable[[TransportProblem, float, int], dict[str, Any]]:
    """A model of :data:`MODELS`, or ``cpsat:key=value,...`` (robosched with options)."""
    if name in MODELS:
        return MODELS[name]
    base, _, opts = name.partition(":")
    if base != "cpsat" or not opts:
        sys.exit(f"unknown model {name!r} (one of {', '.join(MODELS)}, or cpsat:key=value,...)")
    parsed: dict[str, Any] = {}
    for item in opts.split(","):
        k, _, v = item.partition("=")
        parsed[k] = {"true": True, "false": False}.get(v.lower(), int(v) if v.lstrip("-").isdigit() else v)
    return robosched_cpsat(parsed)


# ---------------------------------------------------------------------- tables
def geo_gap(ratios: list[float]) -> float:
    """Geometric mean of makespan / reference, as a percentage above the reference."""
    return 100 * (math.exp(sum(math.log(r) for r in ratios) / len(ratios)) - 1)


def write(path: Path, rows: list[dict]) -> None:
    if not rows:
        return
    RESULTS.mkdir(parents=True, exist_ok=True)
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {path}")


def print_table(rows: list[dict], cols: list[str]) -> None:
    widths = [max(len(c), *(len(str(r.get(c, ""))) for r in rows)) for c in cols]
    print("  ".join(c.ljust(w) for c, w in zip(cols, widths)))
    for r in rows:
        print("  ".join(str(r.get(c, "")).ljust(w) for c, w in zip(cols, widths)), flush=True)


def summarise(rows: list[dict], names: list[str]) -> list[dict]:
    out = []
    for name in names:
        mine = [r for r in rows if r["model"] == name]
        with_schedule = [r for r in mine if r["makespan"] is not None]
        out.append({
            "model": name,
            "instances": len(mine),
            "proven": sum(r["status"] == "optimal" for r in mine),
            "at_reference": sum(r["makespan"] is not None and r["makespan"] <= r["reference"] for r in mine),
            "geo_gap_pct": round(geo_gap([r["makespan"] / r["reference"] for r in with_schedule]), 3)
            if len(with_schedule) == len(mine) else None,
            "mean_time_s": round(sum(r["time_s"] for r in mine) / len(mine), 2),
        })
    return out


def run_models(instances: list[str], names: list[str], time_limit: float, seed: int, tag: str) -> None:
    fns = {n: model(n) for n in names}
    rows = []
    for i, inst in enumerate(instances):
        problem, ref, lb = load(inst)
        order = names[i % len(names):] + names[: i % len(names)]  # interleaved, alternating
        for name in order:
            out = fns[name](problem, time_limit, seed)
            gap = None if out["makespan"] is None else round(100 * (out["makespan"] / ref - 1), 3)
            rows.append({"instance": inst, "size": f"{len(problem.jobs)}x{len(problem.machines)}", "reference": ref,
                         "reference_lb": lb, "model": name, **out, "gap_pct": gap})
            r = rows[-1]
            print(f"{inst:6} {name:28} {r['status']:8} {r['makespan']} bound {r['bound']} ref {ref} "
                  f"gap {gap}% {r['time_s']:.1f}s", flush=True)
    for r in rows:
        r["time_s"] = round(r["time_s"], 2)
    write(RESULTS / f"transport_classic{tag}_runs.csv", rows)
    summary = summarise(rows, names)
    write(RESULTS / f"transport_classic{tag}_summary.csv", summary)
    print_table(summary, list(summary[0]))


# ---------------------------------------------------------------------- dispatch rules
# robosched's rules and job_shop_lib's rule of the same name. Its "first come first served"
# is the fewest operations done (position in the job), not robosched's FIFO (earliest
# arrival in the queue): paired for the record, not the same rule.
RULE_PAIRS = {
    "spt": "shortest_processing_time", "mwkr": "most_work_remaining", "mor": "most_operations_remaining",
    "fifo": "first_come_first_served", "fdd_mwkr": None,
}


def run_rules(instances: list[str], tag: str) -> None:
    """Each rule's makespan: robosched's dispatcher (default scheme, non-delay here, and
    the active scheme) against job_shop_lib's (its default
    ready-operation filter: dominated, then non-immediate operations), same instances."""
    from job_shop_lib.benchmarking import load_benchmark_instance
    from job_shop_lib.dispatching.rules import DispatchingRuleSolver

    rows = []
    for inst in instances:
        problem, ref, _ = load(inst)
        jsl_inst = load_benchmark_instance(inst)
        for ours, theirs in RULE_PAIRS.items():
            method, opts = ("fifo", {}) if ours == "fifo" else ("priority", {"rule": ours})
            res = solve(problem, method, **opts)
            active = solve(problem, method, scheme="active", **opts)
            jsl = DispatchingRuleSolver(theirs).solve(jsl_inst).makespan() if theirs else None
            rows.append({"instance": inst, "rule": ours, "robosched": res.objective, "robosched_active": active.objective,
                         "job_shop_lib": jsl, "ratio": round(res.objective / jsl, 4) if jsl else None,
                         "reference": ref})
    write(RESULTS / f"transport_classic_rules{tag}.csv", rows)
    table = []
    for rule in RULE_PAIRS:
        mine = [r for r in rows if r["rule"] == rule]
        paired = [r for r in mine if r["job_shop_lib"]]
        table.append({
            "rule": rule,
            "robosched_geo_gap_pct": round(geo_gap([r["robosched"] / r["reference"] for r in mine]), 2),
            "active_scheme_geo_gap_pct": round(geo_gap([r["robosched_active"] / r["reference"] for r in mine]), 2),
            "job_shop_lib_geo_gap_pct": round(geo_gap([r["job_shop_lib"] / r["reference"] for r in paired]), 2)
            if paired else None,
            "mean_ratio": round(sum(r["ratio"] for r in paired) / len(paired), 4) if paired else None,
            "mean_makespan": round(sum(r["robosched"] for r in mine) / len(mine), 1),
            "job_shop_lib_mean_makespan": round(sum(r["job_shop_lib"] for r in paired) / len(paired), 1)
            if paired else None,
        })
    print_table(table, list(table[0]))


# ---------------------------------------------------------------------- per-call overhead
def pyjobshop_solve(problem: TransportProblem, time_limit: float) -> float:
    """PyJobShop (the benchmark extra) on the same instance, one worker: its makespan."""
    from pyjobshop import Model

    m = Model()
    machines = {st.id: m.add_machine() for st in problem.machines}
    for job in problem.jobs:
        j = m.add_job()
        tasks = [m.add_task(job=j) for _ in job.operations]
        for t, op in zip(tasks, job.operations):
            m.add_mode(t, machines[op.machines[0]], op.processing)
        for a, b in pairwise(tasks):
            m.add_end_before_start(a, b)
    m.set_objective(weight_makespan=1)
    return m.solve(time_limit=time_limit, display=False, num_workers=1).objective


def run_overhead(instances: list[str], repeats: int) -> None:
    """Wall time of one solve call per method, in this process, imports excluded (a
    first call of each is made and not counted): the median of ``repeats`` calls."""
    import statistics

    calls: dict[str, Callable[[TransportProblem], object]] = {
        "robosched cpsat": lambda p: solve(p, "cpsat", time_limit=30, threads=1).objective,
        "textbook": lambda p: textbook(p, 30, 0)["makespan"],
    }
    try:
        import pyjobshop  # noqa: F401

        calls["pyjobshop"] = lambda p: pyjobshop_solve(p, 30)
    except ImportError:
        print("pyjobshop absent (pip install pyjobshop==0.0.9): not timed", file=sys.stderr)
    rows = []
    for inst in instances:
        problem, ref, _ = load(inst)
        for name, call in calls.items():
            call(problem)  # imports and first-call costs, not counted
            times, values = [], set()
            for _ in range(repeats):
                t0 = time.perf_counter()
                values.add(call(problem))
                times.append(time.perf_counter() - t0)
            rows.append({"instance": inst, "method": name, "makespan": sorted(values), "reference": ref,
                         "median_ms": round(1000 * statistics.median(times), 1),
                         "min_ms": round(1000 * min(times), 1)})
    write(RESULTS / "transport_classic_overhead.csv", rows)
    print_table(rows, list(rows[0]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="6 instances, 5 s each")
    ap.add_argument("--instances", default="", help="comma-separated job_shop_lib names (default: the 24 of FULL)")
    ap.add_argument("--models", default="textbook,cpsat")
    ap.add_argument("--time-limit", type=float, default=None, help="seconds per run (30; --quick: 5)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rules", action="store_true", help="compare the dispatch rules with job_shop_lib's instead")
    ap.add_argument("--overhead", action="store_true", help="time one solve call (ft06, la01) against PyJobShop")
    ap.add_argument("--repeats", type=int, default=7, help="--overhead: calls per method")
    ap.add_argument("--tag", default=None, help="suffix of the CSV names (default: '_quick' with --quick)")
    a = ap.parse_args()
    instances = [x for x in a.instances.split(",") if x] or (QUICK if a.quick else FULL)
    tag = a.tag if a.tag is not None else ("_quick" if a.quick else "")
    if a.rules:
        run_rules(instances, tag)
        return
    if a.overhead:
        run_overhead([x for x in a.instances.split(",") if x] or ["ft06", "la01"], a.repeats)
        return
    limit = a.time_limit if a.time_limit is not None else (5.0 if a.quick else 30.0)
    run_models(instances, a.models.split(";") if ";" in a.models else a.models.split(","), limit, a.seed, tag)


if __name__ == "__main__":
    main()
