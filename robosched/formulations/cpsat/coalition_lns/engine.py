"""The anytime loop of the coalition decomposition: propose a neighbourhood, re-optimise
it by a CP-SAT sub-model, keep the result when it validates and is not worse.

Before the loop, once, where the objective prices resource cost: the forward-backward
serial schedules of :mod:`.construct` (each task on the offered team that adds least to
the objective), each kept when its key is not worse (the first pass at once, so the
trace has it before the other rounds), within :data:`SERIAL_SHARE` of the limit. Why
first: small neighbourhoods cannot trade the many teams a list schedule took for cheaper
ones, and on the fleet presets these passes are most of the gain. Why
not for the makespan alone: on offered teams a serial pass waits for a few team
combinations where a list scheduler takes whichever robots are free, and comes out worse
than the start at 100 robots. Above :data:`SERIAL_FULL_TASKS` tasks the passes read a
lean offer (:data:`SERIAL_LEAN_K` cheapest teams, none around the other robots): the full
one's search alone would take a large share of the limit at 200 robots.

Why a loop over sub-models: see :mod:`.submodel`. The incumbent's key is the instance's
own objective as an integer, then the sum of ends (:class:`.view.Incumbent`): a
neighbourhood that cannot lower the objective still makes room by ending its tasks
earlier. After each accepted round every task is moved to its earliest start for the
same teams and robot orders
(:func:`~robosched.analysis.coalition.left_shift`), which only lowers the key. Each
kind's size adapts: a sub-model CP-SAT closes in under a quarter of its time grows, one
it cannot close shrinks.
"""

from __future__ import annotations

import math
import random
import time
from dataclasses import dataclass, field

from robosched import progress
from robosched.analysis.coalition import left_shift
from robosched.errors import InputError
from robosched.formulations.cpsat.coalition_lns.construct import improve_serial, serial
from robosched.formulations.cpsat.coalition_lns.neighbourhoods import KINDS, PROPOSERS, Cheapest, Neighbourhood
from robosched.formulations.cpsat.coalition_lns.submodel import SubSolution, solve_neighbourhood
from robosched.formulations.cpsat.coalition_lns.teams import Offers
from robosched.formulations.cpsat.coalition_lns.view import CoalitionIndex, Incumbent
from robosched.formulations.cpsat.temporal_lns.neighbourhoods import AdaptiveChooser
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.schedule import Schedule
from robosched.validate import validate

#: a neighbourhood's first size (tasks), its limits, and CP-SAT's seconds per sub-model
DEFAULT_SIZE = 24
MIN_SIZE = 4
MAX_SIZE = 300
SUB_LIMIT_S = 0.5
#: no sub-model is started with less time than this left
MIN_SUB_S = 0.05
#: the most of the limit the serial passes take, the largest instance (tasks) on the
#: search's own offers, and the cheapest teams of the lean offer above it
SERIAL_SHARE = 0.3
SERIAL_FULL_TASKS = 600
SERIAL_LEAN_K = 8
#: what an outcome scores for its kind: a lower objective, earlier ends only, nothing
SCORE_BETTER, SCORE_ENDS = 1.0, 0.3


@dataclass
class LnsOutcome:
    """The best schedule, its objective, the trace of lower objectives ((seconds on the
    caller's clock, objective), the start first) and the search's counters."""

    schedule: Schedule
    objective: float
    trace: list[tuple[float, float]] = field(default_factory=list)
    rounds: int = 0
    accepted: int = 0
    improved: int = 0
    closed: int = 0
    by_kind: dict[str, list[int]] = field(default_factory=dict)  # kind -> [rounds, accepted, improved]
    stopped: str = "time"  # "time", "bound" or "stop"
    seconds: float = 0.0
    teams_offered: int = 0


