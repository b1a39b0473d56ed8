"""Two relaxations screened for the bound the open Bilge-Ulusoy runs lack.

Why: the runs left open at 60 s (without the return trip EX71 and EX74; with it EX41,
EX44, EX71, EX74, EX104, sometimes EX64) end with CP-SAT's root bound. The question is
which part of the problem the bound misses: the vehicles, or the machines and vehicles
together. Two relaxations, each a valid lower bound:

* ``vehicles``: every operation gets a private copy of its machine (same place, same
  set-up), so machines never conflict; robots, empty drives, job chains and the return
  trip stay. Solved by robosched's own CP-SAT model (``--limit`` s, one thread): its best
  makespan says how much of the optimum the vehicles alone explain, and its bound whether
  CP-SAT can prove that part.
* ``time-indexed``: an exact time-indexed vehicle-flow model (robots as two units of flow
  over (station, time) nodes, each move an arc taken once, processing starts as cumulative
  "started by t" columns, machine capacity per time unit), over the horizon of the best
  known makespan (read from ``--horizons``). Its LP relaxation (HiGHS, through
  ``scipy.optimize.milp``) is a bound on every schedule within the horizon, hence on the
  optimum; ``--mip-limit S`` also runs the integer model for S seconds.

Non-blocking instances without zones, move conflicts, failures or breakdowns only (the
Bilge-Ulusoy conventions).

    nice .venv/bin/python benchmarks/transport_vehicle_bounds.py --variant no-return --instances EX71,EX74
    nice .venv/bin/python benchmarks/transport_vehicle_bounds.py --variant return \\
        --instances EX41,EX44,EX64,EX71,EX74,EX104
    nice .venv/bin/python benchmarks/transport_vehicle_bounds.py --variant no-return --instances EX12 \\
        --mip-limit 30 --tag check

Writes ``benchmarks/results/transport_vehicle_bounds_{variant}[_TAG].csv``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import itertools
import math
import time
from pathlib import Path

import numpy as np
import scipy.sparse as sp
from scipy.optimize import Bounds, LinearConstraint, milp

from robosched.importers.bilge_ulusoy import read_bilge_ulusoy
from robosched.problems.transport import Operation, TransportProblem
from robosched.solve import solve

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
BU = HERE.parent / ".." / "shared" / "benchmarks" / "bilge-ulusoy" / "jobsets_and_layouts.txt"
HORIZONS = {"return": RESULTS / "transport_exact_bilge_ulusoy_s17_return_2t_60s.csv",
            "no-return": RESULTS / "transport_exact_bilge_ulusoy_s17_noreturn_2t_60s.csv"}


def private_machines(problem: TransportProblem) -> TransportProblem:
    """``problem`` with one copy of its machine per operation: the machines' capacity
    relaxed away, everything else (places, travel, robots, return trip) kept."""
    position = {s.id: i for i, s in enumerate(problem.stations)}
    stations = [s for s in problem.stations if s.kind != "machine"]
    origin = [s.id for s in stations]
    jobs = []
    for j, job in enumerate(problem.jobs):
        ops = []
        for k, op in enumerate(job.operations):
            (machine,) = op.machines
            copy = f"{machine}#{j}.{k}"
            stations.append(dataclasses.replace(problem.station(machine), id=copy))
            origin.append(machine)
            ops.append(Operation((copy,), op.processing))
        jobs.append(dataclasses.replace(job, operations=tuple(ops)))

    def matrix(m: tuple[tuple[int, ...], ...]) -> tuple[tuple[int, ...], ...]:
        return tuple(tuple(m[position[a]][position[b]] for b in origin) for a in origin)

    return dataclasses.replace(problem, stations=tuple(stations), jobs=tuple(jobs), loaded=matrix(problem.loaded),
                               empty=matrix(problem.empty), name=problem.name + "-vehicles")


@dataclasses.dataclass
class _Lp:
    """A sparse model under construction: columns with bounds, rows as coefficient dicts."""

    lower: list[float] = dataclasses.field(default_factory=list)
    upper: list[float] = dataclasses.field(default_factory=list)
    integer: list[int] = dataclasses.field(default_factory=list)
    rows: list[dict[int, float]] = dataclasses.field(default_factory=list)
    row_lower: list[float] = dataclasses.field(default_factory=list)
    row_upper: list[float] = dataclasses.field(default_factory=list)

    def column(self, lo: float, hi: float) -> int:
        self.lower.append(lo)
        self.upper.append(hi)
        self.integer.append(1)
        return len(self.lower) - 1

    def row(self, coefs: dict[int, float], lo: float, hi: float) -> None:
        self.rows.append(coefs)
        self.row_lower.append(lo)
        self.row_upper.append(hi)

    def matrix(self) -> sp.csr_matrix:
        r, c, v = [], [], []
        for i, coefs in enumerate(self.rows):
            for k, x in coefs.items():
                if x:
                    r.append(i)
                    c.append(k)
                    v.append(x)
        return sp.csr_matrix((v, (r, c)), shape=(len(self.rows), len(self.lower)))


def time_indexed(problem: TransportProblem, horizon: int) -> tuple[_Lp, int]:
    """The time-indexed vehicle-flow model of ``problem`` over ``[0, horizon]`` (see the
    module doc); returns it and the makespan column."""
    ids = [s.id for s in problem.stations]
    at = {s: i for i, s in enumerate(ids)}
    T = horizon
    lp = _Lp()
    items: list[tuple[str, int, int, int]] = []  # (kind "move"/"op", from, to, duration); op: from = to = machine
    chains: list[list[int]] = []
    for job in problem.jobs:
        here, chain = job.start, []
        for op in job.operations:
            (machine,) = op.machines
            if here is not None and machine != here:
                chain.append(len(items))
                items.append(("move", at[here], at[machine], problem.loaded_time(here, machine)))
            chain.append(len(items))
            items.append(("op", at[machine], at[machine], op.processing + problem.station(machine).setup))
            here = machine
        if problem.return_to_end and job.end is not None and job.end != here:
            chain.append(len(items))
            items.append(("move", at[here], at[job.end], problem.loaded_time(here, job.end)))
        chains.append(chain)
    # started[i][t]: item i has started by t (monotone, 1 once it must have started)
    started = [[lp.column(1.0 if t >= T - d else 0.0, 1.0) for t in range(T + 1)] for (_, _, _, d) in items]
    for cols in started:
        for t in range(1, T + 1):
            lp.row({cols[t]: 1.0, cols[t - 1]: -1.0}, 0.0, np.inf)

    def starts_at(i: int, t: int) -> dict[int, float]:
        c = {started[i][t]: 1.0}
        if t > 0:
            c[started[i][t - 1]] = -1.0
        return c

    n = len(ids)
    drive = {(a, b, t): lp.column(0, len(problem.robots))
             for a in range(n) for b in range(n) if a != b for t in range(T - problem.empty[a][b] + 1)}
    wait = {(s, t): lp.column(0, len(problem.robots)) for s in range(n) for t in range(T)}
    supply = [0] * n
    for robot in problem.robots:
        supply[at[robot.start]] += 1
    moves = [i for i, it in enumerate(items) if it[0] == "move"]
    for s in range(n):
        for t in range(T):
            c: dict[int, float] = {}

            def add(col: int, x: float, c: dict[int, float] = c) -> None:
                c[col] = c.get(col, 0.0) + x

            add(wait[s, t], 1.0)
            if t > 0:
                add(wait[s, t - 1], -1.0)
            for b in range(n):
                if (s, b, t) in drive:
                    add(drive[s, b, t], 1.0)
            for a in range(n):
                if a != s and (a, s, t - problem.empty[a][s]) in drive:
                    add(drive[a, s, t - problem.empty[a][s]], -1.0)
            for i in moves:
                _, a, b, d = items[i]
                if a == s and t <= T - d:
                    for col, x in starts_at(i, t).items():
                        add(col, x)
                if b == s and t - d >= 0:
                    for col, x in starts_at(i, t - d).items():
                        add(col, -x)
            flow = supply[s] if t == 0 else 0
            lp.row(c, flow, flow)
    for chain in chains:  # the next item starts by t only if the previous one started by t - its duration
        for first, second in itertools.pairwise(chain):
            d = items[first][3]
            for t in range(T + 1):
                lp.row({started[second][t]: 1.0, **({started[first][t - d]: -1.0} if t >= d else {})}, -np.inf, 0.0)
    by_machine: dict[int, list[int]] = {}
    for i, (kind, machine, _, _) in enumerate(items):
        if kind == "op":
            by_machine.setdefault(machine, []).append(i)
    for ops in by_machine.values():
        if len(ops) > 1:
            for t in range(T):  # in process during [t, t + 1): started by t, not by t - duration
                c = {}
                for i in ops:
                    c[started[i][t]] = c.get(started[i][t], 0.0) + 1.0
                    if t >= items[i][3]:
                        c[started[i][t - items[i][3]]] = c.get(started[i][t - items[i][3]], 0.0) - 1.0
                lp.row(c, -np.inf, 1.0)
    makespan = lp.column(0.0, float(T))
    for chain in chains:  # start = T - sum_{t < T} started_t, so makespan >= that + duration
        last = chain[-1]
        lp.row({makespan: 1.0, **{started[last][t]: 1.0 for t in range(T)}}, float(T + items[last][3]), np.inf)
    return lp, makespan


def solve_time_indexed(problem: TransportProblem, horizon: int, mip_limit: float) -> dict[str, object]:
    """LP bound (rounded up) and, with ``mip_limit``, HiGHS's MIP result on the model."""
    t0 = time.perf_counter()
    lp, makespan = time_indexed(problem, horizon)
    A = lp.matrix()
    cost = np.zeros(A.shape[1])
    cost[makespan] = 1.0
    rows = LinearConstraint(A, np.array(lp.row_lower), np.array(lp.row_upper))
    bounds = Bounds(np.array(lp.lower), np.array(lp.upper))
    relaxed = milp(cost, constraints=rows, bounds=bounds, integrality=np.zeros(A.shape[1]))
    out: dict[str, object] = {"horizon": horizon, "columns": A.shape[1], "rows": A.shape[0],
                              "lp_bound": math.ceil(relaxed.fun - 1e-6) if relaxed.status == 0 else "",
                              "lp_s": round(time.perf_counter() - t0, 2)}
    if mip_limit > 0:
        t1 = time.perf_counter()
        res = milp(cost, constraints=rows, bounds=bounds, integrality=np.array(lp.integer),
                   options={"time_limit": mip_limit})
        dual = getattr(res, "mip_dual_bound", None)  # None when HiGHS stopped without one
        out.update(mip_status=res.message.split("(")[0].strip(), mip_objective=res.fun if res.fun is not None else "",
                   mip_bound=dual if dual is not None else "", mip_s=round(time.perf_counter() - t1, 2))
    return out


