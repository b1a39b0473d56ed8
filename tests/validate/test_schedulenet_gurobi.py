"""ScheduleNet instance 00374 against the Gurobi output shipped with it.

Gurobi (900 s, 14 threads) stopped at makespan 35 with bound 23. Rebuilding its schedule
from the robot sequences and global start order, with times from the STN, must pass our
validator at makespan 35 — evidence that robosched reads the instance with the paper's
semantics — and CP-SAT must prove an optimum no worse than that.
"""

from __future__ import annotations

from itertools import pairwise
from pathlib import Path

import pytest

from robosched.importers.schedulenet import read_schedulenet
from robosched.problems import Assignment, Schedule
from robosched.solve import solve
from robosched.stn import TemporalSTN
from robosched.validate import makespan, validate

BASE = Path(__file__).resolve().parents[3] / "shared" / "benchmarks" / "schedulenet-r5t17-00374"
pytestmark = pytest.mark.skipif(not BASE.is_dir(), reason=f"benchmark folder {BASE} is absent (it ships beside CI only)")


def gurobi_schedule() -> tuple[object, Schedule]:
    problem = read_schedulenet(str(BASE / "00374"))
    sequences = {str(r): (BASE / "gurobi" / f"00374_{r}.txt").read_text().split() for r in range(len(problem.robots))}
    order = (BASE / "gurobi" / "00374_w.txt").read_text().split()
    robot_of = {t: r for r, tasks in sequences.items() for t in tasks}
    stn = TemporalSTN.from_problem(problem, robot_of)
    for tasks in sequences.values():
        for a, b in pairwise(tasks):
            assert stn.add_constraint(f"{b}:start", f"{a}:finish", 0)
    position = {t: i for i, t in enumerate(order)}
    for a, b in problem.conflicting_pairs():
        first, second = sorted((a, b), key=position.__getitem__)
        assert stn.add_constraint(f"{second}:start", f"{first}:finish", 0)
    rows = tuple(
        Assignment(t.id, (robot_of[t.id],), round(stn.earliest(f"{t.id}:start")), round(stn.earliest(f"{t.id}:finish")))
        for t in problem.tasks
    )
    return problem, Schedule(rows)


def test_gurobi_schedule_is_feasible_at_35() -> None:
    problem, schedule = gurobi_schedule()
    assert validate(problem, schedule) == []
    assert makespan(problem, schedule) == 35


def test_cpsat_proves_an_optimum_at_most_gurobis_incumbent() -> None:
    problem, schedule = gurobi_schedule()
    cold = solve(problem, "cpsat", time_limit=30, threads=2)
    assert cold.status == "optimal"
    assert cold.bound == cold.objective <= 35
    warm = solve(problem, "cpsat", time_limit=30, threads=2, warm_start=schedule)
    assert warm.status == "optimal" and warm.objective == cold.objective
