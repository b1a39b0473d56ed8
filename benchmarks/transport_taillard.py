"""robosched's transport methods on Taillard's 80 job shops, beside the learned-scheduling anchors.

Why: the learned-scheduling literature reports mean gaps to the best known upper bound per
Taillard size group (15x15 to 100x20): rules, L2D, the Self-Labeling pointer network
greedy and with sampling, CP-SAT. This script puts robosched's methods in the same table,
on the same instances (``instances/transport/taillard/``, with their bounds and the anchors'
numbers, sources in its README), so "where does a method stand against the field" is one
command.

Each run solves one instance with one method (one thread, ``--limit`` seconds) in this
process; every schedule passes robosched's contract (validator included). A method that
refuses an instance (the transport ``dqn`` holds at most 8 jobs) is a row with its message,
and counts as unsolved. The gap is (makespan - best known upper bound) / best known upper
bound. Methods are names or ``name:key=value,...`` (options passed to ``solve``).

    .venv/bin/python benchmarks/transport_taillard.py --methods priority,priority:rule=mor --limit 30
    nice .venv/bin/python benchmarks/transport_taillard.py --methods cpsat --limit 10 --per-group 2 --tag cpsat10
    .venv/bin/python benchmarks/transport_taillard.py --table --tag cpsat10

Writes ``benchmarks/results/transport_taillard_runs[_TAG].csv`` (one row per run, appended as
it ends; a run already in the file is skipped, so an interrupted run resumes).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import os
import statistics
import time
from pathlib import Path
from typing import Any

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):  # before numpy is imported
    os.environ.setdefault(_var, "1")

ROOT = Path(__file__).resolve().parent.parent
DATA = ROOT / "instances" / "transport" / "taillard"
RESULTS = Path(__file__).resolve().parent / "results"
GROUPS = ("15x15", "20x15", "20x20", "30x15", "30x20", "50x15", "50x20", "100x20")
#: the anchors' rows shown beside robosched's (the CSV's method column)
ANCHORS = (
    "GREEDY PDRs|MWR",
    "L2D",
    "Self-Labeling Pointer Network (trained with beta = 256)|Greedy",
    "Self-Labeling Pointer Network (trained with beta = 256)|beta = 128",
    "CP-Sat",
)
FIELDS = ["instance", "size", "method", "limit_s", "status", "makespan", "upper_bound", "gap_pct", "runtime_s",
          "message"]


def say(msg: str) -> None:
    print(msg, flush=True)


def bounds() -> dict[str, dict[str, str]]:
    """Per instance: its size group and best known bounds (``bounds.csv``)."""
    with (DATA / "bounds.csv").open() as f:
        return {r["instance"]: r for r in csv.DictReader(f)}


def parse_method(spec: str) -> tuple[str, dict[str, Any]]:
    """``name`` or ``name:key=value,...`` -> (name, options), the values read as the
    command line's ``-O key=value`` reads them (:func:`robosched.cli.solve.parse_options`)."""
    from robosched.cli.solve import parse_options

    name, _, rest = spec.partition(":")
    return name, dict(parse_options([item for item in rest.split(",") if item]))


def read_rows(path: Path) -> list[dict[str, str]]:
    """The rows of a runs CSV (none if it does not exist yet)."""
    if not path.exists():
        return []
    with path.open() as f:
        return list(csv.DictReader(f))


