"""Counts for the input fuzzer: N seeded mutations per kind, outcome per mutation class.

Each case mutates a valid instance (``instances/`` files and small generated ones) once
(see ``tests/fuzz_mutations.py``: drop, rename, retype, duplicate, extreme) and runs the
CLI in-process: ``solve --method M --time-limit T --out OUT`` (M cycles through cpsat with
one thread and the kind's heuristics), ``info`` and ``validate`` (against a heuristic's
schedule of the unmutated instance). Each outcome is classified as ``exit2`` (one line,
nothing written), ``exit0:<status>``, ``exit1`` (validate: violations) or a contract
breach (``traceback:<Exception>``, a multi-line or unnamed error, a partial file, a
schedule the validator rejects), and breaches are listed with their mutation.

    .venv/bin/python benchmarks/fuzz_inputs.py --cases 200 --seed 0
    .venv/bin/python benchmarks/fuzz_inputs.py --kinds temporal --cases 50 --show-breaches 20

Exit status 1 when a case broke the contract.
"""

from __future__ import annotations

import argparse
import random
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from fuzz_mutations import (
    HEURISTICS,
    MUTATIONS,
    base_instances,
    check_info,
    check_solve,
    check_validate,
    known_bug,
    mutate,
    reference_schedule,
    write_json,
)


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
    with tempfile.TemporaryDirectory(prefix="robosched-fuzz-") as tmp:
        root = Path(tmp)
        for kind in args.kinds:
            rng = random.Random(f"{args.seed}-{kind}")
            bases = base_instances(kind)
            refs = [reference_schedule(kind, doc, root / f"ref-{kind}-{i}") for i, (_, doc) in enumerate(bases)]
            methods = args.methods or ["cpsat", *HEURISTICS[kind]]
            table: dict[str, Counter[str]] = defaultdict(Counter)
            breaches: list[str] = []
            t0 = time.perf_counter()
            for n in range(args.cases):
                cls = MUTATIONS[n % len(MUTATIONS)]
                index = rng.randrange(len(bases))
                doc, what = mutate(bases[index][1], cls, rng.randrange)
                folder = root / f"{kind}-{n}"
                inst = write_json(folder / "mutated.json", doc)
                method = methods[n % len(methods)]
                cases = [
                    check_solve(inst, method, folder, args.time_limit),
                    check_info(inst),
                    check_validate(inst, refs[index]),
                ]
                for c in cases:
                    label = c.command.split(" --method ")[0]
                    bug = known_bug(c)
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
            for cls in MUTATIONS:
                row = ", ".join(f"{k} {v}" for k, v in sorted(table[cls].items()))
                print(f"  {cls:10s} {row}")
            print(f"  known-bug cases: {known}; new contract breaches: {len(breaches)}")
            for b in breaches[: args.show_breaches]:
                print(f"    {b}")
    return 1 if broke else 0


if __name__ == "__main__":
    raise SystemExit(main())
