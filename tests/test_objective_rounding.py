"""Objectives come back on their lattice, without float noise, for every method:
the contract rounds them once, centrally."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pyomo.environ as pyo

from robosched.contract import enforce, on_lattice
from robosched.formulations.milp import temporal as milp_temporal
from robosched.io import load_problem
from robosched.solve import solve

ROOT = Path(__file__).resolve().parents[1]


def test_on_lattice() -> None:
    assert repr(on_lattice(40 + 0.1 * 398, 10)) == "79.8"  # 79.80000000000001
    assert on_lattice(1922.9999999999989, None) == 1923.0
    assert on_lattice(26.299999999999997, 10) == 26.3
    assert on_lattice(2.5, 1) == 2.5  # off the lattice by more than noise: kept for the checks
    assert on_lattice(None, 1) is None


def test_a_noisy_coalition_objective_is_rounded_on_its_lattice() -> None:
    p = load_problem(ROOT / "instances/coalition/tiny-0000.json")
    r = solve(p, "grp", time_limit=2, threads=1)
    noisy = replace(r, objective=r.objective + 1e-13, metrics={**r.metrics, "weighted": r.objective + 1e-13})
    out = enforce(p, noisy)
    assert out.status == r.status and out.objective == round(r.objective * 10) / 10
    assert repr(out.objective) == repr(round(r.objective, 1)) and repr(out.metrics["weighted"]) == repr(out.objective)


def test_milp_custom_maximisation_objective_is_rounded() -> None:
    p = load_problem(ROOT / "instances/temporal/small-r2-0000.json")
    mm = milp_temporal.build(p)
    mm.makespan_obj.deactivate()
    mm.mine = pyo.Objective(expr=sum(mm.s[t] for t in mm.TASKS), sense=pyo.maximize)
    r = milp_temporal.solve_model(mm, p, time_limit=2, threads=1)
    assert r.objective is not None and r.objective == round(r.objective), r.objective  # integral starts
    assert r.metrics["custom_objective_on_schedule"] == r.objective
