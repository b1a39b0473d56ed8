"""What a MILP solve established, and how a solver's word becomes a status.

Kept apart from both drivers (:mod:`.highs`, and the other Pyomo solvers in
:mod:`.common`) so that they report by the same rules: ``optimal`` only with a bound
within the declared gap, a caller's loosened gap named as the stop.
"""

from __future__ import annotations

import contextlib
import logging
from dataclasses import dataclass
from typing import Any

import pyomo.environ as pyo

from robosched.result import Status, TracePoint

# Without a declared absolute gap, "optimal" needs incumbent and bound this close.
_PROOF_TOL = 1e-6


# Relative and absolute MIP gap option names, where known.
_GAP_OPTIONS = {
    "cbc": ("ratioGap", "allowableGap"),
    "gurobi": ("MIPGap", "MIPGapAbs"),
    "gurobi_direct": ("MIPGap", "MIPGapAbs"),
    "gurobi_persistent": ("MIPGap", "MIPGapAbs"),
    "cplex": ("mip_tolerances_mipgap", "mip_tolerances_absmipgap"),
    "scip": ("limits/gap", "limits/absgap"),
}


@dataclass(frozen=True, slots=True)
class MilpOutcome:
    """What a MILP solve established. Variable values are loaded into the model when
    ``has_solution`` is true."""

    status: Status
    solver_status: str
    objective: float | None
    bound: float | None
    runtime_s: float
    has_solution: bool
    message: str = ""
    # (seconds, incumbent, bound) at each improving solution, where the solver reports them
    trace: tuple[tuple[float, float | None, float | None], ...] = ()
    # The whole anytime trace in time order: stage "solution" at each improving solution,
    # "bound" at each dual-bound improvement (with ``trace_bounds``); times since the
    # solver started, like ``trace``.
    points: tuple[TracePoint, ...] = ()
    # A stop request (Ctrl-C, :func:`robosched.progress.request_stop`) ended the solve.
    interrupted: bool = False


@dataclass(frozen=True, slots=True)
class _Request:
    """:func:`solve_pyomo`'s arguments, as both backends read them."""

    model: pyo.ConcreteModel
    solver: str
    time_limit: float
    threads: int | None
    seed: int
    warm_start: bool
    log: bool
    abs_gap: float | None
    rel_gap: float
    bounded: bool
    options: dict[str, Any]
    trace_bounds: bool
    divisor: int | None
    min_time: float


#: option names that set a MIP gap (HiGHS's, then the legacy solvers' of _GAP_OPTIONS)
_GAP_NAMES = frozenset({"mip_rel_gap", "mip_abs_gap"} | {n for pair in _GAP_OPTIONS.values() for n in pair})


def _gap_loosened(req: _Request) -> bool:
    """Whether the caller's options set a MIP gap (a stop short of the proof is then theirs)."""
    return bool(_GAP_NAMES & set(req.options))


def maximizing(model: pyo.ConcreteModel) -> bool:
    """Whether the model's one active objective is maximised (a user's custom objective)."""
    active = list(model.component_data_objects(pyo.Objective, active=True))
    return len(active) == 1 and active[0].sense == pyo.maximize


def _classify(
    *,
    optimal: bool,
    infeasible: bool,
    has: bool,
    incumbent: float | None,
    bound: float | None,
    abs_gap: float | None,
    maximize: bool = False,
    loosened: bool = False,
) -> tuple[Status, float | None, str]:
    """(status, bound, message) from the solver's word and what it returned.

    ``optimal`` must be a proof: the solver's own "optimal" also needs a bound within
    the declared absolute gap of the incumbent (a loosened gap option or a solver that
    reports no bound leaves ``feasible``); the bound is below the incumbent of a
    minimisation and above that of a maximisation. ``loosened``: the caller's options
    set a gap, so a solver "optimal" short of the proof is a gap-limit stop; otherwise
    it is the solver's own tolerance, and the message says so."""
    if infeasible:
        return Status.INFEASIBLE, None, ""
    if not has:
        return Status.UNKNOWN, bound, ""
    if optimal and incumbent is not None:
        tol = _PROOF_TOL if abs_gap is None else max(float(abs_gap), _PROOF_TOL)
        gap = None if bound is None else (bound - incumbent if maximize else incumbent - bound)
        if gap is not None and gap <= tol + 1e-9 * max(1.0, abs(incumbent)):
            return Status.OPTIMAL, bound, ""
        shown = "none" if bound is None else f"{bound:g}"
        if loosened:
            return Status.FEASIBLE, bound, f"stopped at a gap limit (objective {incumbent:g}, bound {shown})"
        return Status.FEASIBLE, bound, (
            f"the solver reported optimal, but its objective {incumbent:g} and bound {shown} differ by more than "
            "the gap that proves optimality (its numerical tolerances), so optimality is not claimed"
        )
    return Status.FEASIBLE, bound, ""


def _classify_request(
    req: _Request, *, optimal: bool, infeasible: bool, has: bool, incumbent: float | None, bound: float | None
) -> tuple[Status, float | None, str]:
    """:func:`_classify` for a solve of ``req``: the absolute gap it declared a proof, its
    model's sense and whether its options set a gap, read the same way by both drivers."""
    return _classify(
        optimal=optimal,
        infeasible=infeasible,
        has=has,
        incumbent=incumbent,
        bound=bound,
        abs_gap=req.abs_gap,
        maximize=maximizing(req.model),
        loosened=_gap_loosened(req),
    )


def _solution_tuples(points: list[TracePoint]) -> tuple[tuple[float, float | None, float | None], ...]:
    return tuple((p.time, p.objective, p.bound) for p in points if p.stage == "solution")


def _snap(x: Any, divisor: int | None) -> float | None:
    """``x`` as a finite float, onto the lattice of step ``1 / divisor`` when within noise."""
    v = _finite(x)
    if v is None or divisor is None:
        return v
    scaled = v * divisor
    r = round(scaled)
    return float(r) / divisor if abs(scaled - r) < 1e-5 else v


def _finite(x: Any) -> float | None:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if abs(v) != float("inf") and v == v else None


@contextlib.contextmanager
def _quiet(logger: str, level: int = logging.CRITICAL + 1) -> Any:
    """Log records of ``logger`` below ``level`` are dropped meanwhile."""
    log = logging.getLogger(logger)
    was = log.level
    log.setLevel(level)
    try:
        yield
    finally:
        log.setLevel(was)

