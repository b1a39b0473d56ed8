"""Large-neighbourhood search on the temporal MILP: HiGHS re-optimises a few tasks at a time.

Why: HiGHS proves the temporal MILP's bound at the root (on ScheduleNet's medium and
large sizes it equals CP-SAT's proven optimum), but its branch and bound barely improves a
MIP start (see docs/studies/temporal-milp-start.md). So the gap left is the start's own distance to the
optimum. A sub-MILP in which most tasks keep their robot and their order against each
other, and a few (a window of the incumbent around one moment) may move to any robot and
any place, is small enough for HiGHS to solve to optimality in a fraction of a second
(fix-and-optimize, the MIP heuristic behind RINS and local branching). Repeating it over
random windows walks the incumbent down; the window size adapts to what HiGHS can close
in its sub-limit.

The sub-MILP's objective is ``Cmax + eps * sum(e)`` with ``eps * sum(e) < 1``: the
makespan first, then the sum of task ends. The makespan of a schedule rarely drops by
moving one window, and without the second term every window whose tasks are off the
critical path is a plateau; compressing the rest makes the room a later window needs.

One persistent HiGHS instance (Pyomo's appsi interface) serves every round: a round only
fixes and frees variables and sets the start, so nothing is translated twice. Each
accepted schedule is re-timed exactly and checked by the independent validator.
"""

from __future__ import annotations

import contextlib
import math
import random
import time
from dataclasses import dataclass, field
from typing import Any

import pyomo.environ as pyo

from robosched import progress
from robosched.formulations.deadline import BuildTimeout
from robosched.formulations.milp import temporal as milp_temporal
from robosched.formulations.milp.common import _hand_off
from robosched.problems.schedule import Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.result import TracePoint
from robosched.threads import reset_highs_scheduler

# The window's first size (tasks), its limits, and HiGHS's time per round.
FIRST_WINDOW = 10
MIN_WINDOW = 4
SUB_LIMIT_S = 1.0
# HiGHS may stop a round when the sum of ends is within this much per task of its optimum.
END_SLACK = 0.5


@dataclass(slots=True)
class LnsOutcome:
    """What the search found: the best ``schedule`` and its ``makespan``, the ``trace`` of
    makespan improvements (times since the search started), and counters for the report
    (``improvements`` also counts schedules accepted for earlier ends alone)."""

    schedule: Schedule
    makespan: float
    trace: list[TracePoint] = field(default_factory=list)
    rounds: int = 0
    improvements: int = 0
    stopped_at_bound: bool = False


def _key(problem: TemporalProblem, schedule: Schedule) -> tuple[float, float]:
    """(makespan, sum of task ends): the order in which the search accepts schedules."""
    ends = [a.end for a in schedule.assignments]
    return (float(max(ends, default=0)), float(sum(ends)))


def _pin(var: Any, value: int | None) -> None:
    """Fix a binary by its bounds (``None``: free it again). Bounds, not ``fix()``: appsi
    re-translates every constraint of a variable whose fixed flag changes, but a bound
    change is one call to HiGHS."""
    var.setlb(0 if value is None else value)
    var.setub(1 if value is None else value)


def _fix_outside(m: pyo.ConcreteModel, schedule: Schedule, free: set[str], reach: float) -> None:
    """Tasks outside ``free`` keep their robot, and two of them keep their order; so does a
    free task against a fixed one whose midpoint lies more than ``reach`` away (the window
    moves tasks locally: the sub-MILP stays small however many tasks the instance has).
    Pinned to ``schedule``'s values, the same as its MIP start's (``set_start``)."""
    rows = schedule.by_task()
    start = {t: a.start for t, a in rows.items()}
    end = {t: a.end for t, a in rows.items()}
    mid = {t: (start[t] + end[t]) / 2 for t in rows}
    for t, r in m.ELIGIBLE:
        _pin(m.x[t, r], None if t in free else int(rows[t].robots[0] == r))
    for a, b in m.Y_PAIRS:
        moves = (a in free and b in free) or ((a in free or b in free) and abs(mid[a] - mid[b]) <= reach)
        _pin(m.y[a, b], None if moves else milp_temporal.first_of_pair(start, end, a, b))


