"""Long checks (``pytest -m slow``): benchmark-size solves that the default run skips.

They repeat, as assertions, what ``benchmarks/temporal_exact.py`` and
``benchmarks/transport_exact.py`` measured: CP-SAT decides every generated ScheduleNet
instance of the medium presets, and proves the Bilge-Ulusoy instances its benchmark
proved; the MILP agrees with CP-SAT wherever both prove an optimum.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from robosched.generators import generate
from robosched.solve import solve

pytestmark = pytest.mark.slow
BENCH = Path(__file__).resolve().parents[3] / "shared" / "benchmarks"


@pytest.mark.parametrize("preset", ["medium-r2", "medium-r5"])
def test_cpsat_decides_every_medium_instance(preset: str) -> None:
    for problem in generate("temporal", preset, 10, seed=2024):
        result = solve(problem, "cpsat", time_limit=60, threads=2)
        assert result.status in ("optimal", "infeasible"), (problem.name, result.status, result.gap)


def test_milp_agrees_with_cpsat_on_small_instances() -> None:
    for problem in generate("temporal", "small-r5", 10, seed=2024):
        exact = solve(problem, "cpsat", time_limit=30, threads=2)
        milp = solve(problem, "milp", time_limit=60, threads=2)
        if exact.status == "infeasible":
            assert milp.status in ("infeasible", "unknown")
        elif milp.status == "optimal":
            assert milp.objective == exact.objective
        else:
            assert milp.objective is None or milp.objective >= exact.objective


@pytest.mark.skipif(not BENCH.is_dir(), reason=f"{BENCH} is absent (it ships beside CI only)")
@pytest.mark.parametrize(("name", "optimum"), [("EX11", 96), ("EX12", 82), ("EX13", 84), ("EX14", 103), ("EX22", 76)])
def test_bilge_ulusoy_optima_are_proven(name: str, optimum: int) -> None:
    from robosched.importers.bilge_ulusoy import read_bilge_ulusoy

    problem = read_bilge_ulusoy(str(BENCH / "bilge-ulusoy" / "jobsets_and_layouts.txt"), name)
    result = solve(problem, "cpsat", time_limit=60, threads=2)
    assert result.status == "optimal" and result.objective == optimum
