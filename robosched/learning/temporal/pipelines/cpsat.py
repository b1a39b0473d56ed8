"""Method ``gnn+cpsat``: the GNN schedule at once, then CP-SAT warm-started from it.

Why: the GNN answers in milliseconds; handed to CP-SAT as a complete hint it gives the
exact model an incumbent from the start, so the anytime curve begins at the GNN's
makespan instead of at CP-SAT's first solution. The trace shows both stages: one point
with stage ``"gnn"``, then CP-SAT's points (stage ``"cpsat"``) on the same clock. The
time limit covers both. If the GNN fails, CP-SAT runs cold with the time that is left.

From 150 tasks (``cpsat_temporal.LNS_FROM_TASKS``) the hand-off depends on the robots
(:func:`scale_defaults`). With 15 or more tasks per robot, the rollout scores the state
every :data:`SCALE_REFRESH` decisions, the critical-path local search of ``gnn+ls``
polishes its schedule (option ``polish``; stage ``"ls"`` in the trace), and CP-SAT runs
its own cold search with the horizon at the polished makespan (``handoff="bound"``;
the polish then takes :data:`BOUND_POLISH_SHARE` of the limit) instead of following it:
there CP-SAT's own first schedule is closer to the best than the polished one and a
hinted run ends worse than cold CP-SAT, so the policy's schedule serves the early part of
the anytime curve (see docs/studies/temporal-scale.md). With more robots per task the
hint stays; on one worker the schedule is polished
first and CP-SAT improves it with its LNS neighbourhoods (``cpsat_temporal.lns_pays``,
``metrics.cpsat_search``).
``metrics.handoff`` and ``metrics.refresh`` say what ran. The rollout's
network is ``gnn``'s default for the instance's size (``policy.default_checkpoint``: the
distilled narrow one from 60 tasks on), so CP-SAT waits less for it.
"""

from __future__ import annotations

import os
import time
from dataclasses import replace
from typing import Any

from robosched import errors
from robosched.errors import InputError
from robosched.formulations.cpsat import temporal as cpsat_temporal
from robosched.heuristics import temporal_local_search as local_search
from robosched.learning.handoff import EXACT_MIN_S, without_solver
from robosched.learning.temporal import policy
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, Status, TracePoint
from robosched.settings import SolveSettings

METHOD = "gnn+cpsat"
# How the GNN schedule reaches CP-SAT (option ``handoff``):
#   "hint"      every variable hinted, horizon narrowed to the GNN makespan
#   "bound"     no hint, horizon = the GNN makespan
#   "cut"       no hint, horizon = GNN makespan - 1: CP-SAT must improve on the GNN
#               (infeasible then proves the GNN schedule optimal)
#   "hint-cut"  the hint and the horizon of "cut"
HANDOFFS = ("hint", "bound", "cut", "hint-cut")
DEFAULT_HANDOFF = "hint"
#: the hand-off and rollout refresh from ``cpsat_temporal.LNS_FROM_TASKS`` tasks where each
#: robot has at least BOUND_FROM_TASKS_PER_ROBOT tasks (see :func:`scale_defaults`).
#: Why: with 10 tasks per robot the hint has the better primal integral, with 20 or more
#: the bound; the threshold lies between the two, fitted to the scale presets (see
#: docs/studies/temporal-scale.md)
SCALE_HANDOFF = "bound"
SCALE_REFRESH = 4
BOUND_FROM_TASKS_PER_ROBOT = 15


#: the most of the time limit the GNN stage may take: on 500 tasks and 20 robots its
#: backtracking search once spent a whole 60 s limit on a dead end, leaving CP-SAT nothing
GNN_SHARE = 0.5
#: option ``polish``: the GNN's schedule goes through the critical-path local search
#: (at most POLISH_SHARE of the limit, POLISH_PATIENCE fruitless perturbations) before
#: CP-SAT; by default from ``cpsat_temporal.LNS_FROM_TASKS`` tasks as :func:`scale_defaults`
#: says (it pays at scale, and makes no difference on ScheduleNet's sizes: see
#: docs/studies/temporal-scale.md)
POLISH_SHARE = 0.1
POLISH_PATIENCE = 20
#: the polish's share under the bound hand-off (option ``polish_share``; :data:`POLISH_SHARE`
#: elsewhere): there CP-SAT's own search, not the polished schedule, makes the rest of the
#: curve, so every second of polish delays it, and the polish gains most in its first
#: second (see docs/studies/temporal-scale.md)
BOUND_POLISH_SHARE = 0.02


