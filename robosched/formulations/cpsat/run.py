"""The one way robosched runs CP-SAT: parameters, anytime trace, status, bound, stop.

Why one module: each CP-SAT model (temporal, coalition, transport) used to carry its own
parameter setter, solution callback and status classifier, and the copies drifted (the
coalition model called a gap-limited stop "optimal"). This is what ``milp/common.py`` is
to the MILPs. A model builds a ``CpModel``; :func:`run` solves it and says what was
*established*:

- ``optimal`` only when CP-SAT proved it *and* the incumbent equals the bound on the
  objective's lattice (a ``relative_gap_limit`` stop is ``feasible``, "stopped at a gap
  limit", with CP-SAT's own bound);
- the bound is CP-SAT's best objective bound, rounded up onto the lattice when the
  objective is integral, and kept when no schedule was found;
- ``infeasible`` is CP-SAT's proof *for this model*; a caller whose model is a restriction
  (a user horizon, a restricted transport model) must demote it;
- the trace holds every improving solution and every bound improvement, each point with
  the incumbent and bound of that moment, and each is also emitted to
  :mod:`robosched.progress` listeners (the CLI's live status line);
- a stop request (Ctrl-C through :func:`robosched.progress.request_stop`) makes CP-SAT
  return its best so far; the outcome says ``interrupted``.

Parameters: the model's defaults, then the caller's ``options``, each a ``SatParameters``
field (repeated fields take a list) or ``parameters="text format"`` as in OR-Tools' own
examples (``"num_workers:4 subsolvers:'core' subsolvers:'default_lp'"``). Any mistake is
an :class:`~robosched.errors.InputError` naming the option.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ortools.sat.python import cp_model

from robosched import progress
from robosched.errors import InputError, closest
from robosched.result import Status, TracePoint
from robosched.settings import SolveSettings, run_settings
from robosched.threads import resolve_threads

# options that are not SatParameters fields but CP-SAT text-format parameter strings
TEXT_FORMAT_OPTIONS = ("parameters", "params")


# What CP-SAT's solution info says about a warm start ("complete_hint": the hint itself was
# a feasible solution; "[hint]": a solution found by the hint-guided search).
HINT_NOTES = {
    "accepted": "warm start accepted: CP-SAT took it as a feasible first solution",
    "guided": "warm start not feasible as given: CP-SAT used it to guide its search",
    "not used": "warm start not used: no CP-SAT solution came from it",
}


@dataclass(frozen=True)
class CpOutcome:
    """What one CP-SAT run established (values are read from ``solver`` when
    ``has_solution``)."""

    status: Status
    code: Any  # CP-SAT's CpSolverStatus
    solver_status: str
    objective: float | None
    bound: float | None
    runtime_s: float
    message: str
    trace: tuple[TracePoint, ...]
    solver: cp_model.CpSolver
    interrupted: bool = False
    hint: str = ""  # a key of HINT_NOTES, or "" when the model had no hint

    @property
    def has_solution(self) -> bool:
        return self.code in (cp_model.OPTIMAL, cp_model.FEASIBLE)

    def stats(self) -> dict[str, float]:
        """Search statistics worth keeping in a result's metrics."""
        s = self.solver
        return {"conflicts": s.num_conflicts, "branches": s.num_branches, "wall_time": s.wall_time}


def set_parameters(
    solver: cp_model.CpSolver,
    *,
    time_limit: float,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    log_callback: Callable[[str], None] | None = None,
    defaults: Mapping[str, Any] | None = None,
    options: Mapping[str, Any] | None = None,
) -> None:
    """Apply robosched's settings, the model's ``defaults``, then the caller's ``options``."""
    p = solver.parameters
    p.max_time_in_seconds = max(0.0, float(time_limit))
    p.random_seed = int(seed)
    p.num_workers = resolve_threads(threads)
    # CP-SAT's own C++ SIGINT catcher aborts the process when its handler is unset
    # (std::bad_function_call); robosched handles Ctrl-C itself (see _solve_stoppable)
    p.catch_sigint_signal = False
    p.log_search_progress = bool(log or log_callback)
    if log_callback is not None:
        p.log_to_stdout = False
        solver.log_callback = log_callback
    for key, value in {**(defaults or {}), **(options or {})}.items():
        _set_one(p, key, value)


