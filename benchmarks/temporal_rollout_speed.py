"""How long the GNN rollout takes, per decision, against the instance size.

Per preset, ``--count`` held-out instances (seed 424242), one torch thread: the greedy
rollout (``max_backtracks=0``) and the default one (backtracking), each with
``refresh=1`` (the policy scores every decision) and ``refresh=2`` (the scores of a
decision are reused for the next one: half the forward passes), or the ``--refresh``
values given (``--refresh 1,16,64``: how much of a rollout is not the network). Recorded: wall time,
decisions made (commits, re-done ones included), seconds per decision, makespan, and
the time split of one default rollout per preset (scoring: graph and forward pass;
the STN mask and its lookahead; commits), from a profile.

    nice .venv/bin/python benchmarks/temporal_rollout_speed.py                  # ~6 min
    nice .venv/bin/python benchmarks/temporal_rollout_speed.py --checkpoint auto --tag auto
    .venv/bin/python benchmarks/temporal_rollout_speed.py --presets small-r2,medium-r5 --count 1
    nice .venv/bin/python benchmarks/temporal_rollout_speed.py --checkpoint auto --presets xl-r10,xxl-r10 \\
        --count 3 --seed 777 --refresh 1,4,16,64 --tag floor

``--checkpoint auto`` times the network ``gnn`` runs on each size (the distilled ``fast``
one from 60 tasks on); the default is the shipped network, as the earlier tables.
Writes ``benchmarks/results/temporal_rollout_speed[_TAG].csv`` and ``.png`` (seconds per
decision against tasks, per variant).
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import cProfile
import csv
import pstats
import time
from pathlib import Path

import numpy as np
import torch

from robosched.generators import generate
from robosched.learning.temporal.policy import default_checkpoint, load_model
from robosched.learning.temporal.rollout import rollout

RESULTS = Path(__file__).resolve().parent / "results"
PRESETS = "small-r2,medium-r5,large-r5,large-r10,xl-r10,xl-r20,xxl-r10"
#: the rollouts timed, by their backtracking budget; each at every ``--refresh`` value
BACKTRACKS = {"greedy": 0, "default": 20}
# profile buckets: where a rollout's time goes (function name -> bucket)
BUCKETS = {"__call__": "forward pass", "graph": "graph features", "valid_mask": "STN mask + lookahead",
           "commit": "commit (STN update)"}


def split(problem, model) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Seconds of one default rollout per bucket (cumulative times of the named functions)."""
    prof = cProfile.Profile()
    prof.enable()
    rollout(problem, model, threads=1, time_limit=300)
    prof.disable()
    stats = pstats.Stats(prof).stats  # type: ignore[attr-defined]
    out = dict.fromkeys(BUCKETS.values(), 0.0)
    total = 0.0
    for (file, _line, name), (_cc, _nc, _tt, ct, _callers) in stats.items():
        if name in BUCKETS and "robosched/learning" in file:
            out[BUCKETS[name]] += ct
        if name == "rollout" and file.endswith("rollout.py"):
            total = ct
    out["total"] = total
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--presets", default=PRESETS)
    ap.add_argument("--count", type=int, default=2)
    ap.add_argument("--seed", type=int, default=424242)
    ap.add_argument("--checkpoint", default="default",
                    help="the network: default (the shipped one), auto (what gnn runs on each instance's size: "
                         "policy.default_checkpoint), or a name or path")
    ap.add_argument("--tag", default="", help="suffix of the result files")
    ap.add_argument("--refresh", default="1,2", help="refresh values to time, each greedy and default")
    ap.add_argument("--replot", action="store_true", help="redraw the plot from the CSV")
    args = ap.parse_args()
    variants = variant_table(args.refresh)
    suffix = f"_{args.tag}" if args.tag else ""
    if args.replot:
        with open(RESULTS / f"temporal_rollout_speed{suffix}.csv") as f:
            saved = [{**r, "tasks": int(r["tasks"]), "s_per_decision": float(r["s_per_decision"] or 0)}
                     for r in csv.DictReader(f)]
        plot(saved, RESULTS / f"temporal_rollout_speed{suffix}.png", args.checkpoint)
        return
    torch.set_num_threads(1)
    models: dict[str | None, object] = {}

    def model_for(problem):  # type: ignore[no-untyped-def]
        name = default_checkpoint(problem) if args.checkpoint == "auto" else (
            None if args.checkpoint == "default" else args.checkpoint)
        if name not in models:
            models[name] = load_model(name)[0]
            rollout(generate("temporal", "small-r2", 1, seed=1)[0], models[name])  # warm-up
        return models[name]
    rows = []
    for preset in args.presets.split(","):
        problems = generate("temporal", preset, args.count, seed=args.seed)
        for p in problems:
            model = model_for(p)
            for name, (backtracks, refresh) in variants.items():
                t0 = time.perf_counter()
                out = rollout(p, model, threads=1, max_backtracks=backtracks, time_limit=300, refresh=refresh)
                wall = time.perf_counter() - t0
                rows.append({
                    "preset": preset, "instance": p.name, "tasks": len(p.tasks), "robots": len(p.robots),
                    "variant": name, "solved": out.schedule is not None, "makespan": out.makespan,
                    "seconds": round(wall, 4), "commits": out.commits, "backtracks": out.backtracks,
                    "s_per_decision": round(wall / max(1, out.commits), 6),
                })
                print(rows[-1], flush=True)
        parts = split(problems[0], model_for(problems[0]))
        rows.append({"preset": preset, "instance": problems[0].name, "tasks": len(problems[0].tasks),
                     "robots": len(problems[0].robots), "variant": "profile",
                     **{k: round(v, 4) for k, v in parts.items()}})
        print(rows[-1], flush=True)
    RESULTS.mkdir(exist_ok=True)
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with open(RESULTS / f"temporal_rollout_speed{suffix}.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        w.writerows(rows)
    plot(rows, RESULTS / f"temporal_rollout_speed{suffix}.png", args.checkpoint)


def variant_table(refresh: str) -> dict[str, tuple[int, int]]:
    """The variants to time, name -> (backtracks, refresh): greedy and default at each
    ``refresh`` value ("1,2", the default, gives the earlier tables' four)."""
    try:
        values = [int(v) for v in refresh.split(",") if v.strip()]
    except ValueError:
        values = []
    if not values or min(values) < 1:
        raise SystemExit(f"--refresh: positive integers, got {refresh!r}")
    return {name + ("" if r == 1 else f" refresh={r}"): (b, r) for name, b in BACKTRACKS.items() for r in values}


def plot(rows: list[dict], path: Path, checkpoint: str = "default") -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.2, 3.8))
    names = list(dict.fromkeys(r["variant"] for r in rows if r["variant"] != "profile"))
    presets = list(dict.fromkeys(r["preset"] for r in rows if r["variant"] in names))
    for name in names:
        points = []  # per preset: median tasks, median ms per decision (a preset's sizes vary)
        for preset in presets:
            rs = [r for r in rows if r["variant"] == name and r["preset"] == preset]
            if rs:
                points.append((float(np.median([r["tasks"] for r in rs])),
                               1000 * float(np.median([r["s_per_decision"] for r in rs])), preset))
        points.sort()
        ax.plot([x for x, _, _ in points], [y for _, y, _ in points], marker="o", label=name)
        if name == "default":
            for x, y, preset in points:
                ax.annotate(preset, (x, y), fontsize=6, xytext=(2, 2), textcoords="offset points")
    ax.set_xscale("log")
    ax.set_yscale("log")
    from matplotlib.ticker import NullFormatter, ScalarFormatter

    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(ScalarFormatter())
        axis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("tasks (median of the preset; presets annotated)")
    ax.set_ylabel("ms per decision (median)")
    ax.set_title(f"GNN rollout: time per decision, one thread (network: {checkpoint})", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
