"""Method options: a name a method does not take is bad input, not silently ignored."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from robosched.errors import InputError
from robosched.io import load_problem
from robosched.solve import solve

ROOT = Path(__file__).resolve().parents[1]
TINY = ROOT / "instances" / "transport" / "tiny-0000.json"


def test_unknown_option_is_refused_and_names_the_accepted_ones() -> None:
    problem = load_problem(TINY)
    with pytest.raises(InputError, match=r"no option colour \(its options: rule, scheme\)"):
        solve(problem, "priority", colour="red")
    assert solve(problem, "priority", rule="spt").status == "feasible"


def test_cli_reports_an_unknown_option_on_one_line() -> None:
    run = subprocess.run(
        [sys.executable, "-m", "robosched.cli", "solve", str(TINY), "-m", "fifo", "-O", "rule=spt"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2
    assert run.stderr.strip().splitlines() == ["robosched: error: option: method 'fifo' has no option rule (its options: scheme)"]
