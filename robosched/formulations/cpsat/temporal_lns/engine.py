"""The anytime loop of the decomposition: propose a neighbourhood, re-optimise it by a
CP-SAT sub-model, keep the result when it validates and is not worse.

Why a loop over sub-models: at warehouse sizes the full model needs most of a minute for
a first schedule, while a sub-model of a few dozen free tasks (the rest fixed) solves in
a fraction of a second and can only improve the incumbent it is cut from. The incumbent's
key is (makespan, sum of ends): a neighbourhood that cannot lower the makespan still
makes room by ending its tasks earlier, so the search does not stall on a plateau. After
each accepted round the incumbent is compacted (every task at its earliest time for the
same robots and order, by the local search's decoder) where that lowers the key.

Parallel rounds. With an executor (:mod:`robosched.executors`: a process pool, or a Dask
cluster), up to ``workers`` neighbourhoods are solved at once; a new one is drawn
disjoint from those in flight (no task in common, and no robot in common or no time in
common). Each result is applied to the incumbent *of the moment it returns*, validated
again and kept only if still not worse; a result that clashes with what was merged
meanwhile is dropped (``conflicts``).

The neighbourhood comes from ``choose`` where given (a learned proposer plugs in there:
``choose(view, size, rng)`` returns a
:class:`~robosched.formulations.cpsat.temporal_lns.neighbourhoods.Neighbourhood`, or
``None`` for the default), else from the adaptive choice between the four kinds. A
``choose`` with a ``feedback(neighbourhood, score)`` method hears each outcome.
Each kind's size adapts: a sub-model CP-SAT closes in under a quarter of its time grows, one it
cannot close shrinks.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import random
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from robosched import progress
from robosched.errors import InputError
from robosched.executors import Engine
from robosched.formulations.cpsat.temporal_lns.neighbourhoods import KINDS, PROPOSERS, AdaptiveChooser, Neighbourhood
from robosched.formulations.cpsat.temporal_lns.submodel import SubJob, SubProblem, SubSolution, extract, solve_job
from robosched.formulations.cpsat.temporal_lns.view import ProblemIndex, ScheduleView
from robosched.heuristics import temporal_local_search as decoder
from robosched.problems.schedule import Assignment, Schedule
from robosched.problems.temporal import TemporalProblem
from robosched.validate import validate

#: a neighbourhood's first size (tasks), its limits, and CP-SAT's seconds per sub-model
DEFAULT_SIZE = 15
MIN_SIZE = 6
MAX_SIZE = 400
SUB_LIMIT_S = 0.2
#: no sub-model is started with less time than this left
MIN_SUB_S = 0.05
#: proposals tried for one disjoint from those in flight, before waiting for one to end
DISJOINT_TRIES = 12
#: what an outcome scores for its kind: a lower makespan, earlier ends only, nothing
SCORE_MAKESPAN, SCORE_ENDS = 1.0, 0.3

Choose = Callable[[ScheduleView, int, random.Random], "Neighbourhood | None"]


@dataclass
class LnsOutcome:
    """The best schedule, its makespan, the trace of lower makespans ((seconds on the
    caller's clock, makespan), the start first) and the search's counters."""

    schedule: Schedule
    makespan: int
    trace: list[tuple[float, int]] = field(default_factory=list)
    rounds: int = 0
    accepted: int = 0
    improved: int = 0  # rounds that lowered the makespan
    conflicts: int = 0  # parallel results dropped because they clashed with merged ones
    compactions: int = 0
    closed: int = 0  # sub-models CP-SAT solved to optimality
    by_kind: dict[str, list[int]] = field(default_factory=dict)  # kind -> [rounds, accepted, improved]
    stopped: str = "time"  # "time", "bound" or "stop" (a stop request)
    seconds: float = 0.0


class InlineEngine(Engine):
    """Runs each job at once, in this process: the search without an executor."""

    name = "inline"

    def submit(self, fn: Callable[[Any], Any], item: Any) -> cf.Future[Any]:
        fut: cf.Future[Any] = cf.Future()
        try:
            fut.set_result(fn(item))
        except Exception as exc:  # the driver counts it as a round without a result
            fut.set_exception(exc)
        return fut


@dataclass
class _Search:
    """The search's state between rounds."""

    index: ProblemIndex
    view: ScheduleView
    out: LnsOutcome
    rng: random.Random
    chooser: AdaptiveChooser
    choose: Choose | None
    sizes: dict[str, int]
    compiled: Any  # the decoder's compiled problem, None where it does not cover the instance
    t0: float
    bound: int | None

    def propose(self, busy: list[tuple[Neighbourhood, SubProblem]]) -> tuple[Neighbourhood, SubProblem] | None:
        """A neighbourhood and its sub-problem, disjoint from those in ``busy``; ``None``
        when none was found in :data:`DISJOINT_TRIES` draws."""
        for _ in range(DISJOINT_TRIES if busy else 1):
            nb = None
            if self.choose is not None:
                nb = self.choose(self.view, self.sizes.get("custom", DEFAULT_SIZE), self.rng)
            if nb is None:
                kind = self.chooser.pick()
                nb = PROPOSERS[kind](self.view, self.sizes[kind], self.rng)
            sub = extract(self.view, nb)
            if sub.free and all(_apart(nb, sub, other, osub) for other, osub in busy):
                return nb, sub
        return None

    def merge(self, nb: Neighbourhood, sub: SubProblem, sol: SubSolution, limit: float) -> None:
        """Apply ``sol`` to the incumbent if it validates and is not worse; score its kind."""
        self.out.rounds += 1
        self.out.closed += sol.optimal
        stats = self.out.by_kind.setdefault(nb.kind, [0, 0, 0])
        stats[0] += 1
        size_key = nb.kind if nb.kind in self.sizes else "custom"
        if sol.optimal and sol.seconds < 0.25 * limit:
            self.sizes[size_key] = min(MAX_SIZE, math.ceil(self.sizes.get(size_key, DEFAULT_SIZE) * 1.1))
        elif not sol.optimal:
            self.sizes[size_key] = max(MIN_SIZE, math.floor(self.sizes.get(size_key, DEFAULT_SIZE) * 0.9))
        score = 0.0
        rows = self.view.rows
        changed = {t: v for t, v in sol.rows.items() if (v[0], v[1], v[2]) != (rows[t].robots[0], rows[t].start, rows[t].end)}
        if changed:
            cand = Schedule(tuple(Assignment(t, (changed[t][0],), changed[t][1], changed[t][2]) if t in changed else a
                                  for t, a in ((a.task, a) for a in self.view.schedule.assignments)))
            before = self.view.key
            if self._take(self._settled(cand), sub):
                stats[1] += 1
                if self.view.makespan < before[0]:
                    stats[2] += 1
                    score = SCORE_MAKESPAN
                else:
                    score = SCORE_ENDS if self.view.total < before[1] else 0.0
        self.chooser.reward(nb.kind, score)
        feedback = getattr(self.choose, "feedback", None)
        if feedback is not None:
            feedback(nb, score)

    def _take(self, cand: Schedule, sub: SubProblem | None) -> bool:
        """Make ``cand`` the incumbent if it is valid and its key not above the incumbent's."""
        ends = [a.end for a in cand.assignments]
        key = (max(ends), sum(ends))
        if key > self.view.key:
            return False
        if validate(self.index.problem, cand):
            if sub is not None:
                self.out.conflicts += 1
            return False
        improved = key[0] < self.view.makespan
        self.view = ScheduleView.of(self.index, cand)
        self.out.accepted += 1
        if improved:
            self.out.improved += 1
            elapsed = time.perf_counter() - self.t0
            self.out.trace.append((elapsed, key[0]))
            progress.emit(progress.Progress(elapsed, float(key[0]), None if self.bound is None else float(self.bound),
                                            "cpsat-lns"))
        return True

    def _settled(self, cand: Schedule) -> Schedule:
        """``cand`` with every task at its earliest time for the same robots and order (the
        local search's decoder; never later, task by task), where the decoder covers the
        instance: a sub-solution that ends its tasks earlier lets the fixed tasks after
        them follow, which is how the makespan falls."""
        cp = self.compiled
        if cp is None:
            return cand
        order, robot = decoder.initial_solution(cp, cand)
        d = decoder.decode(cp, order, robot)
        if d is None or d.late > 0:
            return cand
        self.out.compactions += 1
        return decoder.to_schedule(cp, robot, d)


def _apart(a: Neighbourhood, sa: SubProblem, b: Neighbourhood, sb: SubProblem) -> bool:
    """Whether two neighbourhoods share no task, and no robot or no time."""
    if a.tasks & b.tasks:
        return False
    disjoint_time = sa.span[1] <= sb.span[0] or sb.span[1] <= sa.span[0]
    return disjoint_time or not (sa.robots & sb.robots)


def improve(
    problem: TemporalProblem,
    schedule: Schedule,
    *,
    time_limit: float,
    seed: int = 0,
    bound: float | None = None,
    choose: Choose | None = None,
    engine: Engine | None = None,
    workers: int = 1,
    size: int = DEFAULT_SIZE,
    sub_time_limit: float = SUB_LIMIT_S,
    kinds: tuple[str, ...] = KINDS,
    started: float | None = None,
) -> LnsOutcome:
    """Improve ``schedule`` (complete and valid for ``problem``) by neighbourhood search
    for ``time_limit`` seconds.

    Parameters
    ----------
    problem, schedule
        The instance and a schedule the validator accepts.
    time_limit
        Seconds for the search; no sub-model is started past it, and each one's CP-SAT
        limit ends by it.
    seed
        Seeds the neighbourhood draws and each sub-model's CP-SAT.
    bound
        A proven lower bound on the makespan: the search stops when it reaches it.
    choose
        Proposes the next neighbourhood (see the module docstring); ``None``: the
        adaptive choice between ``kinds``.
    engine, workers
        An executor (:func:`robosched.executors.open_engine`) and how many sub-models
        it solves at once; ``None``: one at a time, in this process.
    size, sub_time_limit
        The neighbourhoods' first size in tasks, and CP-SAT's seconds per sub-model.
    kinds
        The neighbourhood kinds the adaptive choice draws from.
    started
        The :func:`time.perf_counter` value the trace counts from (default: now; a
        method passes its own clock's start, so the trace is on it).

    Returns
    -------
    LnsOutcome
        The best schedule (validated; never worse than ``schedule``) and the trace.
    """
    t0 = time.perf_counter()
    clock = t0 if started is None else started
    if validate(problem, schedule):
        raise InputError("schedule", "the neighbourhood search needs a complete, valid schedule to start from")
    unknown = sorted(set(kinds) - set(PROPOSERS))
    if unknown or not kinds:
        raise InputError("kinds", f"unknown neighbourhood kind(s) {unknown}; known: {', '.join(PROPOSERS)}")
    index = ProblemIndex.of(problem)
    view = ScheduleView.of(index, schedule)
    out = LnsOutcome(schedule, view.makespan, [(t0 - clock, view.makespan)])
    rng = random.Random(seed)
    target = None if bound is None else math.ceil(bound - 1e-9)
    search = _Search(index, view, out, rng, AdaptiveChooser(rng, tuple(kinds)), choose,
                     {k: max(MIN_SIZE, int(size)) for k in (*kinds, "custom")},
                     decoder.compile_problem(problem) if decoder.supported(problem) else None, clock, target)
    search._take(search._settled(schedule), None)
    _loop(search, engine or InlineEngine(), max(1, workers) if engine is not None else 1,
          t0 + float(time_limit), float(sub_time_limit))
    out.schedule, out.makespan = search.view.schedule, search.view.makespan
    out.seconds = time.perf_counter() - t0
    return out


def _loop(search: _Search, engine: Engine, workers: int, deadline: float, sub_limit: float) -> None:
    """Keep up to ``workers`` sub-models in flight until ``deadline``, the bound, or a stop."""
    out = search.out
    pending: dict[cf.Future[Any], tuple[Neighbourhood, SubProblem, float]] = {}

    def finish(done: set[cf.Future[Any]]) -> None:
        for fut in done:
            nb, sub, limit = pending.pop(fut)
            try:
                sol = fut.result()
            except Exception:  # a worker lost: a round without a result
                sol = SubSolution(status="ERROR")
            search.merge(nb, sub, sol, limit)

    while True:
        left = deadline - time.perf_counter()
        if search.bound is not None and search.view.makespan <= search.bound:
            out.stopped = "bound"
            break
        if progress.stop_requested():
            out.stopped = "stop"
            break
        if left < MIN_SUB_S:
            break
        bound_now, _ = engine.slots()
        slots = workers if bound_now is None else min(workers, bound_now)
        while len(pending) < slots and deadline - time.perf_counter() >= MIN_SUB_S:
            found = search.propose([(nb, sub) for nb, sub, _ in pending.values()])
            if found is None:
                break
            nb, sub = found
            limit = min(sub_limit, deadline - time.perf_counter())
            job = SubJob(sub, limit, search.rng.randrange(2**31 - 1))
            pending[engine.submit(solve_job, job)] = (nb, sub, limit)
        if not pending:
            break
        done, _ = cf.wait(pending, timeout=max(0.0, deadline - time.perf_counter()) + 1.0,
                          return_when=cf.FIRST_COMPLETED)
        finish(done)
    if pending:  # the last ones end by the deadline (their CP-SAT limit did)
        done, rest = cf.wait(pending, timeout=max(0.0, deadline - time.perf_counter()) + 0.5)
        finish(done)
        for fut in rest:
            fut.cancel()
            pending.pop(fut, None)


__all__ = ["DEFAULT_SIZE", "SUB_LIMIT_S", "Choose", "InlineEngine", "LnsOutcome", "improve"]
