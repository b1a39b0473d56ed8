"""The HiGHS driver of :func:`~robosched.formulations.milp.common.solve_pyomo`, through
Pyomo's ``appsi_highs`` interface, and the check of HiGHS option names.

Kept apart from the solver-neutral front because it is the one driver with a MIP start,
callbacks, a stop hook and a hand-off in chunks.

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
from collections.abc import Iterable, Mapping
from dataclasses import replace
from typing import Any

import pyomo.environ as pyo

# highspy is imported with its driver, before any model is built, and not first by Pyomo's
# availability check after the build: a Ctrl-C's KeyboardInterrupt that lands inside
# highspy's extension init comes out of it as an ImportError, which Pyomo then takes (and
# keeps, for the process) as "highspy is not installed"
with contextlib.suppress(ImportError):
    import highspy  # noqa: F401

from robosched import progress
from robosched.errors import InputError
from robosched.formulations.milp.outcome import (
    MilpOutcome,
    _classify_request,
    _finite,
    _quiet,
    _Request,
    _snap,
    _solution_tuples,
)
from robosched.result import Status, TracePoint
from robosched.threads import reset_highs_scheduler

HIGHS_NAMES = ("highs", "appsi_highs")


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


def _solve_highs(req: _Request) -> MilpOutcome:
    from pyomo.contrib.appsi.base import TerminationCondition as TC
    from pyomo.contrib.appsi.solvers import Highs

    t_call = time.perf_counter()
    opt = Highs()
    if not opt.available():
        if progress.stop_requested():  # the stop broke highspy's import: it is a stop, not a missing solver
            raise KeyboardInterrupt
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
    status, bound, message = _classify_request(
        req,
        optimal=tc == TC.optimal or interrupted,
        infeasible=not interrupted
        and (tc == TC.infeasible or (tc == TC.infeasibleOrUnbounded and req.bounded and not has)),
        has=has,
        incumbent=incumbent,
        bound=_finite(res.best_objective_bound),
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

