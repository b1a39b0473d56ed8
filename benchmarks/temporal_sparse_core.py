"""The list core's STN at warehouse scale: dense all-pairs against sparse incremental, with and without the window.

Why: EDF and the priority rules kept the STN's all-pairs distance matrix (``O(n^2)`` memory,
``O(n^2)`` per append) and a table over every (ready task, robot) pair, so at 1,000 tasks x 50
robots a run took seconds and at 10,000 x 200 it could not finish. This script runs each
method on one instance per preset in three configurations of
:class:`~robosched.heuristics.temporal_list.TemporalListScheduler`:

* ``dense-full``: the dense core and every ready task in the table (the list core before the
  sparse one existed); only up to 2,000 tasks (the matrix alone is 3.2 GB at 10,000);
* ``sparse-full``: the sparse core, every ready task;
* ``sparse-window``: the sparse core and the window of the most urgent ready tasks (the
  default above 500 tasks, see :mod:`robosched.heuristics.temporal_window`).

Each run is its own process, so ``peak_rss_mib`` (the process's high-water resident memory)
is that run's: the interpreter, the instance and the method; ``instance_rss_mib`` is the
resident memory once the instance is drawn, before the method starts.

    nice .venv/bin/python benchmarks/temporal_sparse_core.py --presets t1k-r50,t2k-r100,t10k-r200
    nice .venv/bin/python benchmarks/temporal_sparse_core.py --small 5

writes ``benchmarks/results/temporal_sparse_core.csv`` and prints it as a markdown table;
``--small COUNT`` instead times both cores (every ready task in the table) on ``COUNT``
instances of each ScheduleNet size, xl and xxl, checks that their schedules are identical,
and writes ``temporal_sparse_core_small.csv`` (the measurement behind ``core="auto"``).
"""

from __future__ import annotations

import argparse
import csv
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
FIELDS = ["preset", "tasks", "robots", "method", "config", "status", "makespan", "runtime_s", "speedup",
          "instance_rss_mib", "peak_rss_mib", "message"]
CONFIGS = {"dense-full": ("dense", None), "sparse-full": ("sparse", None), "sparse-window": ("sparse", "auto")}
METHODS = {"edf": {}, "priority": {"rule": "edd"}}
DENSE_UP_TO = 2000  # tasks: beyond, the all-pairs matrix alone is gigabytes


def _rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024  # Linux: kilobytes


def one(preset: str, method: str, config: str, seed: int, time_limit: float) -> dict[str, object]:
    """One run in this process: the instance, then ``method`` with ``config``'s core and window."""
    import robosched.heuristics.temporal_list as temporal_list
    from robosched.generators import rng_for
    from robosched.generators.temporal_scale import SCALE_PRESETS, generate_one
    from robosched.solve import solve

    problem = generate_one(preset, rng_for(seed, 0), f"{preset}-0000")
    instance_rss = _rss_mib()
    core, window = CONFIGS[config]
    # the methods take the list core's defaults; the benchmark pins them (as the tests do)
    temporal_list.pick_core = lambda n, asked: core  # type: ignore[assignment]
    if window is None:
        temporal_list.pick_window = lambda n, asked: None  # type: ignore[assignment]
    t0 = time.perf_counter()
    res = solve(problem, method, time_limit=time_limit, **METHODS[method])
    wall = time.perf_counter() - t0
    n, r = SCALE_PRESETS[preset]
    return {"preset": preset, "tasks": n, "robots": r, "method": method, "config": config,
            "status": str(res.status), "makespan": res.objective, "runtime_s": f"{wall:.2f}",
            "instance_rss_mib": f"{instance_rss:.0f}", "peak_rss_mib": f"{_rss_mib():.0f}",
            "message": res.message[:80]}


def run_all(presets: list[str], seed: int, time_limit: float) -> list[dict[str, object]]:
    """Every (preset, method, config) in a child process of its own; speed-ups against
    ``dense-full`` where it ran, else against ``sparse-full``."""
    from robosched.generators.temporal_scale import SCALE_PRESETS

    rows: list[dict[str, object]] = []
    for preset in presets:
        for method in METHODS:
            group = []
            for config in CONFIGS:
                if config == "dense-full" and SCALE_PRESETS[preset][0] > DENSE_UP_TO:
                    continue
                cmd = [sys.executable, __file__, "--one", preset, method, config, "--seed", str(seed),
                       "--time-limit", str(time_limit)]
                out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
                group.append(json.loads(out.strip().splitlines()[-1]))
                print(group[-1], file=sys.stderr, flush=True)
            ref = next((g for g in group if g["config"] == "dense-full"), group[0])
            for g in group:
                g["speedup"] = f"{float(ref['runtime_s']) / float(g['runtime_s']):.1f}"
            rows += group
    return rows


SMALL = ("small-r2", "medium-r5", "large-r5", "xl-r10", "xxl-r20")
SMALL_FIELDS = ["preset", "instances", "method", "dense_s", "sparse_s", "ratio", "identical"]


def small_rows(count: int, seed: int) -> list[dict[str, object]]:
    """Median seconds of each method with each core (no window) per preset, in this process."""
    import numpy as np

    import robosched.heuristics.temporal_list as temporal_list
    from robosched.generators import generate
    from robosched.solve import solve

    rows: list[dict[str, object]] = []
    for preset in SMALL:
        problems = generate("temporal", preset, count, seed)
        for method, options in METHODS.items():
            times: dict[str, list[float]] = {"dense": [], "sparse": []}
            same = True
            for problem in problems:
                got = {}
                for core in times:
                    temporal_list.pick_core = lambda n, asked, core=core: core  # type: ignore[assignment]
                    t0 = time.perf_counter()
                    got[core] = solve(problem, method, time_limit=60, **options).schedule
                    times[core].append(time.perf_counter() - t0)
                same = same and got["dense"] == got["sparse"]
            dense, sparse = float(np.median(times["dense"])), float(np.median(times["sparse"]))
            rows.append({"preset": preset, "instances": count, "method": method, "dense_s": f"{dense:.4f}",
                         "sparse_s": f"{sparse:.4f}", "ratio": f"{dense / sparse:.1f}", "identical": same})
    return rows


def markdown(rows: list[dict[str, object]], cols: list[str] | None = None) -> str:
    cols = cols or ["preset", "method", "config", "status", "makespan", "runtime_s", "speedup", "peak_rss_mib"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(str(r.get(c, "")) for c in cols) + " |" for r in rows]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default="t1k-r50,t2k-r100,t10k-r200")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--time-limit", type=float, default=120.0)
    ap.add_argument("--small", type=int, default=0, metavar="COUNT", help="time both cores on the small presets")
    ap.add_argument("--one", nargs=3, metavar=("PRESET", "METHOD", "CONFIG"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(one(*args.one, seed=args.seed, time_limit=args.time_limit)))
        return
    RESULTS.mkdir(exist_ok=True)
    if args.small:
        small = small_rows(args.small, args.seed)
        with open(RESULTS / "temporal_sparse_core_small.csv", "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=SMALL_FIELDS)
            writer.writeheader()
            writer.writerows(small)
        print(markdown(small, SMALL_FIELDS))
        return
    rows = run_all(args.presets.split(","), args.seed, args.time_limit)
    with open(RESULTS / "temporal_sparse_core.csv", "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    print(markdown(rows))


if __name__ == "__main__":
    main()
