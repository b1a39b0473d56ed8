"""The one event-driven list-scheduling core shared by the coalition heuristics.

Why one core: DBGM's RAND and GRP baselines and our priority rule differ only in which
(ready task, available team) pair they start next; time, precedence, team membership and
failures are handled here once. At each event time ``t`` (time 0, then every time a robot
becomes free or a task is released) the core offers a policy every pair where

* the task is not started, has been released by ``t`` (``release <= t``) and all its
  predecessors have finished by ``t``;
* the team is a minimal covering team (capabilities, payload, size) all of whose members
  are free at ``t`` and none of whom fails before the task would end (``t + duration <=
  failure time``), one of those :func:`~robosched.problems.coalition_offers.offer_search`
  offers among those robots: the policy's ``offer_k`` cheapest (default
  :data:`~robosched.problems.coalition_offers.OFFER_K`, more than a 10-robot instance's
  teams of 2, so every team there), plus with ``offer_around`` a team around each other
  free robot. No task's teams are listed: a search per (requirement, free robots), cached;
  after a pick, a task keeps the offered teams the pick left whole (still its cheapest
  among the robots left free) and is searched again only when none is left and its offer
  was not already every minimal team there.

The policy picks one pair, which starts at ``t`` and keeps every member busy for the whole
task, or waits (returns ``None``): nothing more starts at ``t``. Waiting makes the core
able to build every left-shifted schedule (a robot may stay idle beside a task it could
start), not only the non-delay ones. Failures are respected, not just checked: a task
that only teams with a failing member can do has a deadline (the last start before that
member fails); while such a task is ready and a team for it is free, the policy is
offered only such urgent pairs, so a failing robot is not spent on work that others can
do later; offering and picking repeat until no pair is left at ``t`` (or the policy
waits), then time advances to the next event.

A failure at time 0 is a failure (the robot does only zero-duration work). A ready task
that no team can still finish before a member fails is a dead end of the heuristic, not a
proof of infeasibility: the core then re-runs once offering only the urgent tasks with
the earliest deadline, and if that gets stuck too it says the heuristic got stuck
(``unknown``). Only an instance that
:func:`~robosched.analysis.coalition.explain_infeasible` proves infeasible is
reported ``infeasible``, with that reason.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from robosched.errors import InputError
from robosched.heuristics.common import TIME_LIMIT_MESSAGE, heuristic_result, infeasible_result, past
from robosched.problems import Assignment, CoalitionProblem, Schedule
from robosched.problems.coalition import CoalitionTask
from robosched.problems.coalition_offers import OFFER_K, offer_search
from robosched.problems.common import topological_order
from robosched.result import Result


@dataclass(frozen=True, slots=True)
class Option:
    """Start ``task`` with ``team`` now."""

    task: str
    team: tuple[str, ...]
    duration: int
    excess: int  # team payload - required payload
    payload: int  # team payload
    time: int = 0  # now: the event time at which it is offered


Policy = Callable[[list[Option]], Option | None]
"""Picks one of the offered options, or ``None`` to *wait*: start nothing more at this
event and let time advance to the next one (allowed only while some robot is busy or a
task is still to arrive, so that a next event exists). RAND, GRP and priority never wait; DBGM may, to keep a robot
free for a task it will be best at (see :mod:`robosched.learning.coalition.rollout`).
A stateful policy may define ``restart()``: the core calls it before each pass. It may set
``offer_k`` (teams offered per task by cost; 1 for a policy that only ever starts a task's
cheapest team, as GRP and priority) and ``offer_around`` (also a team around every free
robot, for a policy that may want any robot). A policy that first draws a task among those
having a team, then one of its teams (RAND), may define ``task_choice(ids)`` (sorted task
ids, returns one) and ``team_choice(options)`` (that task's options): without failures the
core then searches one team per ready task, as a witness that it has one, and offers the
teams of the drawn task only."""


@dataclass(frozen=True, slots=True)
class CoalitionOutcome:
    schedule: Schedule | None
    message: str = ""
    infeasible: bool = False  # proven (``explain_infeasible``), not a heuristic dead end
    timed_out: bool = False  # the deadline came before a complete schedule
    #: timed out: the rows started before the deadline (precedence-closed: a task starts only
    #: after its predecessors), for a caller that completes them another way (adaptation)
    partial: Schedule | None = None


#: Kept for callers that still list a task's teams (DBGM's state reads them): a task
#: with more minimal teams than this is served by a bounded search instead.
HEURISTIC_TEAMS = 2_000
#: The most teams such a bounded search returns for one task at one event.
OFFERED_TEAMS = 200


def task_teams(problem: CoalitionProblem, task: str) -> tuple[tuple[str, ...], ...] | None:
    """Every minimal team of ``task`` (``feasible_teams``) when it has at most
    :data:`HEURISTIC_TEAMS` of them, else ``None``. The core itself no longer lists teams
    (it asks :func:`~robosched.problems.coalition_offers.offer_search`)."""
    if not problem.few_teams(task, HEURISTIC_TEAMS):
        return None
    try:
        return problem.feasible_teams(task)
    except InputError:  # the quick search was cut short of a count above the exact models' limit
        return None


class _TimeUp(Exception):
    """The deadline passed while the core was building an offer."""


class _Teams:
    """The teams the core offers a task: among the robots free now that last until it
    would end, from :func:`~robosched.problems.coalition_offers.offer_search`, cached per
    (requirement, robots) so tasks with the same need share one search. Each task's teams
    come in size, then robot order (``combinations`` order, what a full list gave)."""

    def __init__(self, problem: CoalitionProblem, k: int, around: bool, deadline: float | None) -> None:
        self.problem, self.k, self.around, self.deadline = problem, k, around, deadline
        self.fail = [_failure_or_inf(problem, r.id) for r in problem.robots]
        self.any_failure = any(math.isfinite(f) for f in self.fail)
        self.everyone = (1 << len(self.fail)) - 1
        self.bit = {r.id: 1 << i for i, r in enumerate(problem.robots)}
        self.req = {t.id: problem._requirement(t.id) for t in problem.tasks}
        self._offers: dict[tuple[tuple[int, int], int], list[tuple[tuple[str, ...], int]]] = {}
        self._lasting: dict[float, int] = {}
        self._top: dict[tuple[int, int], float] = {}
        self._first: dict[tuple[tuple[int, int], int], int | None] = {}

    def lasting(self, until: float) -> int:
        """The robots (a bit mask by position) that do not fail before ``until``."""
        if not self.any_failure:
            return self.everyone
        mask = self._lasting.get(until)
        if mask is None:
            mask = self._lasting[until] = sum(1 << i for i, f in enumerate(self.fail) if f >= until)
        return mask

    def offered(self, task: CoalitionTask, free: int, now: int) -> tuple[list[tuple[tuple[str, ...], int]], bool]:
        """(team, summed payload) for ``task`` among the ``free`` robots lasting until it
        would end, and whether they are all its minimal teams there (fewer than ``k``, the
        search complete): then a subset of those robots holds exactly the teams inside it."""
        key = (self.req[task.id], free & self.lasting(now + task.duration))
        got = self._offers.get(key)
        if got is None:
            if past(self.deadline):
                raise _TimeUp
            pool = [r for i, r in enumerate(self.problem._robot_ids) if key[1] >> i & 1]
            offer = offer_search(self.problem, task.id, pool, k=self.k, around=self.around)
            pos = self.problem._robot_position
            teams = sorted(zip(offer.teams, offer.payloads, strict=True), key=lambda x: (len(x[0]), [pos[r] for r in x[0]]))
            got = self._offers[key] = (teams, offer.complete and len(teams) < self.k)
        return got

    def witness(self, task: CoalitionTask, free: int, now: int) -> int | None:
        """The bit mask of one team for ``task`` among the ``free`` robots lasting until it
        would end (the cheapest), ``None`` where the search found none; cached like :meth:`offered`."""
        key = (self.req[task.id], free & self.lasting(now + task.duration))
        if key not in self._first:
            if past(self.deadline):
                raise _TimeUp
            pool = [r for i, r in enumerate(self.problem._robot_ids) if key[1] >> i & 1]
            offer = offer_search(self.problem, task.id, pool, k=1, around=False)
            self._first[key] = self.mask(offer.teams[0]) if offer.teams else None
        return self._first[key]

    def top_fail(self, task: CoalitionTask) -> float:
        """The latest failure time ``f`` (inf: never) such that the robots lasting until
        ``f`` hold a team for ``task``: the earliest member failure of its best team. A
        search cut short counts as a team (it proves nothing), as does every task without failures."""
        req = self.req[task.id]
        if req not in self._top:
            self._top[req] = -math.inf
            for f in sorted(set(self.fail), reverse=True):
                pool = [r for i, r in enumerate(self.problem._robot_ids) if self.fail[i] >= f]
                offer = offer_search(self.problem, task.id, pool, k=1, around=False)
                if offer.teams or not offer.complete:
                    self._top[req] = f
                    break
        return self._top[req]

    def mask(self, robots: Iterable[str]) -> int:
        """The bit mask of ``robots`` (repeats allowed)."""
        out = 0
        for r in robots:
            out |= self.bit[r]
        return out


def _failure_or_inf(problem: CoalitionProblem, robot: str) -> float:
    """When ``robot`` fails, ``inf`` if never (a failure at time 0 is a failure)."""
    t = problem.failure_time(robot)
    return math.inf if t is None else t


def run(
    problem: CoalitionProblem, policy: Policy, name: str = "the heuristic", deadline: float | None = None
) -> CoalitionOutcome:
    """Schedule every task, asking ``policy`` to pick among the options at each event.

    An instance :func:`~robosched.analysis.coalition.explain_infeasible`
    proves infeasible gives ``infeasible=True`` and its reason. Otherwise, when the first
    pass gets stuck (a ready task that no team it can still choose can finish before a
    member fails), one more pass offers the policy only the urgent tasks with the
    earliest latest start (earliest deadline first); if that gets stuck too, the
    message says that ``name`` got stuck, not that the instance is infeasible.
    ``deadline`` (a :func:`time.perf_counter` value) is checked at every event, pick and
    team search: past it, no schedule and :data:`~robosched.heuristics.common.TIME_LIMIT_MESSAGE`,
    with the rows started so far as ``partial`` (a policy raising :class:`TimeoutError`
    inside a decision ends the pass the same way).
    """
    from robosched.analysis.coalition import explain_infeasible

    reason = explain_infeasible(problem)
    if reason is not None:
        return CoalitionOutcome(None, reason, infeasible=True)
    restart = getattr(policy, "restart", None)
    teams = _Teams(problem, getattr(policy, "offer_k", OFFER_K), getattr(policy, "offer_around", False), deadline)
    if restart is not None:
        restart()
    first = _guarded(problem, policy, teams, edf=False)
    if first.schedule is not None or first.timed_out:
        return first
    if restart is not None:
        restart()
    second = _guarded(problem, policy, teams, edf=True)
    if second.timed_out:
        return CoalitionOutcome(None, f"{TIME_LIMIT_MESSAGE} (the first pass got stuck: {first.message})",
                                timed_out=True, partial=second.partial)
    if second.schedule is not None:
        return CoalitionOutcome(
            second.schedule, f"{name}: first pass got stuck ({first.message}); re-ran with earliest-deadline urgency"
        )
    return CoalitionOutcome(None, f"{name} got stuck: {first.message}; the instance may still be feasible (try cpsat)")


def _guarded(problem: CoalitionProblem, policy: Policy, teams: _Teams, edf: bool) -> CoalitionOutcome:
    """One pass; past the deadline (the core's, or a policy's :class:`TimeoutError`) the
    timed-out outcome with the rows started so far."""
    run_ = _Pass(problem, policy, teams, edf)
    try:
        return _run(problem, run_)
    except (_TimeUp, TimeoutError):
        return CoalitionOutcome(None, TIME_LIMIT_MESSAGE, timed_out=True, partial=Schedule(assignments=tuple(run_.rows)))


def _run(problem: CoalitionProblem, run_: _Pass) -> CoalitionOutcome:
    """One pass of the core: events in time order until every task has started."""
    policy, teams = run_.policy, run_.teams
    rank = getattr(policy, "task_rank", None)
    lazy = rank is not None and not teams.any_failure
    drawn = hasattr(policy, "task_choice") and hasattr(policy, "team_choice") and not teams.any_failure
    t = 0
    while len(run_.finish) < len(problem.tasks):
        stuck = run_.lazy_event(t, rank) if lazy else run_.drawn_event(t) if drawn else run_.event(t)
        if stuck is not None:
            return stuck
        if len(run_.finish) == len(problem.tasks):
            break
        arrivals = (run_.release[tid] for tid in run_.release if tid not in run_.finish)
        future = [v for v in (*run_.free_at.values(), *run_.finish.values(), *arrivals) if v > t]
        if not future:
            left = [task.id for task in problem.tasks if task.id not in run_.finish]
            return CoalitionOutcome(None, f"no event left at time {t} but tasks {left[:10]} are not scheduled")
        t = min(future)
    return CoalitionOutcome(Schedule(assignments=tuple(run_.rows)))


@dataclass(slots=True)
class _Offered:
    """A task's options at one event, their robots' bit masks and union, and whether they
    were every minimal team among the robots free when offered."""

    options: list[Option]
    masks: list[int]
    union: int
    every: bool


class _Pass:
    """The state of one pass: which tasks have started, when each robot is free."""

    def __init__(self, problem: CoalitionProblem, policy: Policy, teams: _Teams, edf: bool) -> None:
        self.problem, self.policy, self.teams, self.edf = problem, policy, teams, edf
        self.preds: dict[str, set[str]] = {t.id: set() for t in problem.tasks}
        for a, b in problem.precedence:
            self.preds[b].add(a)
        self.free_at = dict.fromkeys(teams.bit, 0)
        self.finish: dict[str, int] = {}
        self.rows: list[Assignment] = []
        self.release = {task.id: task.release for task in problem.tasks}

    def ready(self, t: int) -> list[CoalitionTask]:
        """The tasks not started, released by ``t``, whose predecessors have all ended by ``t``."""
        finish, preds = self.finish, self.preds
        return [
            task for task in self.problem.tasks
            if task.id not in finish and self.release[task.id] <= t
            and all(p in finish and finish[p] <= t for p in preds[task.id])
        ]

    def free(self, t: int) -> int:
        return self.teams.everyone & ~self.teams.mask(r for r, v in self.free_at.items() if v > t)

    def options_of(self, task: CoalitionTask, free: int, now: int) -> list[Option]:
        return [Option(task.id, team, task.duration, load - task.payload, load, now)
                for team, load in self.teams.offered(task, free, now)[0]]

    def offer(self, task: CoalitionTask, free: int, now: int) -> _Offered:
        teams, every = self.teams.offered(task, free, now)
        options = [Option(task.id, team, task.duration, load - task.payload, load, now) for team, load in teams]
        masks = [self.teams.mask(o.team) for o in options]
        union = 0
        for m in masks:
            union |= m
        return _Offered(options, masks, union, every)

    def after_pick(self, per_task: dict[str, _Offered], ready: list[CoalitionTask], used: int, free: int,
                   t: int) -> None:
        """Drop the options that use a robot the pick took. What is left of a task's offer is
        still the cheapest of its teams among the free robots (a cheaper one would have been
        offered), so only an offer left empty is searched again, and not even that one when
        it held every team (no team is left then)."""
        for task in ready:
            got = per_task.get(task.id)
            if got is None or not got.union & used:
                continue
            keep = [i for i, m in enumerate(got.masks) if not m & used]
            if keep or got.every:
                masks = [got.masks[i] for i in keep]
                union = 0
                for m in masks:
                    union |= m
                per_task[task.id] = _Offered([got.options[i] for i in keep], masks, union, got.every)
            else:
                per_task[task.id] = self.offer(task, free, t)

    def start(self, pick: Option, t: int) -> None:
        end = t + pick.duration
        self.finish[pick.task] = end
        for r in pick.team:
            self.free_at[r] = end
        self.rows.append(Assignment(pick.task, pick.team, t, end))

    def waited(self, t: int) -> CoalitionOutcome | None:
        """``None`` where a later event exists (a robot becomes free or an unstarted task arrives)."""
        if any(v > t for v in self.free_at.values()) or any(
            self.release[tid] > t for tid in self.release if tid not in self.finish
        ):
            return None
        return CoalitionOutcome(
            None, f"the policy waited at time {t} with no robot busy and no task to arrive: no event would follow"
        )

    def dead_end(self, ready: list[CoalitionTask], t: int) -> CoalitionOutcome | None:
        """A ready task every team of which has a member failing before it could end."""
        if not self.teams.any_failure:
            return None
        for task in ready:
            if self.teams.top_fail(task) < t + task.duration:
                return CoalitionOutcome(
                    None,
                    f"no robot or subteam it can still choose can do task {task.id!r} (ready at {t}, duration "
                    f"{task.duration}): every team able to do it has a robot that fails before it could finish",
                )
        return None

    def urgent(self, ready: list[CoalitionTask], options: list[Option], t: int) -> list[Option]:
        """The options of tasks with a latest start (a member of each of their teams fails),
        with ``edf`` only those of the earliest; none without failures."""
        if not self.teams.any_failure:
            return []
        by_id = {task.id: task for task in ready}
        latest = {}
        for tid in {o.task for o in options}:  # once per ready task, not per option
            task = by_id[tid]
            top = self.teams.top_fail(task)
            latest[tid] = top - task.duration if top >= t + task.duration else -math.inf
        urgent = [o for o in options if latest[o.task] < math.inf]
        if self.edf and urgent:
            first = min(latest[o.task] for o in urgent)
            urgent = [o for o in urgent if latest[o.task] == first]
        return urgent

    def event(self, t: int) -> CoalitionOutcome | None:
        """Offer every ready task's teams and start the policy's picks until none is left or it waits."""
        teams = self.teams
        per_task: dict[str, _Offered] | None = None  # the options at t, kept from one pick to the next
        while True:
            if past(teams.deadline):
                raise _TimeUp
            if per_task is None:  # readiness is re-read after a zero-duration task: it ends at once
                ready = self.ready(t)
                stuck = self.dead_end(ready, t)
                if stuck is not None:
                    return stuck
                free = self.free(t)
                per_task = {task.id: self.offer(task, free, t) for task in ready}
            options = [o for task in ready if task.id in per_task for o in per_task[task.id].options]
            if not options:
                return None
            pick = self.policy(self.urgent(ready, options, t) or options)
            if pick is None:
                return self.waited(t)
            self.start(pick, t)
            if pick.duration > 0:  # nothing new is ready at t: drop the options the pick used up
                per_task.pop(pick.task, None)
                used = teams.mask(pick.team)
                free &= ~used
                self.after_pick(per_task, ready, used, free, t)
            else:
                per_task = None

    def drawn_event(self, t: int) -> CoalitionOutcome | None:
        """:meth:`event` for a policy that draws a task among those with a team, then one
        of its teams (``task_choice``, ``team_choice``; no failures, so nothing is urgent):
        each ready task keeps one team as a witness that it has one, searched again only
        after a pick took one of its robots, and only the drawn task's teams are offered."""
        policy: Any = self.policy
        ready: list[CoalitionTask] | None = None
        while True:
            if past(self.teams.deadline):
                raise _TimeUp
            if ready is None:  # readiness is re-read after a zero-duration task: it ends at once
                ready = self.ready(t)
                by_id = {task.id: task for task in ready}
                free = self.free(t)
                witness = {task.id: w for task in ready if (w := self.teams.witness(task, free, t)) is not None}
            if not witness:
                return None
            task = by_id[policy.task_choice(sorted(witness))]
            options = self.options_of(task, free, t)
            if not options:  # a search stopped at its bound without a team: not on offer now
                del witness[task.id]
                continue
            pick = policy.team_choice(options)
            if pick is None:
                return self.waited(t)
            self.start(pick, t)
            del witness[pick.task]
            if pick.duration > 0:
                used = self.teams.mask(pick.team)
                free &= ~used
                for tid in [tid for tid, w in witness.items() if w & used]:
                    w = self.teams.witness(by_id[tid], free, t)
                    if w is None:
                        del witness[tid]
                    else:
                        witness[tid] = w
            else:
                ready = None

    def lazy_event(self, t: int, rank: Callable[[str], Any]) -> CoalitionOutcome | None:
        """:meth:`event` for a policy that starts the cheapest team of the best-ranked task
        having one (``task_rank``; no failures, so nothing is urgent): tasks are offered in
        rank order and the first with a team is the policy's only choice, so no other
        task's teams are searched. A task with no team stays without one until the event
        ends (robots only become busy within it)."""
        dead: set[str] = set()
        order: list[CoalitionTask] | None = None
        while True:
            if past(self.teams.deadline):
                raise _TimeUp
            if order is None:
                order = sorted(self.ready(t), key=lambda task: rank(task.id))
                free = self.free(t)
            options: list[Option] = []
            for task in order:
                if task.id in self.finish or task.id in dead:
                    continue
                options = self.options_of(task, free, t)
                if options:
                    break
                dead.add(task.id)
            if not options:
                return None
            pick = self.policy(options)
            if pick is None:
                return self.waited(t)
            self.start(pick, t)
            if pick.duration > 0:
                free &= ~self.teams.mask(pick.team)
            else:
                order = None


def outcome_result(
    problem: CoalitionProblem, method: str, out: CoalitionOutcome, started: float, metrics: dict | None = None
) -> Result:
    """The Result for ``out``: ``infeasible`` with the reason where that is proven, else
    :func:`~robosched.heuristics.common.heuristic_result` (feasible, or unknown when stuck)."""
    if out.infeasible:
        return infeasible_result(problem, method, started, out.message, metrics)
    return heuristic_result(problem, method, out.schedule, started, message=out.message, metrics=metrics)


def critical_tail(problem: CoalitionProblem) -> dict[str, int]:
    """A task's duration plus the longest chain of successors' durations (longest path first)."""
    succ: dict[str, list[str]] = {t.id: [] for t in problem.tasks}
    for a, b in problem.precedence:
        succ[a].append(b)
    order = topological_order([t.id for t in problem.tasks], problem.precedence)
    tail: dict[str, int] = {}
    for tid in reversed(order):
        tail[tid] = problem.task(tid).duration + max((tail[s] for s in succ[tid]), default=0)
    return tail