def horizons(path: Path) -> dict[str, int]:
    """Best makespan per instance from a ``transport_exact.py`` Bilge-Ulusoy CSV."""
    with open(path) as f:
        return {r["instance"].removesuffix("-return"): int(float(r["makespan"])) for r in csv.DictReader(f)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variant", choices=("return", "no-return"), default="return")
    ap.add_argument("--instances", default="EX41,EX44,EX64,EX71,EX74,EX104")
    ap.add_argument("--limit", type=float, default=20.0, help="CP-SAT seconds on the vehicles relaxation")
    ap.add_argument("--mip-limit", type=float, default=0.0, help="HiGHS seconds on the time-indexed MIP (0: LP only)")
    ap.add_argument("--horizons", type=Path, default=None, help="transport_exact.py CSV with the best makespans")
    ap.add_argument("--tag", default="", help="suffix of the result file")
    args = ap.parse_args()
    best = horizons(args.horizons or HORIZONS[args.variant])
    rows = []
    for name in [s for s in args.instances.split(",") if s]:
        problem = read_bilge_ulusoy(BU, name, return_to_end=args.variant == "return")
        relaxed = solve(private_machines(problem), "cpsat", time_limit=args.limit, threads=1)
        row = {"instance": name, "variant": args.variant, "best_known": best.get(name, ""),
               "vehicles_makespan": relaxed.objective, "vehicles_bound": relaxed.bound,
               "vehicles_status": relaxed.status.value, "vehicles_s": round(relaxed.runtime_s, 2)}
        if name in best:
            row.update(solve_time_indexed(problem, best[name], args.mip_limit))
        rows.append(row)
        print(row, flush=True)
    RESULTS.mkdir(exist_ok=True)
    out = RESULTS / f"transport_vehicle_bounds_{args.variant}{'_' + args.tag if args.tag else ''}.csv"
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with open(out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
