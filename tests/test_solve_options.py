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
SMALL_TEMPORAL = ROOT / "instances" / "temporal" / "small-r2-0000.json"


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


@pytest.mark.parametrize(("option", "method"), [("gnn_share", "gnn+cpsat"), ("polish_share", "gnn+cpsat"),
                                                ("bound_share", "gnn+milp"), ("lns_share", "cpsat")])
def test_share_options_take_a_number_up_to_one_and_refuse_the_rest(option: str, method: str) -> None:
    """Every ``*_share`` option goes through ``errors.share``: a boolean, a string, a
    number above 1 or below the range is refused, naming the option (``lns_share`` may
    be 0: no LNS-alone stage)."""
    if method.startswith("gnn"):
        pytest.importorskip("torch")
    from robosched import errors

    problem = load_problem(SMALL_TEMPORAL)
    for bad in (True, "0.5", 1.5, -0.1, *(() if option == "lns_share" else (0,))):
        with pytest.raises(InputError, match=option):
            solve(problem, method, time_limit=1, threads=1, **{option: bad})
    assert errors.share(1, option) == 1.0 and errors.share(0, option, zero_ok=True) == 0.0
