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

Stopping and watching: HiGHS runs in highspy's solver thread (appsi waits for it from the
calling thread, so a Ctrl-C handler still runs there). The solve registers
``cancelSolve`` with :func:`robosched.progress.stoppable`, so
:func:`~robosched.progress.request_stop` makes HiGHS return its incumbent and dual bound,
which are kept (``interrupted`` on the outcome, and its message says so rather than
blaming the time limit). Each improving solution (and, with ``trace_bounds``, each bound
improvement) is also emitted to :mod:`robosched.progress` listeners.
"""

from __future__ import annotations

import contextlib
import difflib
import functools
import logging
import math
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from typing import Any

import pyomo.environ as pyo

from robosched import progress
from robosched.errors import InputError
from robosched.formulations.deadline import Deadline
from robosched.result import Status, TracePoint
from robosched.threads import reset_highs_scheduler

HIGHS_NAMES = ("highs", "appsi_highs")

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
# Relative and absolute MIP gap option names, where known.
_GAP_OPTIONS = {
    "cbc": ("ratioGap", "allowableGap"),
    "gurobi": ("MIPGap", "MIPGapAbs"),
    "gurobi_direct": ("MIPGap", "MIPGapAbs"),
    "gurobi_persistent": ("MIPGap", "MIPGapAbs"),
    "cplex": ("mip_tolerances_mipgap", "mip_tolerances_absmipgap"),
    "scip": ("limits/gap", "limits/absgap"),
}
# Without a declared absolute gap, "optimal" needs incumbent and bound this close.
_PROOF_TOL = 1e-6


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


@functools.lru_cache(maxsize=1)
def highs_option_names() -> tuple[str, ...]:
    """Every option name HiGHS (highspy) takes, as its own ``writeOptions`` lists them."""
    import os
    import tempfile

    import highspy

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "options.txt")
        h.writeOptions(path)
        with open(path, encoding="utf-8") as f:
            lines = f.read().splitlines()
    return tuple(sorted({ln.split("=")[0].strip() for ln in lines if "=" in ln and not ln.lstrip().startswith("#")}))


def _is_highs_option(name: str) -> bool:
    import highspy

    h = highspy.Highs()
    h.setOptionValue("output_flag", False)  # an unknown name is an error HiGHS would print
    return name in highs_option_names() or h.getOptionType(name)[0] == highspy.HighsStatus.kOk


def check_highs_options(options: Mapping[str, Any], own: Iterable[str] = (), solver: str = "highs") -> None:
    """Refuse an option that is neither HiGHS's nor the method's own (``own``), naming
    the closest; nothing is checked for another Pyomo solver, whose names we do not know.

    Why: a misspelt ``-O solvr=cbc`` or ``-O bogus=1`` used to be passed to HiGHS, which
    ignored it, so the run looked as asked while it was not."""
    if str(solver).lower() not in HIGHS_NAMES:
        return
    own = tuple(own)
    for key in options:
        if key in own or _is_highs_option(key):
            continue
        names = [*own, *highs_option_names()]
        close = difflib.get_close_matches(key, names, n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise InputError(key, f"unknown option {key!r} (not one of this method's options nor a HiGHS option{hint})")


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
    """
    check_highs_options(options or {}, solver=solver)
    options = dict(options or {})
    if solver.lower() in HIGHS_NAMES:
        options = _integrality_for_scale(model, options)
    req = _Request(
        model, solver, time_limit, threads, seed, warm_start, log, abs_gap, rel_gap, bounded, options,
        trace_bounds, divisor, min_time,
    )
    outcome = _solve_highs(req) if solver.lower() in HIGHS_NAMES else _solve_legacy(req)
    return _within_tolerance(model, outcome, req.options)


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