def append_row(out: Path, fields: list[str], row: dict[str, Any]) -> None:
    """Append one run's row to ``out`` (its header first when new), so an interrupted
    study keeps every run that ended and resumes after it."""
    new = not out.exists()
    with out.open("a", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        if new:
            w.writeheader()
        w.writerow(row)


def run(methods: list[str], limit: float, groups: list[str], per_group: int | None, out: Path) -> None:
    """Every (instance, method) of the chosen groups not yet in ``out``."""
    from robosched.errors import InputError
    from robosched.importers.jssp import read_jssp
    from robosched.solve import solve

    known = bounds()
    done = {(r["instance"], r["method"], r["limit_s"]) for r in read_rows(out)}
    warm_up = read_jssp(DATA / "ta01.txt")
    for spec in methods:  # imports and checkpoint loads before any clock starts (a refusal is fine here)
        method, options = parse_method(spec)
        with contextlib.suppress(InputError):
            solve(warm_up, method, time_limit=1, threads=1, **options)
    names = [n for n in sorted(known) if known[n]["size"] in groups]
    if per_group is not None:
        names = [n for g in groups for n in [m for m in names if known[m]["size"] == g][:per_group]]
    for name in names:
        problem = read_jssp(DATA / f"{name}.txt")
        ub = float(known[name]["upper_bound"])
        for spec in methods:
            if (name, spec, f"{limit:g}") in done:
                continue
            method, options = parse_method(spec)
            t0 = time.perf_counter()
            try:
                res = solve(problem, method, time_limit=limit, threads=1, **options)
                status, makespan, message = res.status.value, res.objective, res.message or ""
            except InputError as exc:  # a refusal (e.g. more jobs than the DQN holds) is a row
                status, makespan, message = "refused", None, f"{type(exc).__name__}: {exc}"
            took = time.perf_counter() - t0
            gap = None if makespan is None else 100 * (makespan - ub) / ub
            row = {"instance": name, "size": known[name]["size"], "method": spec, "limit_s": f"{limit:g}",
                   "status": status, "makespan": makespan, "upper_bound": ub,
                   "gap_pct": None if gap is None else round(gap, 3), "runtime_s": round(took, 3),
                   "message": message[:200]}
            append_row(out, FIELDS, row)
            say(f"{name} {spec}: {status} {makespan} ({'-' if gap is None else f'{gap:.2f}%'}) in {took:.2f} s")


def table(out: Path) -> str:
    """Per method, the mean gap (and mean seconds per instance) per size group, then the anchors."""
    rows = read_rows(out)
    lines = ["| method | " + " | ".join(GROUPS) + " |", "|---" * (len(GROUPS) + 1) + "|"]
    for spec in dict.fromkeys(r["method"] for r in rows):
        cells = []
        for g in GROUPS:
            mine = [r for r in rows if r["method"] == spec and r["size"] == g]
            gaps = [float(r["gap_pct"]) for r in mine if r["gap_pct"]]
            if not mine:
                cells.append("")
            elif len(gaps) < len(mine):
                cells.append(f"{len(gaps)}/{len(mine)} solved")
            else:
                secs = statistics.mean(float(r["runtime_s"]) for r in mine)
                cells.append(f"{statistics.mean(gaps):.2f}% ({secs:.2f} s, {len(mine)})")
        limit = rows[[r["method"] for r in rows].index(spec)]["limit_s"]
        lines.append(f"| robosched `{spec}` ({limit} s) | " + " | ".join(cells) + " |")
    with (DATA / "learned_anchors_selflabeling.csv").open() as f:
        anchors = {(r["method"], r["metric"]): r for r in csv.DictReader(f)}
    for name in ANCHORS:
        gap, secs = anchors.get((name, "gap_pct")), anchors.get((name, "time_s_per_instance"))
        if gap is None:
            continue
        cells = [f"{float(gap[g]):.2f}%" + (f" ({float(secs[g]):.2f} s)" if secs and secs.get(g) else "") for g in GROUPS]
        lines.append(f"| {name.replace('|', ' / ')} (reported) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--methods", default="priority", help="method specs separated by commas (by semicolons when a spec has several options)")
    ap.add_argument("--limit", type=float, default=30.0, help="seconds per run")
    ap.add_argument("--groups", default=",".join(GROUPS), help="size groups, e.g. 15x15,100x20")
    ap.add_argument("--per-group", type=int, default=None, help="the first N instances of each group only")
    ap.add_argument("--tag", default="", help="suffix of the runs CSV")
    ap.add_argument("--table", action="store_true", help="print the Markdown table from the CSV")
    a = ap.parse_args()
    out = RESULTS / f"transport_taillard_runs{'_' + a.tag if a.tag else ''}.csv"
    if a.table:
        print(table(out))
        return
    methods = [m for m in (a.methods.split(";") if ";" in a.methods else a.methods.split(",")) if m]
    run(methods, a.limit, [g for g in a.groups.split(",") if g], a.per_group, out)
    print(table(out))


if __name__ == "__main__":
    main()
