"""The transport DQN against FIFO, the priority rules and CP-SAT.

Two parts, every schedule through ``robosched.solve`` (so validator-clean or not counted):

* **fixed cell** (``instances/transport/ifac-fixed.json``): FIFO, each rule, ``dqn`` (the
  checkpoint for arbitrary cells), ``dqn:fixed`` (``-O checkpoint=fixed``, the paper's
  first regime: trained on this cell only), ``dqn+cpsat`` and ``cpsat`` (with its bound) at the CP-SAT time limit;
* **arbitrary cells**: ``--count`` unseen ``ifac-random`` instances (seed ``--seed``,
  never used in training: training used seeds 0 and 1000): share solved, mean makespan
  relative to CP-SAT's at the time limit (and to the best any method found), time per
  schedule, for FIFO, the rules, ``dqn`` and ``dqn+cpsat``;
* **transfer**: the 40 Bilge-Ulusoy instances (no return trip; the network trained on
  generated ``bilge-ulusoy-random`` cells, never on these): FIFO, the rules and ``dqn``
  against CP-SAT's best from ``transport_exact_bilge_ulusoy.csv`` and the re-run of the
  open ones (``transport_bilge_ulusoy_open_no-return.csv``, 60 s each; read, not re-solved).

``--parts fixed,random,transfer`` picks the parts (default all three). CP-SAT's runs are
cached in ``transport_dqn_cpsat_cache_nolp.csv`` (per instance and limit; they depend on the
model, not on the policy: see ``CPSAT_CACHE``), ``--cpsat-only`` fills that cache alone;
``--handoff`` adds ``dqn+cpsat`` at the same limit (``transport_handoff.py`` measures the
hand-off properly, over time).

    .venv/bin/python benchmarks/transport_dqn.py --quick     # CP-SAT 3 s per instance (~6 min)
    nice .venv/bin/python benchmarks/transport_dqn.py        # 30 s per instance (~55 min)

Writes ``benchmarks/results/transport_dqn[_quick]_{runs,summary}.csv`` and
``transport_dqn_transfer.csv`` (per Bilge-Ulusoy instance); one thread per solve.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import time
from pathlib import Path
from typing import Any

from robosched.generators import generate
from robosched.io import load_problem
from robosched.solve import solve

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
RULES = ("mwkr", "spt", "lwkr", "mor", "fdd_mwkr")
FAST = ["fifo", *(f"priority:{r}" for r in RULES), "dqn", "hopnet"]


def run(problem: Any, method: str, limit: float) -> dict[str, Any]:
    name, _, rule = method.partition(":")
    opts = ({"checkpoint": rule} if name.startswith("dqn") else {"rule": rule}) if rule else {}
    t0 = time.perf_counter()
    r = solve(problem, name, time_limit=limit, threads=1, **opts)
    wall = time.perf_counter() - t0
    return {
        "instance": problem.name, "method": method, "status": str(r.status), "objective": r.objective,
        "bound": r.bound, "runtime_s": round(r.runtime_s, 4), "wall_s": round(wall, 4),
        "solved": r.schedule is not None,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="CP-SAT 3 s instead of 30 s")
    ap.add_argument("--limit", type=float, default=None, help="CP-SAT time limit (s)")
    ap.add_argument("--count", type=int, default=50)
    ap.add_argument("--seed", type=int, default=777)
    ap.add_argument("--parts", default="fixed,random,transfer")
    ap.add_argument("--cpsat-only", action="store_true", help="only fill the CP-SAT cache (fixed and random parts)")
    ap.add_argument("--handoff", action="store_true", help="also run dqn+cpsat at the limit (see transport_handoff.py)")
    args = ap.parse_args()
    limit = args.limit or (3.0 if args.quick else 30.0)
    tag = "_quick" if args.quick else ""
    parts = set(args.parts.split(","))
    if "transfer" in parts:
        transfer()
    if parts & {"fixed", "random"}:
        fixed_and_random(args, limit, tag)


BU_FILE = ROOT / ".." / "shared" / "benchmarks" / "bilge-ulusoy" / "jobsets_and_layouts.txt"


def cpsat_best_bilge_ulusoy() -> dict[str, tuple[float, bool]]:
    """Instance -> (CP-SAT's best makespan, proven) over the 60 s runs on record."""
    best: dict[str, tuple[float, bool]] = {}
    for name, mk, proven in (("transport_exact_bilge_ulusoy.csv", "makespan", "status"),
                             ("transport_bilge_ulusoy_open_no-return.csv", "makespan", "status")):
        with open(RESULTS / name, newline="") as f:
            for r in csv.DictReader(f):
                if r["return_trip"] != "False" or not r[mk]:
                    continue
                ms, opt = float(r[mk]), r[proven] == "optimal"
                old = best.get(r["instance"])
                if old is None or ms < old[0] or (ms == old[0] and opt):
                    best[r["instance"]] = (ms, opt or (old is not None and old[1] and old[0] == ms))
    return best


def transfer() -> None:
    from robosched.importers.bilge_ulusoy import instance_names, read_bilge_ulusoy

    ref = cpsat_best_bilge_ulusoy()
    rows: list[dict[str, Any]] = []
    for name in instance_names(BU_FILE):
        p = read_bilge_ulusoy(BU_FILE, name)
        row: dict[str, Any] = {"instance": name, "cpsat_best": ref[name][0], "cpsat_proven": ref[name][1]}
        for m in FAST:
            r = run(p, m, 10.0)
            row[m] = r["objective"]
            row[f"{m}_s"] = r["runtime_s"]
        rows.append(row)
    with open(RESULTS / "transport_dqn_transfer.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"transfer: {len(rows)} Bilge-Ulusoy instances (no return trip), CP-SAT best on record "
          f"({sum(r['cpsat_proven'] for r in rows)} proven)")
    for m in FAST:
        ok = [r for r in rows if r[m] is not None]
        ratio = statistics.mean(r[m] / r["cpsat_best"] for r in ok) if ok else float("nan")
        print(f"  {m:18s} solved {len(ok)}/{len(rows)}  mean {statistics.mean(r[m] for r in ok):.2f}  "
              f"vs CP-SAT best {ratio:.4f}  median {statistics.median(r[m + '_s'] for r in rows) * 1000:.1f} ms")


# CP-SAT's runs depend on the model and its defaults, not on the policy: a new file when
# those change. ``transport_dqn_cpsat_cache.csv`` holds the runs of the model that searched
# with its LP (the tables that cite "CP-SAT 651"); this one, after.
CPSAT_CACHE = "transport_dqn_cpsat_cache_nolp.csv"


def cached_cpsat(problem: Any, limit: float) -> dict[str, Any]:
    """CP-SAT's run on ``problem`` at ``limit``, from :data:`CPSAT_CACHE` when one is on
    record (CP-SAT does not depend on the DQN checkpoint: a retrained policy
    re-runs in minutes, not the 25 minutes of 50 CP-SAT runs), else solved and recorded."""
    path = RESULTS / CPSAT_CACHE
    rows: list[dict[str, str]] = []
    if path.exists():
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    for r in rows:
        if r["instance"] == problem.name and float(r["limit"]) == limit:
            out: dict[str, Any] = {k: r[k] for k in r if k != "limit"}
            for k in ("objective", "bound", "runtime_s", "wall_s"):
                out[k] = float(out[k]) if out[k] not in ("", "None") else None
            out["solved"] = out["solved"] == "True"
            return out
    out = run(problem, "cpsat", limit)
    RESULTS.mkdir(parents=True, exist_ok=True)
    new = not path.exists()
    with open(path, "a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=[*out, "limit"])
        if new:
            w.writeheader()
        w.writerow({**out, "limit": limit})
    return out


def fixed_and_random(args: argparse.Namespace, limit: float, tag: str) -> None:
    rows: list[dict[str, Any]] = []
    fixed = load_problem(ROOT / "instances" / "transport" / "ifac-fixed.json")
    cells = generate("transport", "ifac-random", args.count, seed=args.seed)
    if args.cpsat_only:  # fill the CP-SAT cache only (independent of the DQN checkpoint)
        for i, p in enumerate([fixed, *cells]):
            r = cached_cpsat(p, limit)
            print(f"cpsat {i}/{len(cells)} {p.name}: {r['objective']} (bound {r['bound']})", flush=True)
        return
    methods = [*FAST, *(["dqn+cpsat"] if args.handoff else [])]
    for m in [*methods, "dqn:fixed", "cpsat"]:
        rows.append({"part": "fixed", **(cached_cpsat(fixed, limit) if m == "cpsat" else run(fixed, m, limit))})
        print(f"fixed {m:18s} {rows[-1]['objective']} (bound {rows[-1]['bound']}, {rows[-1]['runtime_s']:.3f} s)")
    for i, p in enumerate(cells):
        for m in methods:
            rows.append({"part": "random", **run(p, m, limit)})
        rows.append({"part": "random", **cached_cpsat(p, limit)})
        if (i + 1) % 10 == 0:
            print(f"random: {i + 1}/{len(cells)}", flush=True)
    RESULTS.mkdir(parents=True, exist_ok=True)
    with open(RESULTS / f"transport_dqn{tag}_runs.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    rnd = [r for r in rows if r["part"] == "random"]
    ref = {r["instance"]: r["objective"] for r in rnd if r["method"] == "cpsat"}
    best = {}
    for r in rnd:
        if r["objective"] is not None:
            best[r["instance"]] = min(best.get(r["instance"], r["objective"]), r["objective"])
    summary = []
    for m in [*methods, "cpsat"]:
        mine = [r for r in rnd if r["method"] == m]
        ok = [r for r in mine if r["solved"]]
        fx = next(r for r in rows if r["part"] == "fixed" and r["method"] == m)
        summary.append({
            "method": m, "fixed_makespan": fx["objective"], "fixed_bound": fx["bound"],
            "fixed_time_s": fx["runtime_s"], "random_solved": len(ok) / len(mine),
            "random_mean_makespan": round(statistics.mean(r["objective"] for r in ok), 2) if ok else None,
            "random_vs_cpsat": round(statistics.mean(r["objective"] / ref[r["instance"]] for r in ok), 4) if ok else None,
            "random_vs_best": round(statistics.mean(r["objective"] / best[r["instance"]] for r in ok), 4) if ok else None,
            "median_time_s": round(statistics.median(r["runtime_s"] for r in mine), 4),
        })
    with open(RESULTS / f"transport_dqn{tag}_summary.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(summary[0]))
        w.writeheader()
        w.writerows(summary)
    print(f"CP-SAT limit {limit} s, {len(cells)} ifac-random instances (seed {args.seed})")
    for s in summary:
        print("  ".join(f"{k}={v}" for k, v in s.items()))


if __name__ == "__main__":
    main()