def _solve_highs(req: _Request) -> MilpOutcome:
    from pyomo.contrib.appsi.base import TerminationCondition as TC
    from pyomo.contrib.appsi.solvers import Highs

    t_call = time.perf_counter()
    opt = Highs()
    if not opt.available():
        raise InputError("solver", "HiGHS (highspy) is not available to Pyomo")
    # translation to HiGHS counts against the time limit, and stops at it
    handed = _hand_off(opt, req.model, t_call + float(req.time_limit))
    if handed is not None:
        return MilpOutcome(
            Status.UNKNOWN, "highs:not_started", None, None, time.perf_counter() - t_call, False,
            f"time limit reached while handing the model to HiGHS ({handed[0]} of {handed[1]} rows handed over)",
        )
    opt.config.time_limit = max(float(req.min_time), float(req.time_limit) - (time.perf_counter() - t_call))
    opt.config.load_solution = False
    opt.config.warmstart = bool(req.warm_start)
    opt.config.stream_solver = bool(req.log)
    opt.config.mip_gap = float(req.rel_gap)
    hopts: dict[str, Any] = {"random_seed": int(req.seed), "mip_rel_gap": float(req.rel_gap)}
    if req.abs_gap is not None:
        hopts["mip_abs_gap"] = float(req.abs_gap)
    if req.threads is not None:
        hopts["threads"] = int(req.threads)
    hopts.update(req.options)
    opt.highs_options = hopts
    points: list[TracePoint] = []
    t0 = time.perf_counter()

    def improving(event: Any) -> None:  # HiGHS calls this at every improving MIP solution
        out = event.data_out
        point = TracePoint(
            time.perf_counter() - t0,
            _snap(out.objective_function_value, req.divisor),
            _finite(out.mip_dual_bound),
            "solution",
        )
        points.append(point)
        progress.emit(progress.Progress(point.time, point.objective, point.bound, "highs"))

    last_bound = [-math.inf]

    def bound_improved(event: Any) -> None:
        """Record dual-bound improvements between solutions (HiGHS polls this often)."""
        out = event.data_out
        b = _finite(out.mip_dual_bound)
        if b is not None and b > last_bound[0] + 1e-6:
            last_bound[0] = b
            point = TracePoint(time.perf_counter() - t0, _snap(out.objective_function_value, req.divisor), b, "bound")
            points.append(point)
            progress.emit(progress.Progress(point.time, point.objective, point.bound, "highs"))

    with contextlib.suppress(Exception):  # highspy without the callback API: no trace
        opt._solver_model.cbMipImprovingSolution.subscribe(improving)
        if req.trace_bounds:
            opt._solver_model.cbMipInterrupt.subscribe(bound_improved)
    highs = opt._solver_model
    stopped = [False]

    def stop() -> None:  # from a signal handler or another thread: HiGHS returns its best so far
        stopped[0] = True
        with contextlib.suppress(Exception):
            highs.cancelSolve()

    reset_highs_scheduler()  # another thread count than the last HiGHS solve's must not fail
    with progress.stoppable(stop):
        if stopped[0]:  # stopped before HiGHS started (highspy would forget an early cancel)
            return MilpOutcome(
                Status.UNKNOWN, "highs:interrupted", None, None, time.perf_counter() - t0, False,
                "interrupted before HiGHS started",
            )
        with _quiet_appsi():  # appsi warns about HiGHS's kInterrupt status; we handle it below
            res = opt.solve(req.model)
    runtime = time.perf_counter() - t0
    tc = res.termination_condition
    interrupted = stopped[0] or _interrupted(highs)
    incumbent = _finite(res.best_feasible_objective)
    has = res.best_feasible_objective is not None
    if interrupted and not has:  # appsi drops the incumbent of an interrupted MIP: read it back
        incumbent, has = _interrupted_incumbent(highs, req.divisor)
    if has:
        res.solution_loader.load_vars()
        if req.warm_start and not interrupted and not _values_match(req.model, incumbent):
            # Seen with HiGHS 1.16: when presolve reduces the model and the MIP start is
            # optimal in the reduced space, it may hand back the start's *original* values
            # with the reduced objective. Those values are not the solution it reports, so
            # solve again without the start in the time left (once).
            left = float(req.time_limit) - (time.perf_counter() - t_call)
            retry = _solve_highs(replace(req, warm_start=False, time_limit=max(float(req.min_time), left)))
            note = "HiGHS returned values inconsistent with its objective after the MIP start; solved again without it"
            return replace(retry, message="; ".join(x for x in (retry.message, note) if x))
    status, bound, message = _classify(
        optimal=tc == TC.optimal or interrupted,
        infeasible=not interrupted
        and (tc == TC.infeasible or (tc == TC.infeasibleOrUnbounded and req.bounded and not has)),
        has=has,
        incumbent=incumbent,
        bound=_finite(res.best_objective_bound),
        abs_gap=req.abs_gap,
        maximize=maximizing(req.model),
        loosened=_gap_loosened(req),
    )
    solver_status = f"highs:{tc.name}"
    if interrupted:
        solver_status = "highs:interrupted"
        if status is not Status.OPTIMAL:
            message = (
                "interrupted before optimality was proved" if has else "interrupted before a schedule was found"
            )
    return MilpOutcome(
        status, solver_status, incumbent, bound, runtime, has, message, _solution_tuples(points), tuple(points),
        interrupted,
    )


#: rows handed to HiGHS between two looks at the clock (a model with fewer goes in one call)
HAND_OFF_CHUNK = 2000


