"""The ``cpsat`` method of the transport kind: bounds first, then the model with its
symmetry row and a hint, then the fallback schedule when CP-SAT finds none.

Why a module of its own: this is the registered method, which composes the model, the
bounds and the solution side; a custom formulation uses :func:`~.model.build` and
:func:`~.solving.solve_model` without it.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

from robosched import progress
from robosched.analysis.transport import serial_schedule
from robosched.formulations.cpsat.transport.bounds import (
    hint_without_returns,
    instance_lower_bound,
    relaxation_helps,
    tails_relaxation,
)
from robosched.formulations.cpsat.transport.lns_stages import lns_pays, staged_solve
from robosched.formulations.cpsat.transport.model import build, schedule_visits
from robosched.formulations.cpsat.transport.solution import add_hint
from robosched.formulations.cpsat.transport.solving import solve_model
from robosched.formulations.cpsat.transport.symmetry import break_robot_symmetry, canonical_robots
from robosched.formulations.deadline import BuildTimeout, timeout_result
from robosched.problems.schedule import Schedule
from robosched.problems.transport import TransportProblem
from robosched.result import Result, Status, TracePoint
from robosched.settings import SolveSettings
from robosched.validate import objective_value, validate


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TransportProblem,
    settings: SolveSettings,
    **options: Any,
) -> Result:
    """Build, hint from ``warm_start`` (complete hint; default: the serial plan of
    :func:`~robosched.analysis.transport.serial_schedule` where
    :func:`needs_serial_hint`), solve; see :func:`solve_model`. Options
    ``relaxation=False`` and ``buffers=False`` switch off the instance bound and the buffer
    visits; ``hint_visits=True`` (with ``buffers=True`` and a warm start) offers only the
    buffer visits the warm start makes (:func:`~.model.schedule_visits`): a model that
    holds a buffered hint exactly at little more than the buffer-free model's size
    (``metrics["hint_visits"]``: how many); ``robot_workload=True`` adds the redundant per-robot workload constraint
    (:func:`robot_workload`, off by default); ``robot_symmetry=False`` leaves out
    :func:`break_robot_symmetry` (``metrics["robot_symmetry"]``: "broken", "none" where no
    two robots are alike, "off"); other options are CP-SAT parameters (over
    :func:`default_parameters`).

    Unless ``relaxation=False``, a robot-free relaxation and the robots' workload first give
    a valid lower bound (at most a tenth of the time limit, 2 s at most), added as a
    redundant constraint: it often closes the gap early. It runs only where it can help
    (:func:`~robosched.formulations.cpsat.transport.bounds.relaxation_helps`: with robots);
    ``metrics["relaxation"]`` says whether it ran ("ran", "skipped: ...", "off"), and
    ``relaxation_bound`` / ``relaxation_s`` what it gave and cost.

    Option ``return_bound=True`` (off by default; with the return trip only): first spend
    up to a quarter of the time limit on the tails model
    (:func:`~robosched.formulations.cpsat.transport.bounds.tails_relaxation`), a much
    stronger bound there (``metrics["return_bound"]``), whose schedule, when no usable
    warm start is given, hints everything but the final deliveries
    (``metrics["return_hint"]``); see docs/studies/transport-exact.md.

    When CP-SAT finds no schedule in time, the hinted schedule (or the serial plan, hinted
    or not) is returned (it is valid): ``source="warm_start"`` for the user's,
    ``"fallback"`` for the serial plan; it is ``optimal`` only when it meets the bound.
    Building the model counts towards ``time_limit``: where the build runs out of it, the
    same schedule comes back, the message saying how far the build got.
    """
    t0 = settings.started
    lb = None
    bound_metrics: dict[str, Any] = {}
    if not options.pop("relaxation", True):
        bound_metrics["relaxation"] = "off"
    elif not relaxation_helps(problem):
        bound_metrics["relaxation"] = "skipped: no robots and an exact model (the relaxation is the model itself)"
    else:
        lb = instance_lower_bound(
            problem, time_limit=min(2.0, 0.1 * settings.time_limit), threads=settings.threads, seed=settings.seed
        )
        bound_metrics.update(relaxation="ran", relaxation_bound=lb, relaxation_s=round(time.perf_counter() - t0, 3))
    tails = None
    if options.pop("return_bound", False) and problem.has_transport and problem.return_to_end:
        t1 = time.perf_counter()
        tails = tails_relaxation(
            problem, time_limit=0.25 * settings.time_limit, threads=settings.threads, seed=settings.seed
        )
        lb = tails.bound if lb is None else max(lb, tails.bound)
        bound_metrics.update(return_bound=tails.bound, return_bound_s=round(time.perf_counter() - t1, 3))
    buffers, workload = bool(options.pop("buffers", False)), bool(options.pop("robot_workload", False))
    visits = None
    if options.pop("hint_visits", False) and buffers and settings.warm_start is not None:
        visits = schedule_visits(problem, settings.warm_start)
        bound_metrics["hint_visits"] = len(visits)
    try:
        cm = build(problem, buffers=buffers, robot_workload=workload, deadline=settings.deadline(), visits=visits)
    except BuildTimeout as exc:
        return without_model(problem, settings.warm_start, t0, exc, lb, bound_metrics)
    if options.pop("robot_symmetry", True):
        bound_metrics["robot_symmetry"] = "broken" if break_robot_symmetry(cm) else "none"
        cm.keep_as_built()  # ours, not the user's
    else:
        bound_metrics["robot_symmetry"] = "off"
    start = settings.warm_start
    note = add_hint(cm, canonical_robots(cm, settings.warm_start)) if settings.warm_start is not None else "unused"
    hinted = settings.warm_start is not None and not note
    if note:  # no usable warm start: the serial plan, always feasible
        serial = serial_schedule(problem)
        # a valid warm start the model cannot hold (a buffer visit the model does not
        # offer) is still the fallback: never answer worse than the caller's own schedule
        own_valid = settings.warm_start is not None and _valid(problem, settings.warm_start)
        start = settings.warm_start if own_valid else serial
        if tails is not None and tails.schedule is not None and not cm.buffer_visits:
            # the tails model's plan, CP-SAT adding the final deliveries, is hinted instead
            # of the serial plan (which stays the fallback schedule)
            bound_metrics["return_hint"] = hint_without_returns(cm, canonical_robots(cm, tails.schedule)) > 0
        if needs_serial_hint(problem) and not bound_metrics.get("return_hint"):
            add_hint(cm, canonical_robots(cm, serial))
        note = "" if settings.warm_start is None else note
    if lns_pays(problem, settings.threads, options, settings.time_limit):  # large shop, one worker: LNS stages
        complete = settings.warm_start if hinted and _valid(problem, settings.warm_start) else None
        res = staged_solve(cm, settings, lower_bound=lb, hint=complete, options=options)
    else:
        res = solve_model(cm, settings.rest(0.01), lower_bound=lb, **options)
    if res.status is Status.UNKNOWN and res.schedule is None and start is not None and _valid(problem, start):
        # no CP-SAT solution (time limit, interrupt): the hinted schedule is still one
        obj = float(objective_value(problem, start))
        own = start is settings.warm_start
        if res.solver_status == "MODEL_INVALID":  # CP-SAT refused to search at all
            why = res.message or "CP-SAT rejected the model"
            when = ""
        else:
            why = "interrupted" if progress.stop_requested() else "time limit"
            when = " before CP-SAT's first solution"
        res = replace(
            res,
            status=Status.OPTIMAL if res.bound is not None and obj <= res.bound else Status.FEASIBLE,
            objective=obj,
            schedule=start,
            source="warm_start" if own else "fallback",
            message=f"{why}{when}: returning the {'warm start' if own else 'serial plan'}",
            trace=(TracePoint(time.perf_counter() - t0, obj, res.bound, "hint"),),
        )
    metrics = {**dict(res.metrics), **bound_metrics}
    if settings.warm_start is None:  # the hint was robosched's own (the serial or tails plan), not a warm start
        metrics.pop("warm_start", None)
    elif note:  # the warm start could not be turned into a hint
        metrics["warm_start"] = "not used"
    res = replace(res, runtime_s=time.perf_counter() - t0, metrics=metrics)
    given = settings.warm_start
    if (res.schedule is not None and given is not None and start is given and res.objective is not None
            and float(objective_value(problem, given)) < res.objective):
        # CP-SAT's best is worse than the caller's valid (unhintable) warm start: that stands
        res = replace(res, status=Status.FEASIBLE, objective=float(objective_value(problem, given)), schedule=given,
                      source="warm_start",
                      message="; ".join(x for x in (res.message, "CP-SAT found nothing better than the warm start") if x))
    if note:
        res = replace(res, message="; ".join(x for x in (res.message, note) if x))
    return res


def without_model(
    problem: TransportProblem,
    warm_start: Schedule | None,
    t0: float,
    exc: BuildTimeout,
    lb: int | None,
    bound_metrics: dict[str, Any],
    method: str = "cpsat",
) -> Result:
    """The result of a solve whose model did not build in time: the warm start where it
    is valid, else the serial plan (always valid), ``feasible`` (``optimal`` only at the
    instance bound ``lb``); ``unknown`` if neither validates. (The transport MILP's too.)"""
    own = warm_start is not None and _valid(problem, warm_start)
    start = warm_start if own else serial_schedule(problem)
    if start is None or not (own or _valid(problem, start)):
        return replace(timeout_result(method, "transport", problem.name, t0, exc, bound=lb), metrics=bound_metrics)
    obj = float(objective_value(problem, start))
    status = Status.OPTIMAL if lb is not None and obj <= lb else Status.FEASIBLE
    return Result(
        method=method,
        status=status,
        kind="transport",
        instance=problem.name,
        objective=obj,
        bound=None if lb is None else float(lb),
        runtime_s=time.perf_counter() - t0,
        schedule=start,
        solver_status="BUILD_TIMEOUT",
        message=f"{exc.message}: returning the {'warm start' if own else 'serial plan'}",
        trace=(TracePoint(time.perf_counter() - t0, obj, None if lb is None else float(lb), "hint"),),
        metrics={**bound_metrics, "families_built": exc.built, "families": exc.total},
        source="warm_start" if own else "fallback",
    )


def needs_serial_hint(problem: TransportProblem) -> bool:
    """Whether CP-SAT should start from the serial plan when the user gave no warm start.

    With robots or blocking, CP-SAT alone may find no schedule at all for a long time (the
    IFAC cell), so the serial plan is hinted. A classic job shop (no robots, no blocking)
    has schedules everywhere and CP-SAT finds one at once; hinting the serial plan, whose
    makespan is the sum of all processing, only misleads it (see
    docs/studies/transport-classic.md). It stays the fallback schedule either way."""
    return problem.has_transport or problem.blocking


def _valid(problem: TransportProblem, schedule: Schedule) -> bool:
    return not validate(problem, schedule)