def _window(schedule: Schedule, size: int, rng: random.Random) -> tuple[set[str], float]:
    """A neighbourhood of ``size`` tasks, and how far from its midpoint a free task may
    change its order against a fixed one (the chosen tasks' span plus two mean task
    durations). Three kinds, drawn at random, because each reaches schedules the others
    cannot: the tasks nearest one moment (a third of the time the makespan's end, where
    the objective is decided); the tasks of two robots nearest one moment (a robot's
    sequence re-cut); ``size`` tasks anywhere (a few at once, each moved locally)."""
    rows = list(schedule.assignments)
    horizon = max(a.end for a in rows)
    mean = sum(a.end - a.start for a in rows) / len(rows)
    kind = rng.random()
    if kind < 0.2:
        chosen = rng.sample(rows, min(size, len(rows)))
        return {a.task for a in chosen}, 2 * mean
    if kind < 0.6:
        robots = sorted({a.robots[0] for a in rows})
        pair = set(rng.sample(robots, min(2, len(robots))))
        pool = [a for a in rows if a.robots[0] in pair]
        if len(pool) >= MIN_WINDOW:
            rows = pool
    centre = horizon if rng.random() < 1 / 3 else rng.uniform(0, horizon)
    rows.sort(key=lambda a: (abs((a.start + a.end) / 2 - centre), rng.random()))
    chosen = rows[:size]
    mids = [(a.start + a.end) / 2 for a in chosen]
    return {a.task for a in chosen}, max(mids) - min(mids) + 2 * mean


def improve(
    problem: TemporalProblem,
    schedule: Schedule,
    *,
    time_limit: float,
    bound: float | None = None,
    seed: int = 0,
    threads: int | None = 1,
    sub_limit: float = SUB_LIMIT_S,
) -> LnsOutcome:
    """Improve a valid ``schedule`` by fix-and-optimize rounds for ``time_limit`` seconds.

    Stops early at ``bound`` (a proven lower bound on the makespan: nothing is left to
    gain) and on a stop request (:func:`robosched.progress.request_stop`). The returned
    schedule is always one the validator accepts: the input when nothing better is found.
    """
    from pyomo.contrib.appsi.solvers import Highs

    from robosched.validate import validate

    t0 = time.perf_counter()
    best = schedule
    best_key = _key(problem, best)
    out = LnsOutcome(best, best_key[0])
    n = len(problem.tasks)
    target = math.ceil(bound - 1e-6) if bound is not None else None
    if n < 2 or (target is not None and best_key[0] <= target):
        out.stopped_at_bound = target is not None
        return out
    try:  # building the model counts towards the limit: where it does not fit, the input stands
        m = milp_temporal.build(problem, int(best_key[0]), deadline=t0 + time_limit)
    except BuildTimeout:
        return out
    horizon = max(1, int(best_key[0]))
    eps = 1.0 / (n * (horizon + 1))  # eps * sum(e) < 1: the makespan decides first
    m.makespan_obj.deactivate()
    m.lns_obj = pyo.Objective(expr=m.Cmax + eps * sum(m.e[t] for t in m.TASKS), sense=pyo.minimize)
    if not milp_temporal.set_start(m, problem, best):
        return out
    opt = Highs()
    opt.config.load_solution = False
    opt.config.warmstart = True
    opt.config.stream_solver = False
    cfg = opt.update_config
    cfg.check_for_new_or_removed_constraints = False
    cfg.check_for_new_or_removed_params = False
    cfg.check_for_new_objective = False
    cfg.update_constraints = False
    cfg.update_params = False
    cfg.update_named_expressions = False
    cfg.update_objective = False
    rng = random.Random(seed)
    size = min(n, FIRST_WINDOW)
    reset_highs_scheduler()
    if _hand_off(opt, m, t0 + time_limit) is not None:  # the time ran out handing the model to HiGHS
        return out
    stopped = [False]

    def stop() -> None:
        stopped[0] = True
        with contextlib.suppress(Exception):
            opt._solver_model.cancelSolve()

    with progress.stoppable(stop):
        while not stopped[0]:
            left = time_limit - (time.perf_counter() - t0)
            if left < 0.05:
                break
            _fix_outside(m, best, *_window(best, size, rng))
            milp_temporal.set_start(m, problem, best)
            m.Cmax.setub(best_key[0])
            opt.config.time_limit = max(0.05, min(sub_limit, left))
            opt.highs_options = {"random_seed": rng.randrange(2**31 - 1), "mip_rel_gap": 0.0, "mip_abs_gap": eps * n * END_SLACK,
                                 "threads": 1 if threads is None else int(threads), "output_flag": False}
            out.rounds += 1
            res = opt.solve(m)
            closed = str(res.termination_condition.name) == "optimal"
            if res.best_feasible_objective is not None:
                res.solution_loader.load_vars()
                cand = milp_temporal.extract(m, problem)
                if not validate(problem, cand):  # no violations
                    key = _key(problem, cand)
                    if key < best_key:
                        if key[0] < best_key[0]:  # equal makespans with earlier ends are no trace point
                            out.trace.append(TracePoint(time.perf_counter() - t0, key[0], bound, "lns"))
                            progress.emit(progress.Progress(out.trace[-1].time, key[0], bound, "milp-lns"))
                        best, best_key = cand, key
                        out.improvements += 1
            # a window HiGHS closes is too small to hold an improvement; one it cannot is too big
            size = min(n, size + 2) if closed else max(MIN_WINDOW, size - 1)
            if target is not None and best_key[0] <= target:
                out.stopped_at_bound = True
                break
    out.schedule, out.makespan = best, best_key[0]
    return out

