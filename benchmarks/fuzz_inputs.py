"""Counts for the input fuzzer: N seeded mutations per kind, outcome per mutation class.

Each case mutates a valid instance (``instances/`` files and small generated ones) once
(see ``tests/helpers/fuzz_mutations.py``: drop, rename, retype, duplicate, extreme) and runs the
CLI in-process: ``solve --method M --time-limit T --out OUT`` (M cycles through cpsat with
one thread and the kind's heuristics), ``info`` and ``validate`` (against a heuristic's
schedule of the unmutated instance). Each outcome is classified as ``exit2`` (one line,
nothing written), ``exit0:<status>``, ``exit1`` (validate: violations) or a contract
breach (``traceback:<Exception>``, a multi-line or unnamed error, a partial file, a
schedule the validator rejects), and breaches are listed with their mutation.

Beyond the contract of each file, the closing table counts four things that must all be 0:
tracebacks; solves that ran past their limit plus robosched's slack (10% or 1 s, and 1 s
for loading and writing, measured in-process); false claims (an ``infeasible`` or
``optimal`` answer that a heuristic's validated schedule disproves, or that ``validate``
rejects); and files written outside ``--out`` (``solve``, ``report`` and ``simulate``
into folders whose file names are symlinks to files elsewhere, a report into a folder
holding the user's own ``gantt_*.png``, and two reports started at once into one
folder). The ``magnitude`` class sets integer fields (times, capacities, counts, team
sizes) to 10**7 ... 10**30.

    .venv/bin/python benchmarks/fuzz_inputs.py --cases 200 --seed 0
    .venv/bin/python benchmarks/fuzz_inputs.py --kinds temporal --cases 50 --show-breaches 20

Exit status 1 when a case broke the contract.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the repository root, for tests.helpers

from tests.helpers import fuzz_mutations as fz  # the mutations and checks the tests use


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", type=int, default=100, help="mutated files per kind")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--kinds", nargs="+", default=["temporal", "coalition", "transport"])
    ap.add_argument("--time-limit", type=float, default=2.0)
    ap.add_argument("--methods", nargs="+", default=None, help="solve methods to cycle through (default: cpsat + heuristics)")
    ap.add_argument("--show-breaches", type=int, default=10, help="list this many contract breaches per kind")
    args = ap.parse_args(argv)

    broke = 0
    totals: Counter[str] = Counter()
    with tempfile.TemporaryDirectory(prefix="robosched-fuzz-") as tmp:
        root = Path(tmp)
        for kind in args.kinds:
            rng = random.Random(f"{args.seed}-{kind}")
            bases = fz.base_instances(kind)
            refs = [fz.reference_schedule(kind, doc, root / f"ref-{kind}-{i}") for i, (_, doc) in enumerate(bases)]
            methods = args.methods or ["cpsat", *fz.HEURISTICS[kind]]
            table: dict[str, Counter[str]] = defaultdict(Counter)
            breaches: list[str] = []
            t0 = time.perf_counter()
            for n in range(args.cases):
                cls = fz.MUTATIONS[n % len(fz.MUTATIONS)]
                index = rng.randrange(len(bases))
                doc, what = fz.mutate(bases[index][1], cls, rng.randrange)
                folder = root / f"{kind}-{n}"
                inst = fz.write_json(folder / "mutated.json", doc)
                method = methods[n % len(methods)]
                solved = fz.check_solve(inst, method, folder, args.time_limit)
                cases = [solved, fz.check_info(inst), fz.check_validate(inst, refs[index])]
                totals["solves"] += 1
                if fz.past_limit(solved, args.time_limit):
                    totals["past limit + slack"] += 1
                    solved.problems.append(f"ran {solved.wall_s:.1f} s at --time-limit {args.time_limit}")
                result_file = folder / "out" / "result.json"
                if solved.outcome.startswith("exit0") and result_file.exists():
                    claims = fz.false_claims(inst, result_file, folder)
                    totals["false claims"] += len(claims)
                    solved.problems += claims
                totals["tracebacks"] += sum(c.outcome.startswith("traceback") for c in cases)
                for c in cases:
                    label = c.command.split(" --method ")[0]
                    bug = fz.known_bug(c)
                    if bug:
                        outcome = f"KNOWN-BUG({bug})"
                    elif c.problems:
                        outcome = c.outcome if c.outcome.startswith("traceback") else f"BREACH({c.outcome})"
                    else:
                        outcome = c.outcome
                    table[cls][f"{label}:{outcome}"] += 1
                    if c.problems and not bug:
                        breaches.append(f"{bases[index][0]} | {what} | {c.command}: {'; '.join(c.problems)[:300]}")
            broke += len(breaches)
            known = sum(v for row in table.values() for k, v in row.items() if "KNOWN-BUG" in k)
            elapsed = time.perf_counter() - t0
            print(f"\n== {kind}: {args.cases} mutated files ({len(bases)} bases), {elapsed:.0f} s; solve methods {methods}")
            for cls in fz.MUTATIONS:
                row = ", ".join(f"{k} {v}" for k, v in sorted(table[cls].items()))
                print(f"  {cls:10s} {row}")
            print(f"  known-bug cases: {known}; new contract breaches: {len(breaches)}")
            for b in breaches[: args.show_breaches]:
                print(f"    {b}")
            linked = fz.check_linked_outputs(kind, Path(bases_file(root, kind, bases)), refs[0], root / f"links-{kind}")
            for c in linked:
                totals["output checks"] += 1
                totals["tracebacks"] += c.outcome.startswith("traceback")
                totals["files written outside --out"] += sum("symlink" in p or "deleted" in p for p in c.problems)
                if c.problems:
                    broke += 1
                    print(f"    {c.command}: {'; '.join(c.problems)[:300]}")
        shared = shared_folder(root / "shared")
        totals["output checks"] += 1
        if shared:
            totals["files written outside --out"] += 1
            broke += 1
            print(f"    two reports into one folder: {shared}")
    print("\n| count | value |\n|---|---|")
    for key in ("solves", "output checks", "tracebacks", "past limit + slack", "false claims",
                "files written outside --out"):
        print(f"| {key} | {totals[key]} |")
    return 1 if broke else 0


def bases_file(root: Path, kind: str, bases: list[tuple[str, dict]]) -> Path:
    """The first base instance of ``kind`` as a file (the output-folder checks' input)."""
    path = root / f"base-{kind}.json"
    path.write_text(json.dumps(bases[0][1]))
    return path


def shared_folder(root: Path) -> str:
    """Two ``report`` runs started at once into one folder, at different time limits: the
    second must be refused with one line (the folder is locked) or every row of the
    finished report must carry its own run's time limit. Returns what went wrong."""
    root.mkdir(parents=True, exist_ok=True)
    exe = Path(sys.executable).with_name("robosched")
    out = root / "out"
    def start(limit: str) -> subprocess.Popen[str]:
        return subprocess.Popen(
            [str(exe), "report", "-i", "temporal:small-r2:3", "-m", "edf,cpsat", "-t", limit, "-j", "0",
             "--no-progress", "-o", str(out)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "MPLBACKEND": "Agg"},
        )
    first = start("3")
    time.sleep(3)
    second = start("0.5")
    _, err2 = second.communicate(timeout=300)
    first.communicate(timeout=300)
    if second.returncode == 2 and len(err2.strip().splitlines()) == 1:
        return ""
    import csv

    rows = list(csv.DictReader((out / "runs.csv").open())) if (out / "runs.csv").exists() else []
    limits = {r.get("time_limit") for r in rows}
    if len(limits) > 1:
        return f"runs.csv mixes time limits {sorted(limits)} (second run exit {second.returncode}: {err2.strip()[:200]})"
    return ""


if __name__ == "__main__":
    raise SystemExit(main())
