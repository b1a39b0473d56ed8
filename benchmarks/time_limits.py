"""Does every method return within its time limit, at every size?

Every registered method (``robosched.solve.METHODS``) on a ladder of instances per kind,
at limits of 0.1, 1 and 10 s. Each run is a fresh subprocess (so one method's memory or a
hang cannot touch the next): it loads the instance, imports the method's module, then
times ``solve()`` on the wall clock. The limit counts everything inside ``solve()``:
model building, the search, the contract's validation. The rule is the issue's:

    within = runtime <= limit + max(0.1 * limit, 1 s)

A child that runs past ``3 * (limit + max(0.1 * limit, 1 s)) + 60 s`` in all is killed
and reported as ``killed`` (its runtime is then at least that long); a crash or a kill is
never ``within``, a refusal (status ``error``, e.g. the DQN's job limit) is a result.

The ladder (seeded, so every run sees the same files):

* temporal: 100 x 10, 1000 x 50 and 5000 x 50 tasks x robots
  (``generators.temporal.sample(..., scale=True)``, as the scale presets draw them);
* coalition: 6r-18t (DBGM Table I), 200 and 1000 tasks with 10 and 20 robots
  (``generators.coalition.scaling_instance``, teams of up to 3, 20% needing a subteam);
* transport: ifac-random (5 jobs) and the same cell with 50 jobs (its job set ten times).

Writes ``benchmarks/results/time_limits.csv`` and prints a markdown table. Heavy: the
full ladder is ~200 runs (an hour on two cores); ``--quick`` runs the small rungs and
the 1000-task temporal rung at 1 s.

    nice .venv/bin/python benchmarks/time_limits.py --quick
    nice .venv/bin/python benchmarks/time_limits.py --kinds temporal --sizes 1000 --limits 1,10
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"
LIMITS = (0.1, 1.0, 10.0)
# kind -> size label -> how to draw it
LADDER: dict[str, tuple[str, ...]] = {
    "temporal": ("100", "1000", "5000"),
    "coalition": ("18", "200", "1000"),
    "transport": ("small", "large"),
}
QUICK_SIZES = {"temporal": ("100", "1000"), "coalition": ("18",), "transport": ("small",)}
FIELDS = ("kind", "size", "method", "limit_s", "runtime_s", "overrun_s", "within", "status", "reported_runtime_s",
          "message")

CHILD = r"""
import json, sys, time
from robosched.io import load_problem
from robosched.solve import resolve, solve
path, method, limit = sys.argv[1], sys.argv[2], float(sys.argv[3])
problem = load_problem(path)
resolve(problem.kind, method)  # import the method's module outside the timed call
t0 = time.perf_counter()
try:
    r = solve(problem, method, time_limit=limit)
    out = {"status": r.status.value, "reported": r.runtime_s, "message": r.message}
except Exception as e:  # an InputError refusal is a result here, one line
    out = {"status": "error", "reported": None, "message": f"{type(e).__name__}: {e}"}
out["runtime"] = time.perf_counter() - t0
print("RESULT " + json.dumps(out))
"""


def allowance(limit: float) -> float:
    """The issue's rule: the limit plus 10% or 1 s, whichever is larger."""
    return limit + max(0.1 * limit, 1.0)


def instance(kind: str, size: str, folder: Path) -> Path:
    """The ladder's instance ``(kind, size)``, written once under ``folder``."""
    import numpy as np

    from robosched.io import problem_from_dict, problem_to_dict, save_problem

    path = folder / f"{kind}-{size}.json"
    if path.exists():
        return path
    rng = np.random.default_rng(32)
    if kind == "temporal":
        from robosched.generators.temporal import sample

        n = int(size)
        problem = sample(rng, n, 10 if n <= 100 else 50, f"temporal-{size}", scale=True)
    elif kind == "coalition":
        from robosched.generators import generate
        from robosched.generators.coalition import scaling_instance

        if size == "18":
            problem = generate("coalition", "6r-18t", 1, seed=32)[0]
        else:
            n = int(size)
            problem = scaling_instance(rng, 10 if n <= 200 else 20, n, 3, f"coalition-{size}")
    else:
        from robosched.generators import generate

        problem = generate("transport", "ifac-random", 1, seed=32)[0]
        if size == "large":  # the same cell, its job set ten times over
            d = problem_to_dict(problem)
            d["jobs"] = [{**j, "id": f"{j['id']}-{k}"} for k in range(10) for j in d["jobs"]]
            d["name"] = "transport-large"
            problem = problem_from_dict(d)
    save_problem(problem, path)
    return path


