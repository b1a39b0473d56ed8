"""Every method refuses an option it does not take, naming the closest one
: the MILPs used to pass any name to HiGHS, which ignored a misspelt one."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from robosched.errors import InputError
from robosched.formulations.milp.common import check_highs_options, highs_option_names
from robosched.io import load_problem
from robosched.solve import solve

ROOT = Path(__file__).resolve().parents[1]
TEMPORAL = ROOT / "instances/temporal/small-r5-0001.json"


@pytest.mark.parametrize(
    ("kind_file", "method", "option", "closest"),
    [
        ("temporal/small-r5-0001", "milp", "solvr", "solver"),
        ("temporal/small-r5-0001", "milp", "bogus", None),
        ("temporal/small-r5-0001", "milp", "time_limt", "time_limit"),
        ("temporal/small-r5-0001", "gnn+milp", "bound_shar", "bound_share"),
        ("coalition/tiny-0000", "milp", "bogus", None),
        ("transport/ft06", "milp", "bogus", None),
        ("temporal/small-r5-0001", "cpsat", "relative_gap_limt", "relative_gap_limit"),
        ("temporal/small-r5-0001", "edf", "kye", "key"),
    ],
)
def test_a_misspelt_option_is_refused_with_the_closest_name(kind_file, method, option, closest) -> None:
    p = load_problem(ROOT / f"instances/{kind_file}.json")
    with pytest.raises(InputError) as err:
        solve(p, method, time_limit=2, threads=1, **{option: 1})
    text = str(err.value)
    assert option in text
    if closest is not None:
        assert f"did you mean {closest!r}" in text, text


def test_highs_options_still_pass_through() -> None:
    assert {"mip_rel_gap", "time_limit", "threads", "presolve"} <= set(highs_option_names())
    check_highs_options({"mip_rel_gap": 0.5, "presolve": "off"})  # no error
    check_highs_options({"bogus": 1}, solver="cbc")  # another solver's names are its own
    r = solve(load_problem(TEMPORAL), "milp", time_limit=3, threads=1, mip_rel_gap=0.5)
    assert r.status.has_schedule


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "robosched", "solve", str(TEMPORAL), "-t", "2", *args],
        capture_output=True, text=True, timeout=120, cwd=ROOT,
    )


def test_an_unknown_milp_solver_is_one_line() -> None:
    out = _cli("--method", "milp", "-O", "solver=nosuchsolver")
    assert out.returncode == 2
    lines = (out.stdout + out.stderr).strip().splitlines()
    assert len(lines) == 1 and "nosuchsolver" in lines[0] and "Traceback" not in out.stderr, lines


def test_a_bad_cpsat_value_is_a_whole_sentence() -> None:
    out = _cli("-O", "num_workers=abc")
    assert out.returncode == 2
    line = out.stderr.strip()
    assert line.endswith("expected an integer") and "incompatible function arguments" not in line, line