def _hand_off(opt: Any, model: pyo.ConcreteModel, deadline: float) -> tuple[int, int] | None:
    """``opt.set_instance(model)``, stopping at ``deadline`` (a ``time.perf_counter()``
    time): ``None`` once HiGHS has the whole model, else (rows handed over, rows).

    Why in chunks: appsi translates every row in Python (generate_standard_repn), about
    0.1-0.3 ms a row on two shared cores, so at 45,000 rows the hand-off alone was 11 s
    past a 1 s limit. The model goes in as ``set_instance`` would put it (the same rows
    and columns in the same order): with its constraints set aside, then the rows in
    chunks of :data:`HAND_OFF_CHUNK`, then the objective."""
    cons = list(model.component_data_objects(pyo.Constraint, descend_into=True, active=True))
    if len(cons) <= HAND_OFF_CHUNK:
        opt.set_instance(model)
        return None
    components = list(model.component_objects(pyo.Constraint, descend_into=True, active=True))
    objectives = list(model.component_objects(pyo.Objective, descend_into=True, active=True))
    try:
        for c in (*components, *objectives):
            c.deactivate()
        opt.set_instance(model)  # variables of no row yet; rows and objective below
    finally:
        for c in (*components, *objectives):
            c.activate()
    for lo in range(0, len(cons), HAND_OFF_CHUNK):
        if time.perf_counter() > deadline:
            return lo, len(cons)
        opt.add_constraints(cons[lo : lo + HAND_OFF_CHUNK])
    from pyomo.contrib.appsi.utils.get_objective import get_objective

    objective = get_objective(model)
    if objective is not None:
        opt.set_objective(objective)
    return None


def _values_match(model: pyo.ConcreteModel, incumbent: float | None) -> bool:
    """Whether the loaded variable values give the objective the solver reported."""
    if incumbent is None:
        return True
    try:
        active = next(model.component_data_objects(pyo.Objective, active=True))
        value = float(pyo.value(active))
    except Exception:  # nothing to compare with: trust the solver
        return True
    return abs(value - incumbent) <= 1e-4 * max(1.0, abs(incumbent))  # float noise, not a stale start


@contextlib.contextmanager
def _quiet_appsi() -> Any:
    with _quiet("pyomo.contrib.appsi.solvers.highs", logging.ERROR):
        yield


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


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def _interrupted(highs: Any) -> bool:
    try:
        import highspy

        return bool(highs.getModelStatus() == highspy.HighsModelStatus.kInterrupt)
    except Exception:
        return False


def _interrupted_incumbent(highs: Any, divisor: int | None) -> tuple[float | None, bool]:
    """HiGHS's incumbent after an interrupt, where it has a feasible one."""
    try:
        info = highs.getInfo()
        if highs.getSolution().value_valid and int(info.primal_solution_status) == 2:  # kSolutionStatusFeasible
            value = _snap(info.objective_function_value, divisor)
            return value, value is not None
    except Exception:
        pass
    return None, False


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
    status, bound, message = _classify(
        optimal=tc == TerminationCondition.optimal,
        infeasible=tc == TerminationCondition.infeasible
        or (tc == TerminationCondition.infeasibleOrUnbounded and req.bounded and not has),
        has=has,
        incumbent=objective,
        bound=_finite(getattr(res.problem, "lower_bound", None)),
        abs_gap=req.abs_gap,
        maximize=maximizing(req.model),
        loosened=_gap_loosened(req),
    )
    return MilpOutcome(status, f"{name}:{tc}", objective, bound, runtime, has, message)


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


def _integrality_for_scale(model: pyo.ConcreteModel, options: dict[str, Any]) -> dict[str, Any]:
    """``options`` with HiGHS's integrality tolerance tightened to a quarter time unit over
    the model's big-Ms, unless the user set one.

    Why: at HiGHS's default (1e-6), a binary of 1 - 1e-6 in a big-M row of 10**7 leaves 10
    time units of slack, and the "solution" overlaps tasks the rounded binaries separate
    (a 10**7 duration gave a schedule the validator rejected). Up to 2.5e9 a tolerance of
    0.25 / scale closes that hole; beyond, HiGHS's finest (1e-10) is used, and from 5e9 on
    :func:`_within_tolerance` keeps no proof."""
    if "mip_feasibility_tolerance" in options:
        return options
    scale = _time_scale(model)
    if scale * _INTEGRALITY_TOL < 0.5:
        return options
    return {**options, "mip_feasibility_tolerance": max(_FINEST_INTEGRALITY_TOL, 0.25 / scale)}


def _within_tolerance(model: pyo.ConcreteModel, outcome: MilpOutcome, options: dict[str, Any]) -> MilpOutcome:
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
    scale = _time_scale(model)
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