def _set_one(p: Any, key: str, value: Any) -> None:
    where = f"option {key}"
    if key in TEXT_FORMAT_OPTIONS:
        if not isinstance(value, str):
            raise InputError(where, f"expected CP-SAT parameters in text format, got {value!r}")
        from google.protobuf import text_format
        from ortools.sat import sat_parameters_pb2

        try:  # parsed in Python first: a clear message, and nothing printed by the C++ side
            text_format.Parse(value, sat_parameters_pb2.SatParameters())
        except text_format.ParseError as exc:
            raise InputError(where, f"not valid CP-SAT parameters in text format: {_first_line(exc)}") from None
        if not p.merge_text_format(value):
            raise InputError(where, f"CP-SAT refused the parameters {value!r}")
        return
    if key.startswith("_") or not hasattr(p, key) or callable(getattr(p, key)):
        raise InputError(key, f"unknown option {key!r} (not a CP-SAT parameter{closest(key, _parameter_names())})")
    current = getattr(p, key)
    try:
        if _is_repeated(current):
            values = list(value) if isinstance(value, list | tuple) else [value]
            current.clear()
            current.extend(values)
        else:
            setattr(p, key, value)
    except (TypeError, ValueError, AttributeError) as exc:
        raise InputError(key, f"bad value {value!r} for this CP-SAT parameter: {_value_error(current, exc)}") from None


def _value_error(current: Any, exc: BaseException) -> str:
    """What a SatParameters field takes, in words (pybind's own message stops at a colon
    before its list of signatures)."""
    if _is_repeated(current):
        return "expected a list of values of its type (a JSON list)"
    kind = {bool: "true or false", int: "an integer", float: "a number", str: "text"}.get(type(current))
    if kind is not None:
        return f"expected {kind}"
    return _first_line(exc).rstrip(":")


def _parameter_names() -> list[str]:
    """Every SatParameters field name (for the nearest name to a misspelt option)."""
    from ortools.sat import sat_parameters_pb2

    return [*sat_parameters_pb2.SatParameters.DESCRIPTOR.fields_by_name, *TEXT_FORMAT_OPTIONS]


def _is_repeated(field: Any) -> bool:
    return hasattr(field, "extend") and hasattr(field, "clear") and not isinstance(field, str | bytes)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def is_integral(model: cp_model.CpModel) -> bool:
    """Whether the objective takes integer values only (CP-SAT's integer objective, as
    opposed to a user's floating-point one), so its bound may be rounded up."""
    return not model.proto.has_floating_point_objective()


def is_maximization(model: cp_model.CpModel) -> bool:
    """Whether the model's objective is maximised (CP-SAT stores ``maximize`` as a negated
    minimisation with scaling factor -1; a floating-point objective says so itself)."""
    pr = model.proto
    if pr.has_floating_point_objective():
        return bool(pr.floating_point_objective.maximize)
    return pr.has_objective() and pr.objective.scaling_factor < 0


def lattice_value(raw: float, divisor: int = 1, integral: bool = True) -> float:
    """An integral scaled objective without float noise, over ``divisor``."""
    if not integral:
        return float(raw) / divisor
    r = round(raw)
    return (r if abs(raw - r) < 1e-6 else raw) / divisor


def lattice_bound(raw: float, divisor: int = 1, integral: bool = True, maximize: bool = False) -> float:
    """A bound on an integral objective rounds onto the lattice towards the incumbent:
    *up* for a minimisation (a lower bound), *down* for a maximisation (an upper one)."""
    if not integral or math.isinf(raw) or math.isnan(raw):
        return float(raw) / divisor
    if maximize:
        return math.floor(raw + 1e-6) / divisor
    return math.ceil(raw - 1e-6) / divisor


def _tighter(b: float, than: float | None, maximize: bool) -> bool:
    """Whether bound ``b`` is tighter than ``than`` (higher for a minimisation)."""
    return than is None or (b < than if maximize else b > than)


