"""The shipped Taillard job shops: all 80 read, each has the size and bounds of its row in
``bounds.csv``, and no schedule robosched returns beats a best known lower bound."""

from __future__ import annotations

import csv

import pytest

from robosched.importers.jssp import read_jssp
from robosched.solve import solve
from robosched.validate import validate
from tests.helpers.paths import REPO

DATA = REPO / "instances" / "transport" / "taillard"


def _bounds() -> dict[str, dict[str, str]]:
    with (DATA / "bounds.csv").open() as f:
        return {r["instance"]: r for r in csv.DictReader(f)}


def test_every_instance_reads_with_the_size_and_bounds_of_its_row() -> None:
    bounds = _bounds()
    files = sorted(p.stem for p in DATA.glob("ta*.txt"))
    assert files == sorted(bounds) and len(files) == 80
    for name in files:
        p = read_jssp(DATA / f"{name}.txt")
        jobs, machines = (int(x) for x in bounds[name]["size"].split("x"))
        assert len(p.jobs) == jobs and all(len(j.operations) == machines for j in p.jobs), name
        lower, upper = int(bounds[name]["lower_bound"]), int(bounds[name]["upper_bound"])
        assert 0 < lower <= upper and (bounds[name]["status"] == "closed") == (lower == upper), name


@pytest.mark.parametrize("name", ["ta01", "ta41"])
def test_a_rule_schedule_is_valid_and_never_below_the_lower_bound(name: str) -> None:
    p = read_jssp(DATA / f"{name}.txt")
    r = solve(p, "priority", time_limit=30, threads=1)
    assert r.schedule is not None and validate(p, r.schedule) == []
    assert r.objective >= int(_bounds()[name]["lower_bound"])
