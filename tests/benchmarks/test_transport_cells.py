"""The large-cells study's script: its held-out set, the best-rule reference and the table
are read from the runs CSV, so they are checked here on a tiny run and hand-made rows."""

from __future__ import annotations

import importlib
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import pytest

from tests.helpers.paths import REPO


@pytest.fixture(scope="module")
def cells() -> Iterator[ModuleType]:
    """``benchmarks/transport_cells.py``, imported as its folder's scripts import each other."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        yield importlib.import_module("transport_cells")
    finally:
        sys.path.remove(str(REPO / "benchmarks"))


def test_presets_and_methods_parse(cells: ModuleType) -> None:
    assert cells.parse_presets("ifac-fixed,cell-20j:10") == [("ifac-fixed", 1), ("cell-20j", 10)]
    assert cells.parse_method("priority:rule=spt") == ("priority", {"rule": "spt"})
    assert all(cells.is_rule(m) for m in cells.RULES.split(",")) and not cells.is_rule("cpsat")


def test_held_out_set_is_drawn_from_its_seed(cells: ModuleType) -> None:
    from robosched.generators import generate

    ((preset, p),) = cells.instances([("tiny", 1)])
    assert preset == "tiny" and p == generate("transport", "tiny", 1, seed=cells.HELD_OUT_SEED)[0]


def test_run_resumes_and_tabulates(cells: ModuleType, tmp_path: Path) -> None:
    out = tmp_path / "runs.csv"
    cells.run(["fifo", "priority:rule=spt"], 5.0, [("tiny", 2)], out)
    cells.run(["fifo", "priority:rule=spt"], 5.0, [("tiny", 2)], out)  # already there: nothing added
    rows = cells.read_rows(out)
    assert len(rows) == 4 and all(r["makespan"] and r["seed"] == str(cells.HELD_OUT_SEED) for r in rows)
    text = cells.table(out, out)
    assert "(best rule) | 5 | 2/2 | " in text and "| 1.000 |" in text and text.count("| tiny |") == 2


def row(preset: str, instance: str, method: str, makespan: str) -> dict[str, str]:
    return {"preset": preset, "instance": instance, "method": method, "makespan": makespan}


def test_best_rule_is_the_lowest_mean_among_rules_that_solved_all(cells: ModuleType) -> None:
    rows = [
        row("p", "a", "fifo", "10"), row("p", "b", "fifo", "30"),  # mean 20
        row("p", "a", "priority:rule=spt", "12"), row("p", "b", "priority:rule=spt", "20"),  # mean 16
        row("p", "a", "priority:rule=mor", "5"), row("p", "b", "priority:rule=mor", ""),  # unsolved: out
        row("p", "a", "cpsat", "1"), row("p", "b", "cpsat", "1"),  # not a rule
    ]
    assert cells.best_rules(rows) == {"p": ("priority:rule=spt", {"a": 12.0, "b": 20.0})}