def objective_fingerprint(model: cp_model.CpModel) -> str:
    """A text form of the model's objective, recorded by ``build()`` so that
    :func:`objective_changed` can tell when a user replaced it."""
    pr = model.proto
    if pr.has_floating_point_objective():
        return "float:" + str(pr.floating_point_objective)
    return "int:" + str(pr.objective)


def objective_changed(model: cp_model.CpModel, fingerprint: str) -> bool:
    """Whether the objective differs from the one recorded as ``fingerprint``."""
    return bool(fingerprint) and objective_fingerprint(model) != fingerprint


def model_fingerprint(model: cp_model.CpModel) -> str:
    """A digest of the model's variables (their domains) and constraints, recorded by
    ``build()``: a model whose fingerprint differs has rows, variables or domains that
    ``build()`` did not make (hints, assumptions, the name and the objective do not count:
    they change no schedule's feasibility).

    Why: ``build()``'s internal horizon is provably safe for the instance alone, so an
    infeasibility proof of a model the user changed may hold only within that horizon.
    The digest is of the model's binary protobuf, written by OR-Tools' C++ side (reading
    each domain from Python took 1 s at 1000 tasks x 50 robots, and counted against the
    time limit)."""
    import hashlib
    import os
    import tempfile

    copy = cp_model.CpModel()
    copy.proto.copy_from(model.proto)
    copy.proto.clear_objective()
    copy.proto.clear_floating_point_objective()
    copy.proto.clear_solution_hint()
    copy.proto.clear_name()
    copy.clear_assumptions()
    with tempfile.TemporaryDirectory(prefix="robosched-fp-") as tmp:
        path = os.path.join(tmp, "model.pb")  # not .txt: OR-Tools writes the binary form
        copy.export_to_file(path)
        with open(path, "rb") as f:
            return hashlib.blake2b(f.read(), digest_size=16).hexdigest()


def objective_on_solution(model: cp_model.CpModel, solver: cp_model.CpSolver) -> float | None:
    """The model's objective evaluated from the solution's variable values, independently
    of the objective value CP-SAT reports (the contract compares the two)."""
    pr = model.proto
    if pr.has_floating_point_objective():
        fo = pr.floating_point_objective
        total = sum(c * solver.value(_var(model, v)) for v, c in zip(fo.vars, fo.coeffs)) + fo.offset
        return float(total)
    if not pr.has_objective():
        return None
    o = pr.objective
    raw = sum(c * solver.value(_var(model, v)) for v, c in zip(o.vars, o.coeffs))
    factor = o.scaling_factor or 1.0
    return float((raw + o.offset) * factor)


def _var(model: cp_model.CpModel, index: int) -> Any:
    """The variable (or its negation, for CP-SAT's negative references) of ``index``."""
    if index >= 0:
        return model.get_int_var_from_proto_index(index)
    return -model.get_int_var_from_proto_index(-index - 1)


class _Recorder(cp_model.CpSolverSolutionCallback):
    """Records every improving solution; bound improvements come through
    :meth:`on_bound`. Each point carries the incumbent and bound of that moment."""

    def __init__(self, t0: float, divisor: int, integral: bool, source: str, maximize: bool = False) -> None:
        super().__init__()
        self.t0 = t0
        self.divisor = divisor
        self.integral = integral
        self.maximize = maximize
        self.source = source
        self.points: list[TracePoint] = []
        self.infos: list[str] = []
        self.objective: float | None = None
        self.bound: float | None = None
        self._lock = threading.Lock()

    def on_solution_callback(self) -> None:
        with self._lock:
            self.objective = lattice_value(self.objective_value, self.divisor, self.integral)
            b = lattice_bound(self.best_objective_bound, self.divisor, self.integral, self.maximize)
            if math.isfinite(b) and _tighter(b, self.bound, self.maximize):
                self.bound = b
            self.infos.append(self.response_proto.solution_info)
            self._point("solution")

    def on_bound(self, raw: float) -> None:
        with self._lock:
            b = lattice_bound(raw, self.divisor, self.integral, self.maximize)
            if not math.isfinite(b) or not _tighter(b, self.bound, self.maximize):
                return
            self.bound = b
            self._point("bound")

    def _point(self, stage: str) -> None:
        point = TracePoint(time.perf_counter() - self.t0, self.objective, self.bound, stage)
        self.points.append(point)
        progress.emit(progress.Progress(point.time, point.objective, point.bound, self.source))