@dataclass
class _Search:
    inc: Incumbent
    out: LnsOutcome
    rng: random.Random
    chooser: AdaptiveChooser
    sizes: dict[str, int]
    cheap: Cheapest
    clock: float
    target: int | None  # the bound as the integer objective: the search stops there

    def round(self, sub_limit: float) -> None:
        kind = self.chooser.pick()
        nb = PROPOSERS[kind](self.inc, self.sizes[kind], self.rng, self.cheap)
        if not nb.tasks:
            self.chooser.reward(kind, 0.0)
            return
        sol = solve_neighbourhood(self.inc, nb, self.cheap.offers, sub_limit, self.rng.randrange(2**31 - 1))
        self.merge(nb, sol, sub_limit)

    def merge(self, nb: Neighbourhood, sol: SubSolution, limit: float) -> None:
        """Apply ``sol`` if the whole schedule validates and its key is not above the incumbent's."""
        out = self.out
        out.rounds += 1
        out.closed += sol.optimal
        out.teams_offered += sol.teams_offered
        stats = out.by_kind.setdefault(nb.kind, [0, 0, 0])
        stats[0] += 1
        if sol.optimal and sol.seconds < 0.25 * limit:
            self.sizes[nb.kind] = min(MAX_SIZE, math.ceil(self.sizes[nb.kind] * 1.1))
        elif not sol.optimal:
            self.sizes[nb.kind] = max(MIN_SIZE, math.floor(self.sizes[nb.kind] * 0.9))
        score = 0.0
        changed = {t for t in sol.teams
                   if sol.teams[t] != self.inc.teams[t] or sol.starts[t] != self.inc.starts[t]}
        if changed:
            before = self.inc.key
            teams = {**self.inc.teams, **sol.teams}
            starts = {**self.inc.starts, **sol.starts}
            if self.take(teams, starts):
                stats[1] += 1
                if self.inc.main < before[0]:
                    stats[2] += 1
                    score = SCORE_BETTER
                elif self.inc.key < before:
                    score = SCORE_ENDS
        self.chooser.reward(nb.kind, score)

    def take(self, teams: dict[str, tuple[str, ...]], starts: dict[str, int]) -> bool:
        """Make (teams, starts), left-shifted, the incumbent if valid and not worse."""
        index = self.inc.index
        shifted = left_shift(index.problem, teams, {t: float(s) for t, s in starts.items()})
        for cand_starts in (shifted, starts):
            cand = Incumbent.of(index, teams, cand_starts)
            if cand.key > self.inc.key:
                continue
            if validate(index.problem, cand.schedule()):
                continue
            improved = cand.main < self.inc.main
            self.inc = cand
            self.out.accepted += 1
            if improved:
                self.out.improved += 1
                elapsed = time.perf_counter() - self.clock
                self.out.trace.append((elapsed, cand.objective))
                bound = None if self.target is None else self.target / index.scale.divisor
                progress.emit(progress.Progress(elapsed, cand.objective, bound, "cpsat-lns"))
            return True
        return False


def improve(
    problem: CoalitionProblem,
    schedule: Schedule,
    *,
    time_limit: float,
    seed: int = 0,
    bound: float | None = None,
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
        The coalition instance and a schedule the validator accepts.
    time_limit
        Seconds for the search; no sub-model is started past it, and each one's CP-SAT
        limit ends by it.
    seed
        Seeds the neighbourhood draws and each sub-model's CP-SAT.
    bound
        A proven lower bound on the objective: the search stops when it reaches it.
    size, sub_time_limit
        The neighbourhoods' first size in tasks, and CP-SAT's seconds per sub-model.
    kinds
        The neighbourhood kinds drawn from (:data:`.neighbourhoods.KINDS`).
    started
        The :func:`time.perf_counter` value the trace counts from (default: now).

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
    index = CoalitionIndex.of(problem)
    inc = Incumbent.from_schedule(index, schedule)
    out = LnsOutcome(schedule, inc.objective, [(t0 - clock, inc.objective)])
    rng = random.Random(seed)
    target = None if bound is None else math.ceil(bound * index.scale.divisor - 1e-6)
    search = _Search(inc, out, rng, AdaptiveChooser(rng, tuple(kinds)), dict.fromkeys(kinds, max(MIN_SIZE, size)),
                     Cheapest(Offers(problem)), clock, target)
    search.take(inc.teams, inc.starts)
    deadline = t0 + float(time_limit)
    if index.scale.rc:  # the objective's own greedy, once (module docstring)
        offers = (search.cheap.offers if len(problem.tasks) <= SERIAL_FULL_TASKS
                  else Offers(problem, k=SERIAL_LEAN_K, around=False))
        until = min(deadline, t0 + SERIAL_SHARE * float(time_limit))
        before = search.inc.main
        first = serial(search.inc, offers, until)  # kept at once, so the trace has it before the rounds
        taken = first is not None and search.take(*first)
        listed = None if first is None else improve_serial(inc, offers, until, first=first)
        taken = (listed is not None and listed is not first and search.take(*listed)) or taken
        out.by_kind["serial"] = [1, int(taken), int(search.inc.main < before)]
    while True:
        if search.target is not None and search.inc.main <= search.target:
            out.stopped = "bound"
            break
        if progress.stop_requested():
            out.stopped = "stop"
            break
        left = deadline - time.perf_counter()
        if left < MIN_SUB_S:
            break
        search.round(min(float(sub_time_limit), left))
    out.schedule, out.objective = search.inc.schedule(), search.inc.objective
    out.seconds = time.perf_counter() - t0
    return out


__all__ = ["DEFAULT_SIZE", "KINDS", "SUB_LIMIT_S", "LnsOutcome", "improve"]
