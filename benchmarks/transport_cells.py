"""robosched's transport methods on held-out robot cells: the IFAC cell and the large presets.

Why: the IFAC cell (5 jobs) is where the transport methods were tuned; the large presets
(``cell-20j``, ``cell-50j``: the IFAC shape with 20 and 50 jobs; ``agv-30j``: the
Bilge-Ulusoy shape with 30 jobs) ask how the rules and the exact model carry over to
cells of a realistic size, and give a learned policy a fixed held-out set to be measured
on. One command gives the table: per preset, the share solved, the mean makespan, the
mean ratio to the best shipped rule and the mean runtime.

Held-out instances: every generated preset is drawn with seed ``HELD_OUT_SEED`` (900000),
instance ``i`` from its own stream (:func:`robosched.generators.rng_for`), so the set
depends only on the preset and the count, and shares no stream with training sets drawn
from small seeds (``robosched train transport`` uses ``--seed`` and ``--seed + 1000``, 0 and
1000 by default). ``ifac-fixed`` is the one fixed IFAC instance. The best shipped rule of
a preset is the one of fifo and the priority rules (mwkr, spt, lwkr, mor, fdd_mwkr) with the
lowest mean makespan there, read from the rules' runs CSV (``--rules-tag``); a run's ratio
is its makespan over that rule's on the same instance.

Each run solves one instance with one method (one thread, ``--limit`` seconds) in this
process; every schedule passes robosched's contract (validator included). Methods are names
or ``name:key=value,...`` (options passed to ``solve``, read as ``-O`` reads them).

    .venv/bin/python benchmarks/transport_cells.py --tag rules
    nice .venv/bin/python benchmarks/transport_cells.py --methods cpsat --limit 60 --presets cell-20j:2,cell-50j:2,agv-30j:2 --tag cpsat60
    .venv/bin/python benchmarks/transport_cells.py --table --tag cpsat60

Writes ``benchmarks/results/transport_cells_runs[_TAG].csv`` (one row per run, appended as it
ends; a run already in the file is skipped, so an interrupted run resumes).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from pathlib import Path
from typing import Any

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):  # before numpy is imported
    os.environ.setdefault(_var, "1")

# the Taillard study's run helpers: one parser of method specs, one resumable CSV writer
from transport_taillard import append_row, parse_method, read_rows, say  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
#: the seed of every held-out draw (far from the small seeds training uses)
HELD_OUT_SEED = 900_000
PRESETS = "ifac-fixed:1,ifac-random:50,cell-20j:10,cell-50j:5,agv-30j:10"
RULES = "fifo,priority:rule=mwkr,priority:rule=spt,priority:rule=lwkr,priority:rule=mor,priority:rule=fdd_mwkr"
FIELDS = ["preset", "instance", "seed", "jobs", "robots", "method", "limit_s", "status", "makespan", "bound",
          "first_s", "runtime_s", "source", "message"]


def parse_presets(text: str) -> list[tuple[str, int]]:
    """``name:count,...`` -> [(name, count)]; a name alone counts 1."""
    out = []
    for item in (x for x in text.split(",") if x):
        name, _, count = item.partition(":")
        out.append((name, int(count or 1)))
    return out


def is_rule(spec: str) -> bool:
    return spec.partition(":")[0] in ("fifo", "priority")


def instances(presets: list[tuple[str, int]]) -> list[tuple[str, Any]]:
    """(preset, problem) of the held-out set, in the order given."""
    from robosched.generators import generate

    return [(name, p) for name, count in presets for p in generate("transport", name, count, seed=HELD_OUT_SEED)]


def run(methods: list[str], limit: float, presets: list[tuple[str, int]], out: Path) -> None:
    """Every (instance, method) of the held-out set not yet in ``out``."""
    from robosched.errors import InputError
    from robosched.solve import solve

    done = {(r["instance"], r["method"], r["limit_s"]) for r in read_rows(out)}
    for preset, problem in instances(presets):
        for spec in methods:
            if (problem.name, spec, f"{limit:g}") in done:
                continue
            method, options = parse_method(spec)
            t0 = time.perf_counter()
            try:
                res = solve(problem, method, time_limit=limit, threads=1, **options)
                status, makespan, bound, message = res.status.value, res.objective, res.bound, res.message or ""
                firsts = [p.time for p in res.trace if p.objective is not None]
                first, source = (round(firsts[0], 3) if firsts else None), res.source
            except InputError as exc:  # a refusal (e.g. more jobs than the DQN holds) is a row
                status, makespan, bound, first, source = "refused", None, None, None, ""
                message = f"{type(exc).__name__}: {exc}"
            took = time.perf_counter() - t0
            row = {"preset": preset, "instance": problem.name, "seed": "" if preset == "ifac-fixed" else HELD_OUT_SEED,
                   "jobs": len(problem.jobs), "robots": len(problem.robots), "method": spec, "limit_s": f"{limit:g}",
                   "status": status, "makespan": makespan, "bound": bound, "first_s": first,
                   "runtime_s": round(took, 3), "source": source, "message": message[:200]}
            append_row(out, FIELDS, row)
            say(f"{problem.name} {spec}: {status} {makespan} (bound {bound}) in {took:.2f} s")


def best_rules(rows: list[dict[str, str]]) -> dict[str, tuple[str, dict[str, float]]]:
    """Per preset: the rule with the lowest mean makespan (among those that solved all its
    instances) and its makespan per instance."""
    best: dict[str, tuple[str, dict[str, float]]] = {}
    for preset in dict.fromkeys(r["preset"] for r in rows):
        scored = []
        for spec in dict.fromkeys(r["method"] for r in rows if r["preset"] == preset and is_rule(r["method"])):
            mine = [r for r in rows if r["preset"] == preset and r["method"] == spec]
            if all(r["makespan"] for r in mine):
                per = {r["instance"]: float(r["makespan"]) for r in mine}
                scored.append((statistics.mean(per.values()), spec, per))
        if scored:
            _, spec, per = min(scored, key=lambda s: s[0])
            best[preset] = (spec, per)
    return best


def table(out: Path, rules_out: Path) -> str:
    """Per preset and method: solved, mean makespan, mean ratio to the best rule, mean
    bound, mean first-schedule and run seconds."""
    rows = read_rows(out)
    best = best_rules(read_rows(rules_out))
    lines = ["| preset | method | limit (s) | solved | mean makespan | ratio to best rule | mean bound | first schedule (s) | runtime (s) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for preset in dict.fromkeys(r["preset"] for r in rows):
        for spec in dict.fromkeys(r["method"] for r in rows if r["preset"] == preset):
            mine = [r for r in rows if r["preset"] == preset and r["method"] == spec]
            solved = [r for r in mine if r["makespan"]]
            ref_spec, ref = best.get(preset, ("", {}))
            ratios = [float(r["makespan"]) / ref[r["instance"]] for r in solved if r["instance"] in ref]
            bounds = [float(r["bound"]) for r in mine if r["bound"]]
            firsts = [float(r["first_s"]) for r in mine if r["first_s"]]

            def mean(xs: list[float], fmt: str) -> str:
                return format(statistics.mean(xs), fmt) if xs else ""

            name = f"**`{spec}`** (best rule)" if spec == ref_spec else f"`{spec}`"
            lines.append(
                f"| {preset} | {name} | {mine[0]['limit_s']} | {len(solved)}/{len(mine)} "
                f"| {mean([float(r['makespan']) for r in solved], '.1f')} | {mean(ratios, '.3f')} "
                f"| {mean(bounds, '.1f') if len(bounds) == len(mine) else ''} | {mean(firsts, '.2f')} "
                f"| {mean([float(r['runtime_s']) for r in mine], '.2f')} |"
            )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default=RULES, help="method specs separated by commas (by semicolons when a spec has several options)")
    ap.add_argument("--limit", type=float, default=60.0, help="seconds per run")
    ap.add_argument("--presets", default=PRESETS, help=f"preset:count,... (held-out seed {HELD_OUT_SEED})")
    ap.add_argument("--tag", default="", help="suffix of the runs CSV")
    ap.add_argument("--rules-tag", default="rules", help="tag of the runs CSV holding the rules (the best rule's reference)")
    ap.add_argument("--table", action="store_true", help="print the Markdown table from the CSV")
    a = ap.parse_args()

    def path(tag: str) -> Path:
        return RESULTS / f"transport_cells_runs{'_' + tag if tag else ''}.csv"

    out = path(a.tag)
    if not a.table:
        methods = [m for m in (a.methods.split(";") if ";" in a.methods else a.methods.split(",")) if m]
        run(methods, a.limit, parse_presets(a.presets), out)
    print(table(out, path(a.rules_tag)))


if __name__ == "__main__":
    main()