def run_one(path: Path, method: str, limit: float) -> dict:
    """One child process; its wall-clock time around ``solve()`` and what it said."""
    hard = 3 * allowance(limit) + 60
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-c", CHILD, str(path), method, str(limit)], capture_output=True,
                              text=True, timeout=hard)
    except subprocess.TimeoutExpired:
        return {"status": "killed", "runtime": time.perf_counter() - t0, "reported": None,
                "message": f"killed after {hard:.0f} s"}
    line = next((x for x in proc.stdout.splitlines() if x.startswith("RESULT ")), None)
    if line is None:
        tail = (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return {"status": f"crash (exit {proc.returncode})", "runtime": time.perf_counter() - t0, "reported": None,
                "message": tail[:200]}
    return json.loads(line[len("RESULT "):])


def row(kind: str, size: str, method: str, limit: float, res: dict) -> dict:
    runtime = float(res["runtime"])
    return {
        "kind": kind, "size": size, "method": method, "limit_s": limit, "runtime_s": round(runtime, 2),
        "overrun_s": round(runtime - limit, 2),
        "within": runtime <= allowance(limit) and res["status"] != "killed" and not res["status"].startswith("crash"),
        "status": res["status"], "reported_runtime_s": None if res["reported"] is None else round(res["reported"], 2),
        "message": " ".join(str(res["message"]).split())[:100],
    }


def markdown(rows: list[dict]) -> str:
    cols = ("kind", "size", "method", "limit_s", "runtime_s", "overrun_s", "within", "status", "message")
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        lines.append("| " + " | ".join(str(r[c]).replace("|", "/") for c in cols) + " |")
    return "\n".join(lines)


def main() -> None:
    from robosched.solve import METHODS

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small rungs and temporal 1000, at 1 s only")
    ap.add_argument("--kinds", default="temporal,coalition,transport")
    ap.add_argument("--sizes", default="", help="comma-separated size labels, each kind runs those of its ladder")
    ap.add_argument("--limits", default="", help="comma-separated limits in seconds (default 0.1,1,10)")
    ap.add_argument("--methods", default="", help="comma-separated method names (default: every registered one)")
    ap.add_argument("--out", default=str(RESULTS / "time_limits.csv"))
    args = ap.parse_args()
    try:
        limits = tuple(float(x) for x in args.limits.split(",")) if args.limits else ((1.0,) if args.quick else LIMITS)
    except ValueError:
        sys.exit(f"time_limits.py: --limits: not a list of numbers: {args.limits!r}")
    kinds = [k for k in args.kinds.split(",") if k]
    unknown = [k for k in kinds if k not in LADDER]
    if unknown:
        sys.exit(f"time_limits.py: --kinds: unknown kind {unknown[0]!r} (one of {', '.join(LADDER)})")
    asked = [x for x in args.sizes.split(",") if x]
    stray = [x for x in asked if not any(x in LADDER[k] for k in kinds)]
    if stray:
        sys.exit(f"time_limits.py: --sizes: no selected kind has size {stray[0]!r}")
    wanted = set(args.methods.split(",")) - {""}
    rows: list[dict] = []
    with tempfile.TemporaryDirectory(prefix="time_limits_") as tmp:
        for kind in kinds:
            sizes = [x for x in asked if x in LADDER[kind]] if asked else (QUICK_SIZES if args.quick else LADDER)[kind]
            for size in sizes:
                path = instance(kind, size, Path(tmp))
                for (k, method) in METHODS:
                    if k != kind or (wanted and method not in wanted):
                        continue
                    for limit in limits:
                        r = row(kind, size, method, limit, run_one(path, method, limit))
                        rows.append(r)
                        print(f"{kind:9} {size:5} {method:11} {limit:5}s {r['runtime_s']:7.2f}s {r['status']:10} "
                              f"{'ok' if r['within'] else 'OVER'}", file=sys.stderr, flush=True)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=FIELDS)
        w.writeheader()
        w.writerows(rows)
    print(markdown(rows))
    over = [r for r in rows if not r["within"]]
    refused = sum(r["status"] == "error" for r in rows)
    print(f"\n{len(rows) - len(over)} of {len(rows)} runs within limit + max(10%, 1 s) (a crash or a kill is not; "
          f"{refused} refused their input with an error); wrote {out}")


if __name__ == "__main__":
    main()
