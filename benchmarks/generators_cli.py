"""Generators and CLI: how fast instances are drawn, what a CLI call costs, and (optional)
how many ScheduleNet-style temporal instances are feasible once robots and proximity count.

* generation: ms per instance for every preset (mean over ``--count`` instances);
* CLI start-up: wall time of ``python -m robosched.cli info ft06.json`` with the
  ``report``/``train`` extension commands loaded, against the same call with them blocked
  (ratio in one run, same machine);
* ``--feasibility``: CP-SAT (threads=1, ``--time-limit`` s) on ``--feasibility-count``
  instances of ``small-r2``, ``small-r5``, ``small-r10``: share feasible / proven infeasible
  / undecided (ScheduleNet notes some of its instances are infeasible).

    .venv/bin/python benchmarks/generators_cli.py                      # ~10 s
    .venv/bin/python benchmarks/generators_cli.py --feasibility         # + ~1-3 min of CP-SAT

Writes ``benchmarks/results/generators_cli.csv``; prints the tables.
"""

from __future__ import annotations

import argparse
import csv
import statistics
import subprocess
import sys
import time
from pathlib import Path

from robosched.generators import PRESETS, generate

ROOT = Path(__file__).resolve().parents[1]
RESULTS = Path(__file__).resolve().parent / "results"
BLOCK = (
    "import sys; sys.modules['robosched.cli.report'] = None; sys.modules['robosched.cli.train'] = None; "
    "from robosched.cli import main; main(sys.argv[1:])"
)


def generation(count: int) -> list[dict[str, object]]:
    rows = []
    for kind, presets in PRESETS.items():
        for preset in presets:
            n = 1 if preset == "ifac-fixed" else count
            t0 = time.perf_counter()
            generate(kind, preset, n, seed=0)
            rows.append({"what": "generate", "case": f"{kind}/{preset}", "value": 1000 * (time.perf_counter() - t0) / n, "unit": "ms/instance"})
    return rows


def cli_startup(repeats: int) -> list[dict[str, object]]:
    inst = str(ROOT / "instances" / "transport" / "ft06.json")
    variants = {"with extensions": [sys.executable, "-m", "robosched.cli"], "extensions blocked": [sys.executable, "-c", BLOCK]}
    times: dict[str, list[float]] = {k: [] for k in variants}
    for _ in range(repeats):  # interleaved, so load changes hit both alike
        for name, cmd in variants.items():
            t0 = time.perf_counter()
            subprocess.run([*cmd, "info", inst], check=True, capture_output=True, cwd=ROOT)
            times[name].append(time.perf_counter() - t0)
    rows: list[dict[str, object]] = [
        {"what": "cli info", "case": name, "value": statistics.median(ts), "unit": "s (median)"} for name, ts in times.items()
    ]
    ratio = statistics.median(times["with extensions"]) / statistics.median(times["extensions blocked"])
    rows.append({"what": "cli info", "case": "ratio with/blocked", "value": ratio, "unit": "x"})
    return rows


def feasibility(count: int, time_limit: float) -> list[dict[str, object]]:
    from robosched.solve import solve

    rows = []
    for preset in ("small-r2", "small-r5", "small-r10"):
        outcome = {"feasible": 0, "infeasible": 0, "undecided": 0}
        for p in generate("temporal", preset, count, seed=0):
            r = solve(p, "cpsat", time_limit=time_limit, threads=1)
            key = "feasible" if r.status.has_schedule else "infeasible" if r.status.value == "infeasible" else "undecided"
            outcome[key] += 1
        for key, n in outcome.items():
            rows.append({"what": f"cpsat {time_limit:g}s", "case": f"{preset} {key}", "value": n / count, "unit": "share"})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--count", type=int, default=20, help="instances per preset for the generation timing")
    ap.add_argument("--repeats", type=int, default=5, help="CLI calls per variant")
    ap.add_argument("--feasibility", action="store_true", help="also solve small temporal instances with CP-SAT")
    ap.add_argument("--feasibility-count", type=int, default=20)
    ap.add_argument("--time-limit", type=float, default=2.0)
    args = ap.parse_args()
    rows = generation(args.count) + cli_startup(args.repeats)
    if args.feasibility:
        rows += feasibility(args.feasibility_count, args.time_limit)
    RESULTS.mkdir(exist_ok=True)
    with open(RESULTS / "generators_cli.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["what", "case", "value", "unit"])
        w.writeheader()
        w.writerows(rows)
    for r in rows:
        print(f"{r['what']:<12} {r['case']:<32} {r['value']:>10.3f} {r['unit']}")


if __name__ == "__main__":
    main()
