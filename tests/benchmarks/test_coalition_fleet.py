"""The coalition fleet study's tables: read from the runs CSV, never typed, so they are checked
here on hand-made rows (which run replaces which, the targets' verdicts, the page's markers),
and once end to end on a fleet preset (slow)."""

from __future__ import annotations

import importlib
import json
import sys
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from tests.helpers.paths import REPO


@pytest.fixture(scope="module")
def fleet() -> Iterator[ModuleType]:
    """``benchmarks/coalition_fleet.py``, imported as its folder's scripts import each other."""
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        yield importlib.import_module("coalition_fleet")
    finally:
        sys.path.remove(str(REPO / "benchmarks"))


def row(method: str, objective: float | None, *, instance: str = "50r-500t-0000", head: str = "a", first: float = 1.0,
        curve: list[tuple[float, float]] | None = None, bound: float | None = None, rss: int = 100,
        **extra: Any) -> dict[str, str]:
    """A runs-CSV row as ``csv.DictReader`` gives it back."""
    curve = curve if curve is not None else ([] if objective is None else [(first, objective)])
    base = {"head": head, "preset": instance.rsplit("-", 1)[0], "instance": instance, "k": "0", "gen_seed": "3503",
            "objective_kind": "makespan", "tasks": "500", "robots": "50", "max_team": "3", "method": method,
            "limit_s": "60.0", "status": "feasible" if objective is not None else "unknown",
            "objective": "" if objective is None else str(objective), "method_bound": "" if bound is None else str(bound),
            "valid": str(objective is not None), "first_s": "", "wall_s": "2.0", "within_limit": "True",
            "peak_rss_mib": str(rss), "cpu_s": "", "load_1min": "1.0", "decisions": "", "rollouts": "", "policy_s": "",
            "message": "", "curve": json.dumps(curve)}
    return {**base, **{k: str(v) for k, v in extra.items()}}


def test_a_rerun_replaces_the_earlier_row_but_the_best_known_keeps_every_run(fleet: ModuleType) -> None:
    rows = [row("grp", 100.0, head="a"), row("dbgm", 80.0, head="a"), row("dbgm", 90.0, head="b")]
    kept = fleet.latest(rows)
    assert [(r["method"], r["head"]) for r in kept] == [("grp", "a"), ("dbgm", "b")]
    assert fleet.best_known(rows) == {"50r-500t-0000": 80.0}
    summ = {r["method"]: r for r in fleet.summary(rows, {"50r-500t-0000": 50.0})}
    assert summ["dbgm"]["ratio_best"] == "1.125" and summ["dbgm"]["ratio_bound"] == "1.800"
    assert summ["grp"]["coverage"] == "1/1"


def test_targets_say_met_and_missed_from_the_rows(fleet: ModuleType) -> None:
    rows = [row("grp", 200.0, first=0.5),
            row("dbgm", 101.0, first=1.5, decisions=500, rollouts=1, policy_s=1.0, wall_s=1.5, cpu_s=2.5),
            row("cpsat-lns", 100.0, curve=[(1.0, 200.0), (50.0, 100.0)], bound=90.0, rss=5000),
            row("dbgm+lns", 100.0, curve=[(1.5, 101.0), (5.0, 100.0)], bound=90.0)]
    targets = {t["target"].split(" (")[0]: t for t in fleet.target_rows(rows, {})}
    assert targets["dbgm schedule in <= 2 s"]["verdict"] == "met"
    assert targets["dbgm schedule in <= 2 CPU s"]["verdict"] == "missed"
    assert targets["dbgm within 5% of the best known"]["verdict"] == "met"
    assert targets["dbgm >= 25% better than grp"]["measured"] == "0.505"
    assert targets["cpsat-lns: schedule and bound on 100%"]["verdict"] == "met"
    assert targets["dbgm+lns primal integral <= 0.5x cpsat-lns"]["verdict"] == "met"
    assert targets["dbgm+lns within 1% >= 3x sooner than cpsat-lns"]["measured"] == "33.3x"
    assert targets["peak memory <= 4096 MiB"]["verdict"] == "missed"
    speed = fleet.speed_rows(rows)
    assert speed[0]["decisions_per_s"] == "333" and speed[0]["policy_decisions_per_s"] == "500"


def test_a_method_without_a_schedule_misses_its_targets(fleet: ModuleType) -> None:
    rows = [row("grp", 200.0), row("dbgm", None), row("cpsat-lns", 150.0), row("dbgm+lns", None)]
    targets = {t["target"].split(" (")[0]: t for t in fleet.target_rows(rows, {})}
    assert targets["dbgm schedule in <= 2 s"]["measured"] == "no schedule on 1/1"
    assert targets["dbgm schedule in <= 2 s"]["verdict"] == "missed"
    assert targets["cpsat-lns: schedule and bound on 100%"]["verdict"] == "missed"  # no bound of its own
    assert targets["dbgm+lns within 1% >= 3x sooner than cpsat-lns"]["verdict"] == "missed"


def test_the_page_gets_the_tables_between_its_markers_only(fleet: ModuleType, tmp_path: Path) -> None:
    page = tmp_path / "page.md"
    page.write_text(f"intro\n{fleet.MARKERS[0]}\nold table\n{fleet.MARKERS[1]}\nafter\n")
    fleet.write_page("| new |", page)
    fleet.write_page("| newer |", page)
    text = page.read_text()
    assert text.startswith("intro\n") and text.endswith(f"{fleet.MARKERS[1]}\nafter\n")
    assert "| newer |" in text and "new |" not in text.replace("newer", "") and "old table" not in text


def test_the_study_page_has_its_markers(fleet: ModuleType) -> None:
    text = fleet.PAGE.read_text()
    assert text.index(fleet.MARKERS[0]) < text.index(fleet.MARKERS[1])


@pytest.mark.slow
def test_one_run_end_to_end(fleet: ModuleType, tmp_path: Path) -> None:
    """grp on the first 50r-500t instance in its own process: a validated row, a bound, tables."""
    fleet.drive(["50r-500t"], ["grp"], 1, fleet.SEED, 10.0, tmp_path, "test")
    runs = fleet._read(tmp_path / fleet.RUNS_CSV.name)
    assert [(r["method"], r["valid"], r["head"]) for r in runs] == [("grp", "True", "test")]
    assert float(runs[0]["peak_rss_mib"]) > 0 and fleet._read(tmp_path / fleet.BOUNDS_CSV.name)
    assert "#### targets" in fleet.tables(tmp_path)


def test_a_zero_best_known_is_met_only_at_zero(fleet: ModuleType) -> None:
    """A resource_cost optimum of 0 has no ratio: dbgm meets "within 5%" there only at 0 itself."""
    rows = [row("cpsat-lns", 0.0, bound=0.0), row("dbgm", 12.0)]
    targets = {t["target"].split(" (")[0]: t for t in fleet.target_rows(rows, {})}
    assert targets["dbgm within 5% of the best known"]["verdict"] == "missed"
    assert "best known 0 on 1, dbgm above it on 1" in targets["dbgm within 5% of the best known"]["measured"]
    rows = [row("cpsat-lns", 0.0, bound=0.0), row("dbgm", 0.0)]
    targets = {t["target"].split(" (")[0]: t for t in fleet.target_rows(rows, {})}
    assert targets["dbgm within 5% of the best known"]["verdict"] == "met"
