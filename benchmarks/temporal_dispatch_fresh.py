"""The dispatcher's first schedule in a fresh process: what a user's ``robosched solve`` pays.

Why: the greedy rollout in a warm process (``temporal_dispatch.py``) leaves out what a fresh
process pays before its first decision: the method module's import, reading the
checkpoint, and loading numba's compiled kernels. Each run here is its own process, the
variants of one instance one after the other, rotated, so that the machine's load falls
on all of them alike; what is reported is the time of the first schedule on the method's
clock (it starts inside ``solve`` before the method's import), and the process's CPU
seconds from the problem's load to the end of ``solve``:

* ``shipped``: the method as it is (the checkpoint's side file of weights, no torch;
  numba's kernels only from ``compiled_pays``' size);
* ``torch+kernels``: a copy of the checkpoint without its side file (read through torch)
  and the kernels at every size, as the rollout ran before both changes;
* ``numpy`` / ``kernels``: the shipped checkpoint with either path forced.

A forced variant imports ``dispatch_policy`` before ``solve`` to set the path; that
import's seconds are added to its first schedule, so every variant counts it.

    nice .venv/bin/python benchmarks/temporal_dispatch_fresh.py --presets t1k-r50:2,t2k-r100:2,t10k-r200:1

prints one row per run and a Markdown table of the medians per preset and variant, and
writes ``benchmarks/results/temporal_dispatch_fresh.csv``.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
VARIANTS = ("shipped", "torch+kernels", "numpy", "kernels")
CHILD = r"""
import json, sys, time
from robosched.io import load_problem
from robosched.solve import solve
path, variant, checkpoint = sys.argv[1:4]
p = load_problem(path)
c0 = time.process_time()
extra = 0.0
if variant != "shipped":
    t = time.perf_counter()
    from robosched.learning.temporal import dispatch_policy
    extra = time.perf_counter() - t
    dispatch_policy.COMPILED_FROM_PAIRS = 10 ** 12 if variant == "numpy" else 0
opts = {"checkpoint": checkpoint} if variant == "torch+kernels" else {}
r = solve(p, "dispatch", time_limit=300.0, threads=1, **opts)
print(json.dumps({"instance": p.name, "variant": variant, "first_s": extra + r.trace[0].time if r.trace else None,
                  "cpu_s": time.process_time() - c0, "rollout_s": r.metrics.get("rollout_s"),
                  "makespan": r.objective, "compiled": r.metrics.get("compiled"),
                  "torch": "torch" in sys.modules, "numba": "numba" in sys.modules}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--presets", default="t1k-r50:2,t2k-r100:2,t10k-r200:1")
    ap.add_argument("--seed", type=int, default=3400)
    ap.add_argument("--variants", default=",".join(VARIANTS))
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--out", default=str(RESULTS / "temporal_dispatch_fresh.csv"))
    args = ap.parse_args()
    from robosched.generators import rng_for
    from robosched.generators.temporal import generate_one
    from robosched.io import save_problem
    from robosched.learning.temporal.dispatch_policy import CHECKPOINT

    variants = [v for v in args.variants.split(",") if v]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        bare = Path(tmp) / "bare.pt"  # the checkpoint without its side file: read through torch
        shutil.copy(CHECKPOINT, bare)
        for spec in args.presets.split(","):
            preset, _, count = spec.partition(":")
            for k in range(int(count or 1)):
                name = f"{preset}-{k:04d}"
                path = Path(tmp) / f"{name}.json"
                save_problem(generate_one(preset, rng_for(args.seed, k), name), path)
                for rep in range(args.repeats):
                    turn = (k + rep) % len(variants)
                    for variant in variants[turn:] + variants[:turn]:
                        out = subprocess.run([sys.executable, "-c", CHILD, str(path), variant, str(bare)],
                                             capture_output=True, text=True, check=True)
                        row = {"preset": preset, **json.loads(out.stdout.strip().splitlines()[-1])}
                        rows.append(row)
                        print(row, flush=True)
    RESULTS.mkdir(exist_ok=True)
    with open(args.out, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print("\n| preset | variant | runs | first schedule, median (s) | CPU, median (s) | rollout, median (s) | "
          "makespan, mean | torch / numba imported |")
    print("|---|---|---|---|---|---|---|---|")
    for preset in dict.fromkeys(r["preset"] for r in rows):
        for variant in variants:
            mine = [r for r in rows if r["preset"] == preset and r["variant"] == variant]
            if not mine:
                continue
            med = {key: statistics.median(r[key] for r in mine) for key in ("first_s", "cpu_s", "rollout_s")}
            mk = statistics.mean(r["makespan"] for r in mine)
            print(f"| {preset} | {variant} | {len(mine)} | {med['first_s']:.2f} | {med['cpu_s']:.2f} | "
                  f"{med['rollout_s']:.2f} | {mk:.1f} | {mine[0]['torch']} / {mine[0]['numba']} |")


if __name__ == "__main__":
    main()