def scale_defaults(problem: TemporalProblem, threads: int | None) -> tuple[str, int, bool]:
    """The default ``(handoff, refresh, polish)`` for ``problem`` on ``threads`` workers.

    Below ``cpsat_temporal.LNS_FROM_TASKS`` tasks: the hint, a rollout scored at every
    decision, no polish. From there, with at least :data:`BOUND_FROM_TASKS_PER_ROBOT`
    tasks per robot: :data:`SCALE_HANDOFF`, :data:`SCALE_REFRESH` and the polish. With
    fewer: the hint, every decision scored, and the polish where CP-SAT's LNS follows
    the hint (``cpsat_temporal.lns_pays``: one worker).

    Why: with many tasks per robot cold CP-SAT's own first schedule is already close to
    the best and a hinted search does not catch up, so the policy's schedule only serves
    the early part of the curve and hands CP-SAT its makespan as the horizon (a coarser
    refresh, since it only has to come early); with many robots per task the hinted search
    is what pays. The figures behind each default: see docs/studies/temporal-scale.md."""
    if len(problem.tasks) < cpsat_temporal.LNS_FROM_TASKS:
        return DEFAULT_HANDOFF, 1, False
    if len(problem.tasks) < BOUND_FROM_TASKS_PER_ROBOT * len(problem.robots):
        return DEFAULT_HANDOFF, 1, cpsat_temporal.lns_pays(problem, threads)
    return SCALE_HANDOFF, SCALE_REFRESH, True


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TemporalProblem,
    settings: SolveSettings,
    *,
    checkpoint: str | os.PathLike[str] | None = None,
    **options: Any,
) -> Result:
    """GNN rollout, then ``robosched.formulations.cpsat.temporal.solve`` with its schedule
    as the warm start (a caller's ``warm_start`` is used instead when the GNN fails).
    Options ``max_backtracks`` and ``refresh`` go to the GNN stage, ``handoff`` (one of
    :data:`HANDOFFS`) picks how its schedule reaches CP-SAT, ``gnn_share`` (default
    :data:`GNN_SHARE`) is the most of the time limit the GNN stage may take, the other
    options go to CP-SAT. ``checkpoint`` picks the GNN stage's network (by default
    ``gnn``'s for the instance's size; ``metrics.checkpoint`` says which). The defaults of
    ``handoff`` and ``refresh`` depend on the size (:func:`scale_defaults`). With
    ``handoff="hint"``, a complete GNN schedule and ``cpsat_temporal.lns_pays`` (150 tasks
    or more, one worker), CP-SAT's ``interleave_search`` is on unless the caller sets it.
    Why: the hint is already a schedule, so what is left is to improve it, which LNS does
    far better than one tree search there (see docs/studies/temporal-scale.md)."""
    t0 = settings.started
    max_backtracks = options.pop("max_backtracks", policy.DEFAULT_BACKTRACKS)
    scale_handoff, scale_refresh, scale_polish = scale_defaults(problem, settings.threads)
    refresh = options.pop("refresh", scale_refresh)
    share = errors.share(options.pop("gnn_share", GNN_SHARE), "gnn_share")
    polish = options.pop("polish", None)
    if polish is not None and not isinstance(polish, bool):
        raise InputError("polish", f"must be true or false, got {polish!r}")
    lns = cpsat_temporal.lns_pays(problem, settings.threads)  # CP-SAT's LNS will follow a hint (150+ tasks, one worker)
    if polish is None:
        polish = scale_polish
    handoff = options.pop("handoff", scale_handoff)
    if handoff not in HANDOFFS:
        raise InputError("handoff", f"must be one of {', '.join(HANDOFFS)}, got {handoff!r}")
    polish_share = errors.share(
        options.pop("polish_share", BOUND_POLISH_SHARE if handoff == "bound" else POLISH_SHARE), "polish_share"
    )
    first = policy.solve(
        problem, settings.stage(float(settings.time_limit) * share),
        checkpoint=checkpoint, max_backtracks=max_backtracks, refresh=refresh,
    )
    gnn_time = time.perf_counter() - t0
    if first.status is Status.INFEASIBLE:
        return replace(first, method=METHOD, runtime_s=gnn_time)
    trace = [TracePoint(gnn_time, first.objective, None, "gnn")] if first.objective is not None else []
    gnn_makespan, rollout_time = first.objective, gnn_time
    polished, repaired = None, False
    if (polish and (first.schedule is not None or settings.warm_start is None) and local_search.supported(problem)
            and settings.left() >= EXACT_MIN_S):
        # the GNN's schedule is improved; where the rollout dead-ended, the search repairs a
        # greedy list schedule instead, so that CP-SAT still starts from a schedule (500
        # tasks x 20 robots: the rollout's 30 s share ran out, and cold CP-SAT needs 30-40 s
        # to its first). A caller's warm start is kept for that case.
        polished = local_search.search(
            problem, first.schedule, time_limit=min(float(settings.time_limit) * polish_share, settings.left()),
            patience=POLISH_PATIENCE, seed=settings.seed,
        )
        if polished.schedule is not None:
            trace += [TracePoint(gnn_time + s, float(m), None, "ls") for s, m in polished.found]
            repaired = first.schedule is None
            first = replace(first, schedule=polished.schedule, objective=float(polished.makespan))
        gnn_time = time.perf_counter() - t0
    hint = first.schedule if first.schedule is not None else settings.warm_start
    remaining = settings.left()
    if remaining < EXACT_MIN_S:  # the rollout (and polish) took the limit: CP-SAT could only overrun
        return replace(
            without_solver(first, method=METHOD, stage="gnn", t0=t0, left=remaining,
                           metrics={"gnn_s": rollout_time, "gnn_makespan": gnn_makespan, "handoff": handoff,
                                    "refresh": refresh}),
            trace=tuple(trace),
        )
    cut = first.schedule is not None and handoff in ("cut", "hint-cut")
    if first.schedule is not None and handoff != "hint":
        incumbent = int(max(a.end for a in first.schedule.assignments))  # the polished one, if polished
        horizon = incumbent - 1 if cut else incumbent
        give = hint if handoff == "hint-cut" else None
        second = cpsat_temporal.solve(
            problem, settings.stage(remaining, warm_start=give),
            horizon=max(0, horizon), **options,
        )
        nothing_below = second.schedule is None and second.bound is not None and second.bound >= incumbent
        if cut and (second.status is Status.INFEASIBLE or nothing_below):
            # nothing below the GNN makespan exists (CP-SAT: no schedule within the
            # horizon GNN - 1, so every schedule's makespan is >= the GNN's): optimal
            second = replace(
                second, status=Status.OPTIMAL, schedule=first.schedule, objective=first.objective,
                bound=first.objective, message="CP-SAT proved no schedule beats the GNN's",
                trace=(*second.trace, TracePoint(second.runtime_s, first.objective, first.objective, "final")),
            )
        elif second.status is Status.INFEASIBLE:  # cannot be: the GNN schedule fits the horizon
            second = replace(second, status=Status.UNKNOWN, schedule=None, objective=None, bound=None)
        elif cut and second.bound is not None:
            # a bound of the restricted model bounds the problem only up to the GNN makespan
            second = replace(second, bound=min(second.bound, float(incumbent)))
        if second.schedule is None and give is None:
            second = replace(second, message=second.message.replace("; returning the warm start", ""))
    else:
        if first.schedule is not None and "interleave_search" not in options and lns:
            options["interleave_search"] = True
        second = cpsat_temporal.solve(
            problem, settings.stage(remaining, warm_start=hint), **options
        )
    trace += [TracePoint(gnn_time + p.time, p.objective, p.bound, "cpsat") for p in second.trace]
    runtime = time.perf_counter() - t0
    metrics = {**dict(second.metrics), "gnn_s": rollout_time, "gnn_makespan": gnn_makespan,
               "checkpoint": first.metrics.get("checkpoint"), "handoff": handoff, "refresh": refresh}
    if polished is not None and polished.makespan is not None:
        metrics.update(polished_makespan=float(polished.makespan), polish_s=polished.seconds, polish_share=polish_share)
    if repaired:
        metrics["start"] = "repair"
    message = second.message
    if repaired:
        message = f"gnn failed ({first.message}); cpsat started from the local search's repair of a greedy start" + (
            f"; {message}" if message else "")
    elif first.schedule is None:
        message = f"gnn failed ({first.message}); cpsat ran cold" + (f"; {message}" if message else "")
    result = replace(
        second, method=METHOD, runtime_s=runtime, trace=tuple(trace), metrics=metrics, message=message
    )
    if not second.status.has_schedule and second.status is not Status.INFEASIBLE and first.schedule is not None:
        # CP-SAT gave nothing usable in the time left: the GNN schedule stands
        result = replace(
            result, status=Status.FEASIBLE, schedule=first.schedule, objective=first.objective,
            message=f"cpsat found no better schedule in {remaining:.2f} s; {second.message}",
        )
    return result
