"""Schedules of the coalition list heuristics on small instances, as a table to compare with.

The table (``tests/data/coalition_core_reference.json``) was written by this module's
``main`` with the event core that listed every minimal team of a task; the core that is
offered teams by :func:`robosched.problems.coalition_offers.offer_teams` must give the
same schedules wherever that list was complete (every instance here: at most 10 robots).
Re-run ``.venv/bin/python -m tests.helpers.coalition_reference`` only to record a
deliberate change of the heuristics' choices.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from robosched.problems.coalition import CoalitionProblem

TABLE = Path(__file__).resolve().parents[1] / "data" / "coalition_core_reference.json"
ROOT = Path(__file__).resolve().parents[2]
# (preset, count, seed): the bundled presets, DBGM Table I and Table II
PRESETS = (
    ("tiny", 4, 0), ("6r-18t", 4, 0), ("6r-100t", 2, 0), ("10r-100t", 2, 0), ("failure", 3, 0),
    ("dbgm-table1-6r-18t", 2, 0), ("dbgm-table1-6r-100t", 1, 0), ("dbgm-table1-10r-100t", 1, 0),
)
# (robots, tasks, max_team_size, seed): subteams of 3 and 4 among few robots
SCALING = ((8, 40, 3, 1), (10, 40, 4, 2), (7, 30, 3, 3))
# (method, options, seed)
RUNS = (
    ("grp", {}, 0), ("priority", {"rule": "cp"}, 0), ("priority", {"rule": "spt"}, 0),
    ("priority", {"rule": "lpt"}, 0), ("rand", {}, 0), ("rand", {}, 7),
)


def instances() -> Iterator[tuple[str, CoalitionProblem]]:
    """(label, problem) for every instance of the table, drawn the same way each time."""
    from robosched.generators import generate
    from robosched.generators.coalition import scaling_instance
    from robosched.io import load_problem

    for path in sorted((ROOT / "instances" / "coalition").glob("*.json")):
        yield f"file:{path.name}", load_problem(path)
    for preset, count, seed in PRESETS:
        for i, p in enumerate(generate("coalition", preset, count, seed=seed)):
            yield f"{preset}#{i}", p
    for n, m, k, seed in SCALING:
        yield f"scaling-{n}r-{m}t-k{k}", scaling_instance(np.random.default_rng(seed), n, m, k, "ref")


def fingerprint(problem: CoalitionProblem, method: str, options: dict, seed: int) -> dict:
    """Status, objective and a digest of the schedule rows (task, robots, start, end)."""
    from robosched.solve import solve

    r = solve(problem, method, time_limit=30, seed=seed, **options)
    rows = [] if r.schedule is None else sorted(
        (a.task, list(a.robots), a.start, a.end) for a in r.schedule.assignments
    )
    digest = hashlib.sha256(json.dumps(rows).encode()).hexdigest()[:16]
    return {"status": r.status.value, "objective": r.objective, "schedule": digest}


def key(label: str, method: str, options: dict, seed: int) -> str:
    return f"{label}|{method}|{json.dumps(options, sort_keys=True)}|{seed}"


def main() -> None:
    table = {}
    for label, p in instances():
        for method, options, seed in RUNS:
            table[key(label, method, options, seed)] = fingerprint(p, method, options, seed)
    TABLE.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
    print(f"wrote {len(table)} rows to {TABLE}")


if __name__ == "__main__":
    main()
