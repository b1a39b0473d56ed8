"""Solve a Pyomo model with a named solver and report honestly (every robosched MILP).

HiGHS (through highspy) is the default and goes through Pyomo's ``appsi_highs``
interface: it is the one in Pyomo 6.10 that takes a MIP start (``warmstart``), reports
the MIP dual bound even without an incumbent and exposes highspy's callbacks (improving
solutions, and the MIP interrupt poll for bound improvements) for the anytime trace
(``pyomo.contrib.solver``'s ``highs`` has no warm start). Any other Pyomo solver is
reached by name through ``SolverFactory`` (``cbc``, ``gurobi``, ``cplex``, ``glpk``,
``scip``...); its time, thread and gap limits are passed under the solver's own option
names where we know them. A solver Pyomo cannot run raises ``InputError("solver", ...)``.

Termination and solution are kept apart: a time limit with an incumbent is ``feasible``,
without one ``unknown`` (the best bound is kept either way); ``optimal`` only when the
solver says so *and* its incumbent and bound are within the absolute gap the caller
declared a proof (robosched asks for a zero relative gap and an absolute gap below the
objective's lattice step, so ``optimal`` is a proof, not HiGHS's default 0.01 %; a user
option that loosens the gap then gives ``feasible`` with "stopped at a gap limit").

The HiGHS driver is :mod:`.highs`; what a solve established and how a solver's word becomes a
status, :mod:`.outcome`.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import pyomo.environ as pyo

from robosched.errors import InputError
from robosched.formulations.deadline import Deadline
from robosched.formulations.milp.highs import (
    HAND_OFF_CHUNK,
    HIGHS_NAMES,
    _hand_off,
    _solve_highs,
    check_highs_options,
    highs_option_names,
)
from robosched.formulations.milp.outcome import (
    _GAP_OPTIONS,
    MilpOutcome,
    _classify,
    _classify_request,
    _finite,
    _quiet,
    _Request,
    _snap,
    maximizing,
)
from robosched.result import Status

# Per-solver option names for a time limit and a thread count (legacy SolverFactory path).
_TIME_OPTION = {
    "cbc": "seconds",
    "gurobi": "TimeLimit",
    "gurobi_direct": "TimeLimit",
    "gurobi_persistent": "TimeLimit",
    "cplex": "timelimit",
    "cplex_direct": "timelimit",
    "glpk": "tmlim",
    "scip": "limits/time",
    "xpress": "maxtime",
}


_THREAD_OPTION = {
    "cbc": "threads",
    "gurobi": "Threads",
    "gurobi_direct": "Threads",
    "gurobi_persistent": "Threads",
    "cplex": "threads",
    "cplex_direct": "threads",
    "scip": "parallel/maxnthreads",
}


def solve_pyomo(
    model: pyo.ConcreteModel,
    *,
    solver: str = "highs",
    time_limit: float = 10.0,
    threads: int | None = None,
    seed: int = 0,
    warm_start: bool = False,
    log: bool = False,
    abs_gap: float | None = None,
    rel_gap: float = 0.0,
    bounded: bool = True,
    options: dict[str, Any] | None = None,
    trace_bounds: bool = False,
    divisor: int | None = None,
    min_time: float = 0.5,
) -> MilpOutcome:
    """Solve ``model`` (one minimised objective) with ``solver``.

    ``warm_start``: the model's current variable values are a MIP start (set them all).
    ``abs_gap``: the absolute gap that proves optimality (below the objective's lattice
    step); ``None``: the solver's default, and ``optimal`` needs a gap of at most 1e-6.
    ``bounded``: the objective is known to be bounded, so "infeasible or unbounded"
    means infeasible. ``options``: passed to the solver as its own options (they win
    over the settings above). ``trace_bounds``: also record dual-bound improvements
    between solutions (HiGHS's MIP interrupt callback; it polls often, so off by
    default). ``divisor``: objective values are multiples of ``1 / divisor``, so trace
    incumbents within float noise of that lattice are snapped onto it.
    ``time_limit`` includes handing the model to HiGHS (at least ``min_time`` s stay for
    solving).

    Parameters
    ----------
    time_limit
        Wall-clock seconds for the solver.
    seed
        The solver's random seed.
    threads
        Solver threads; ``None``: :func:`robosched.threads.default_threads`.
    log
        Print the solver's log.
    solver
        A Pyomo solver name; ``"highs"`` by default.
    trace_bounds
        Record dual-bound improvements in the trace.
    """
    check_highs_options(options or {}, solver=solver)
    options = dict(options or {})
    scale = _time_scale(model)  # one pass over the variables serves the tolerance and the claims
    if solver.lower() in HIGHS_NAMES:
        options = _integrality_for_scale(scale, options)
    req = _Request(
        model, solver, time_limit, threads, seed, warm_start, log, abs_gap, rel_gap, bounded, options,
        trace_bounds, divisor, min_time,
    )
    outcome = _solve_highs(req) if solver.lower() in HIGHS_NAMES else _solve_legacy(req)
    return _within_tolerance(scale, outcome, req.options)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _solve_legacy(req: _Request) -> MilpOutcome:
    from pyomo.opt import SolutionStatus, TerminationCondition

    try:
        with _quiet("pyomo"):  # Pyomo logs a warning and a traceback for a name it cannot run
            opt = pyo.SolverFactory(req.solver)
            available = opt is not None and opt.available(exception_flag=False)
    except Exception as exc:  # pragma: no cover - depends on the plugin
        raise InputError("solver", f"Pyomo has no solver {req.solver!r}: {_first_line(exc)}") from None
    if not available:
        raise InputError("solver", f"MILP solver {req.solver!r} is not installed or not licensed")
    name = req.solver.lower()
    if name in _TIME_OPTION:
        opt.options[_TIME_OPTION[name]] = req.time_limit
    if req.threads is not None and name in _THREAD_OPTION:
        opt.options[_THREAD_OPTION[name]] = req.threads
    if name in _GAP_OPTIONS:
        rel_name, abs_name = _GAP_OPTIONS[name]
        opt.options[rel_name] = req.rel_gap
        if req.abs_gap is not None:
            opt.options[abs_name] = req.abs_gap
    for k, v in req.options.items():
        opt.options[k] = v
    kwargs: dict[str, Any] = {"tee": req.log, "load_solutions": False}
    if req.warm_start and getattr(opt, "warm_start_capable", lambda: False)():
        kwargs["warmstart"] = True
    t0 = time.perf_counter()
    res = opt.solve(req.model, **kwargs)
    runtime = time.perf_counter() - t0
    tc = res.solver.termination_condition
    has = len(res.solution) > 0 and res.solution(0).status in (
        SolutionStatus.optimal,
        SolutionStatus.feasible,
        SolutionStatus.globallyOptimal,
        SolutionStatus.locallyOptimal,
        SolutionStatus.bestSoFar,
    )
    objective = None
    if has:
        req.model.solutions.load_from(res)
        objective = pyo.value(next(req.model.component_data_objects(pyo.Objective, active=True)))
    status, bound, message = _classify_request(
        req,
        optimal=tc == TerminationCondition.optimal,
        infeasible=tc == TerminationCondition.infeasible
        or (tc == TerminationCondition.infeasibleOrUnbounded and req.bounded and not has),
        has=has,
        incumbent=objective,
        bound=_finite(getattr(res.problem, "lower_bound", None)),
    )
    return MilpOutcome(status, f"{name}:{tc}", objective, bound, runtime, has, message)


# HiGHS's default mip_feasibility_tolerance: a binary within it of 0 or 1 counts as integral.
_INTEGRALITY_TOL = 1e-6


def _time_scale(model: pyo.ConcreteModel) -> float:
    """The largest time the model's big-Ms span: its ``horizon`` where the formulation
    records one, and the largest finite bound of any non-binary variable."""
    scale = float(getattr(model, "horizon", 0) or 0)
    for v in model.component_data_objects(pyo.Var, active=True):
        if v.is_binary():
            continue
        for b in (v.lb, v.ub):
            if b is not None and math.isfinite(b):
                scale = max(scale, abs(float(b)))
    return scale


# HiGHS refuses a mip_feasibility_tolerance below this.
_FINEST_INTEGRALITY_TOL = 1e-10


def _integrality_for_scale(scale: float, options: dict[str, Any]) -> dict[str, Any]:
    """``options`` with HiGHS's integrality tolerance tightened to a quarter time unit over
    the model's big-Ms (``scale``, from :func:`_time_scale`), unless the user set one.

    Why: at HiGHS's default (1e-6), a binary of 1 - 1e-6 in a big-M row of 10**7 leaves 10
    time units of slack, and the "solution" overlaps tasks the rounded binaries separate
    (a 10**7 duration gave a schedule the validator rejected). Up to 2.5e9 a tolerance of
    0.25 / scale closes that hole; beyond, HiGHS's finest (1e-10) is used, and from 5e9 on
    :func:`_within_tolerance` keeps no proof."""
    if "mip_feasibility_tolerance" in options:
        return options
    if scale * _INTEGRALITY_TOL < 0.5:
        return options
    return {**options, "mip_feasibility_tolerance": max(_FINEST_INTEGRALITY_TOL, 0.25 / scale)}


def _within_tolerance(scale: float, outcome: MilpOutcome, options: dict[str, Any]) -> MilpOutcome:
    """``outcome`` with ``infeasible`` made ``unknown`` and ``optimal`` made ``feasible``
    (bound dropped) when the solver's integrality tolerance cannot prove them.

    A binary within ``mip_feasibility_tolerance`` of 0 or 1 is integral to HiGHS; times
    its big-M (about the horizon) that is slack a constraint can hide. Once it reaches
    half a time unit, a "proof" may rest on a schedule no integer assignment gives (the
    10**19-duration instance HiGHS called infeasible), so neither claim is kept.
    """
    if outcome.status not in (Status.INFEASIBLE, Status.OPTIMAL):
        return outcome
    try:
        tol = float(options.get("mip_feasibility_tolerance", _INTEGRALITY_TOL))
    except (TypeError, ValueError):
        tol = _INTEGRALITY_TOL
    if scale * tol < 0.5:
        return outcome
    why = (
        f"the model's times reach {scale:g} and the solver's integrality tolerance is {tol:g}, so a binary "
        f"within tolerance can hide {scale * tol:g} time units"
    )
    if outcome.status is Status.INFEASIBLE:
        status, claim = Status.UNKNOWN, "its infeasibility is not a proof"
    else:
        status, claim = Status.FEASIBLE, "its optimality and bound are not a proof"
    message = "; ".join(x for x in (outcome.message, f"{why}: {claim}") if x)
    return replace(outcome, status=status, bound=None, message=message)


def model_fingerprint(model: pyo.ConcreteModel) -> str:
    """A digest of the model's active rows (per component) and its variables (bounds,
    domain, fixed values), recorded by ``build()``: a model whose fingerprint differs has
    rows, variables or bounds that ``build()`` did not make (variable values, a MIP start,
    and the objective do not count: they change no schedule's feasibility).

    Why: ``build()``'s internal horizon is provably safe for the instance alone, so an
    infeasibility proof of a model the user changed may hold only within that horizon."""
    import hashlib

    h = hashlib.blake2b(digest_size=16)
    for c in model.component_objects(pyo.Constraint, active=True, descend_into=True):
        h.update(f"c:{c.name}:{sum(1 for _ in c.values() if _.active)};".encode())
    for v in model.component_data_objects(pyo.Var, descend_into=True):
        fixed = f"={v.value}" if v.fixed else ""
        h.update(f"v:{v.name}:{v.lb}:{v.ub}:{v.domain.name}{fixed};".encode())
    return h.hexdigest()


def ticking(deadline: Deadline, rule: Callable[..., Any]) -> Callable[..., Any]:
    """A Pyomo constraint ``rule`` that ticks ``deadline`` before each row (``rule`` itself
    without an active deadline, so a custom formulation's build is unchanged)."""
    if not deadline.active:
        return rule

    def ticked(m: Any, *index: Any) -> Any:
        deadline.tick()
        return rule(m, *index)

    return ticked


@contextlib.contextmanager
def quiet_rule_errors(deadline: Deadline) -> Any:
    """While a build with an active ``deadline`` runs, Pyomo's "Rule failed when
    generating expression" log line is dropped: a rule that stops at the deadline raises
    :class:`~robosched.formulations.deadline.BuildTimeout`, which is a result, not an error."""
    if not deadline.active:
        yield
        return
    with _quiet("pyomo.core"):
        yield


__all__ = [
    "HAND_OFF_CHUNK",
    "HIGHS_NAMES",
    "MilpOutcome",
    "_classify",
    "_hand_off",
    "_snap",
    "check_highs_options",
    "highs_option_names",
    "maximizing",
    "model_fingerprint",
    "quiet_rule_errors",
    "solve_pyomo",
    "ticking",
]