def run(
    model: cp_model.CpModel,
    *,
    time_limit: float = 10.0,
    seed: int = 0,
    threads: int | None = None,
    log: bool = False,
    log_callback: Callable[[str], None] | None = None,
    divisor: int = 1,
    defaults: Mapping[str, Any] | None = None,
    options: Mapping[str, Any] | None = None,
    source: str = "cpsat",
) -> CpOutcome:
    """Solve ``model`` (minimised or maximised) and classify honestly; see the module docstring.

    ``divisor``: the model's objective is ``divisor`` times the reported one (exactly
    scaled weighted objectives). The search runs in a worker thread so that the main
    thread keeps handling signals: a Ctrl-C stops the search, and the best result so far
    comes back instead of nothing.

    Parameters
    ----------
    time_limit
        Wall-clock seconds for CP-SAT.
    seed
        CP-SAT's random seed.
    threads
        CP-SAT workers; ``None``: :func:`robosched.threads.default_threads`.
    log
        Print CP-SAT's search log.
    log_callback
        A callable that receives each line of CP-SAT's log.
    """
    solver = cp_model.CpSolver()
    set_parameters(
        solver, time_limit=time_limit, seed=seed, threads=threads, log=log, log_callback=log_callback,
        defaults=defaults, options=options,
    )
    integral = is_integral(model)
    maximize = is_maximization(model)
    hinted = model.proto.has_solution_hint() and len(model.proto.solution_hint.vars) > 0
    t0 = time.perf_counter()
    rec = _Recorder(t0, divisor, integral, source, maximize)
    solver.best_bound_callback = rec.on_bound
    code = _solve_stoppable(solver, model, rec)
    runtime = time.perf_counter() - t0
    interrupted = progress.stop_requested()
    name = solver.status_name(code)
    hint = ""
    if hinted:
        if "complete_hint" in rec.infos:
            hint = "accepted"
        elif any("hint" in info for info in rec.infos):
            hint = "guided"
        else:
            hint = "not used"
        progress.emit(progress.Progress(runtime, None, None, source, HINT_NOTES[hint]))
    has = code in (cp_model.OPTIMAL, cp_model.FEASIBLE)
    objective = lattice_value(solver.objective_value, divisor, integral) if has else None
    bound: float | None = None
    if code not in (cp_model.INFEASIBLE, cp_model.MODEL_INVALID):
        b = lattice_bound(solver.best_objective_bound, divisor, integral, maximize)
        bound = b if math.isfinite(b) else None
        if rec.bound is not None and _tighter(rec.bound, bound, maximize):
            bound = rec.bound
    stopped = stop_reason(solver, time_limit, interrupted, has)
    status, message = _classify(code, objective, bound, integral, stopped, model, maximize, solver)
    points = list(rec.points)
    if has or bound is not None:
        last = points[-1] if points else None
        if last is None or last.objective != objective or last.bound != bound:
            points.append(TracePoint(runtime, objective, bound, "final"))
    return CpOutcome(status, code, name, objective, bound, runtime, message, tuple(points), solver, interrupted, hint)


def model_run(
    settings: SolveSettings | None, options: dict[str, Any], *, warm_start: bool = False
) -> tuple[SolveSettings, dict[str, Any]]:
    """What a built CP-SAT model's ``solve_model`` runs with: the settings
    (:func:`robosched.settings.run_settings`, which takes them out of ``options``) and the
    keywords of :func:`run` for them, ``log_callback`` included (a callable given each line
    of CP-SAT's log, read from ``options`` too: it is no :class:`SolveSettings` field).
    What stays in ``options`` is CP-SAT's parameters."""
    run_with = run_settings(settings, options, warm_start=warm_start)
    keywords = {
        "time_limit": run_with.time_limit, "seed": run_with.seed, "threads": run_with.threads, "log": run_with.log,
        "log_callback": options.pop("log_callback", None),
    }
    return run_with, keywords


