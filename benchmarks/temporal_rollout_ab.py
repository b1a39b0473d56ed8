"""The GNN rollout's speed, this tree against an earlier commit, in one run.

Why a second script beside ``temporal_rollout_speed.py``: the machine is shared and
noisy, so a speed-up is only worth reporting as a ratio measured in one run. This one
checks out ``--base`` into a temporary git worktree and, per preset and instance, times
the same rollouts in a worker process of each tree in turn (base, then this tree), one
torch thread, after a warm-up. It also compares the schedules: a faster rollout that
changed the policy's choices would show as a makespan difference.

    nice .venv/bin/python benchmarks/temporal_rollout_ab.py --base 0fbd8c5            # ~10 min
    .venv/bin/python benchmarks/temporal_rollout_ab.py --base HEAD~1 --presets medium-r5 --count 2

The presets are the generator's (``xxl-r10``: 500 tasks, 10 robots), plus ``t100-r5``
(``temporal_gnn.py``'s timing set: 100 tasks, 5 robots). Writes
``benchmarks/results/temporal_rollout_ab.csv``.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
PRESETS = "t100-r5,medium-r5,large-r5,large-r10,xl-r10,xxl-r10"
VARIANTS = {"greedy": 0, "default": 20}

#: runs in the worker: time each variant's rollout on the instances; one JSON row per line
WORKER = r"""
import json, os, sys, time
os.environ["OMP_NUM_THREADS"] = "1"
import torch
torch.set_num_threads(1)
from robosched.generators import generate, rng_for
from robosched.generators.temporal import sample
from robosched.learning.temporal.policy import load_model
from robosched.learning.temporal.rollout import rollout
preset, count, seed, variants = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), json.loads(sys.argv[4])
checkpoint = sys.argv[5]
models = {}
def model_for(p):
    if checkpoint == "auto":  # what the gnn method runs (in trees that have default_checkpoint)
        from robosched.learning.temporal.policy import default_checkpoint
        name = default_checkpoint(p)
    else:
        name = None if checkpoint == "default" else checkpoint
    if name not in models:  # loaded and warmed up once (and the kernels compiled)
        models[name] = load_model(name)[0]
        rollout(generate("temporal", "small-r2", 1, seed=1)[0], models[name])
    return models[name]
if preset == "t100-r5":  # temporal_gnn.py's rollout_timing set
    problems = [sample(rng_for(seed + 7, i), 100, 5, f"t100r5-{i}") for i in range(count)]
else:
    problems = generate("temporal", preset, count, seed=seed)
for p in problems:
    model = model_for(p)
    for name, budget in variants.items():
        t0 = time.perf_counter()
        out = rollout(p, model, threads=1, max_backtracks=budget, time_limit=300)
        wall = time.perf_counter() - t0
        print(json.dumps({"instance": p.name, "tasks": len(p.tasks), "robots": len(p.robots), "variant": name,
                          "seconds": wall, "makespan": out.makespan, "commits": out.commits}), flush=True)
"""


def run_worker(tree: Path, preset: str, count: int, seed: int, checkpoint: str) -> list[dict]:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, "-c", WORKER, preset, str(count), str(seed), json.dumps(VARIANTS), checkpoint],
        cwd=tree, env=env, capture_output=True, text=True, check=False,
    )
    if proc.returncode:
        raise SystemExit(f"worker in {tree} failed on {preset}:\n{proc.stderr[-2000:]}")
    return [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="the commit to compare against (e.g. 0fbd8c5)")
    ap.add_argument("--presets", default=PRESETS)
    ap.add_argument("--count", type=int, default=3)
    ap.add_argument("--seed", type=int, default=424242)
    ap.add_argument("--tag", default="")
    ap.add_argument("--checkpoint", default="default",
                    help="the network: default (the shipped one), auto (what gnn runs on each instance's size: "
                         "policy.default_checkpoint, in trees that have it), or a name or path")
    args = ap.parse_args()
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        subprocess.run(["git", "worktree", "add", "--detach", "-q", str(base), args.base], cwd=ROOT, check=True)
        try:
            for preset in args.presets.split(","):
                got = {}
                for label, tree in (("base", base), ("head", ROOT)):
                    got[label] = run_worker(tree, preset, args.count, args.seed, args.checkpoint)
                for b, h in zip(got["base"], got["head"], strict=True):
                    assert (b["instance"], b["variant"]) == (h["instance"], h["variant"])
                    rows.append({"preset": preset, **{k: h[k] for k in ("instance", "tasks", "robots", "variant")},
                                 "base_s": round(b["seconds"], 4), "head_s": round(h["seconds"], 4),
                                 "speedup": round(b["seconds"] / h["seconds"], 2),
                                 "base_makespan": b["makespan"], "head_makespan": h["makespan"],
                                 "head_ms_per_decision": round(1000 * h["seconds"] / max(1, h["commits"]), 3)})
                    print(rows[-1], flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT, check=False)
    RESULTS.mkdir(exist_ok=True)
    with open(RESULTS / f"temporal_rollout_ab{args.tag}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print("\npreset, variant: base mean s -> head mean s (max), mean speed-up, same makespan")
    for preset in args.presets.split(","):
        for variant in VARIANTS:
            rs = [r for r in rows if r["preset"] == preset and r["variant"] == variant]
            same = sum(r["base_makespan"] == r["head_makespan"] for r in rs)
            print(f"{preset}, {variant}: {statistics.mean(r['base_s'] for r in rs):.3f} -> "
                  f"{statistics.mean(r['head_s'] for r in rs):.3f} s ({max(r['head_s'] for r in rs):.3f}), "
                  f"{statistics.mean(r['speedup'] for r in rs):.2f}x, {same}/{len(rs)}")


if __name__ == "__main__":
    main()