def _solve_stoppable(solver: cp_model.CpSolver, model: cp_model.CpModel, rec: _Recorder) -> Any:
    """``solver.solve`` in a worker thread, stoppable through :mod:`robosched.progress`.

    A ``KeyboardInterrupt`` in the waiting thread (no handler installed, e.g. in a
    notebook) also stops the search cleanly before it propagates."""
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["code"] = solver.solve(model, rec)
        except BaseException as exc:  # re-raised in the caller's thread
            box["error"] = exc

    worker = threading.Thread(target=target, name="robosched-cpsat", daemon=True)
    worker.start()
    # registered so that progress.running() tells a Ctrl-C handler this solver will stop
    # on request; the stop itself is the poll below
    with progress.stoppable(lambda: None):
        _wait_stoppable(solver, worker)
    if "error" in box:
        raise box["error"]
    return box["code"]


def _wait_stoppable(solver: cp_model.CpSolver, worker: threading.Thread) -> None:
    try:
        # The stop flag is polled rather than acted on from the signal handler: a stop
        # requested before CP-SAT's search began (during model building, or in the
        # instant before the C++ solve starts) would otherwise be lost; stop_search is
        # idempotent, so asking again each poll is harmless.
        while worker.is_alive():
            if progress.stop_requested():
                solver.stop_search()
            worker.join(0.05)
    except KeyboardInterrupt:
        while worker.is_alive():
            solver.stop_search()
            worker.join(0.05)
        raise


def stop_reason(solver: cp_model.CpSolver, time_limit: float, interrupted: bool, has_solution: bool) -> str:
    """Why a CP-SAT search that did not finish stopped, in words that are true: a stop
    request, ``stop_after_first_solution`` (a solution well before the limit), the
    deterministic time limit (spent), else the wall-clock limit."""
    if interrupted:
        return "interrupted"
    p = solver.parameters
    if p.stop_after_first_solution and has_solution and solver.wall_time < 0.9 * time_limit:
        return "stopped after its first solution (stop_after_first_solution)"
    if p.max_deterministic_time < 1e300 and solver.deterministic_time >= 0.95 * p.max_deterministic_time:
        return f"deterministic time limit ({p.max_deterministic_time:g}) reached"
    return f"time limit ({time_limit:g} s) reached"


def _classify(
    code: int,
    objective: float | None,
    bound: float | None,
    integral: bool,
    stopped: str,
    model: cp_model.CpModel,
    maximize: bool,
    solver: cp_model.CpSolver,
) -> tuple[Status, str]:
    if code == cp_model.OPTIMAL and objective is not None:
        tol = 1e-9 * max(1.0, abs(objective)) + (0.0 if integral else 1e-6 * max(1.0, abs(objective)))
        if bound is not None and (bound - objective if maximize else objective - bound) <= tol:
            return Status.OPTIMAL, ""
        shown = "none" if bound is None else f"{bound:g}"
        return Status.FEASIBLE, f"stopped at a gap limit (objective {objective:g}, bound {shown})"
    if code == cp_model.FEASIBLE:
        return Status.FEASIBLE, f"{stopped} before optimality was proved"
    if code == cp_model.INFEASIBLE:
        return Status.INFEASIBLE, "CP-SAT proved that no schedule meets every constraint of the model"
    if code == cp_model.MODEL_INVALID:
        # the model's own error, else the parameters' (CP-SAT puts that in solution_info)
        why = model.validate() or solver.solution_info() or "an invalid model or parameter (CP-SAT gave no reason)"
        return Status.UNKNOWN, f"CP-SAT rejected the model: {why}"
    return Status.UNKNOWN, f"no schedule found and infeasibility not proved ({stopped})"


__all__ = [
    "HINT_NOTES",
    "TEXT_FORMAT_OPTIONS",
    "CpOutcome",
    "is_integral",
    "is_maximization",
    "lattice_bound",
    "lattice_value",
    "model_fingerprint",
    "model_run",
    "objective_changed",
    "objective_fingerprint",
    "objective_on_solution",
    "run",
    "set_parameters",
    "stop_reason",
]
