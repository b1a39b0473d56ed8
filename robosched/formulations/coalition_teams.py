"""The team choices of the full coalition models (CP-SAT and MILP): every minimal team
where they can be listed, else a restricted set from the lazy generator.

Why one decision for both backends: a model with every minimal team as a choice proves
optimality and infeasibility; one with a restricted set proves neither, so both models
must agree on when they are restricted and say so. The rule:

* a task whose requirement has at most :data:`SCREEN_TEAMS` minimal teams
  (:meth:`~robosched.problems.coalition.CoalitionProblem.few_teams`, a bounded search) is
  listed in full, as before;
* the others are listed in full too (:meth:`feasible_teams`) unless the model would then
  hold more than :data:`MAX_MODEL_TEAMS` team choices even at :data:`SCREEN_TEAMS` each
  (it could not be built in any useful time), or one of them has more minimal teams than
  the exact models list (:data:`~robosched.problems.coalition_teams.MAX_TEAMS_PER_TASK`);
* then every task gets the teams :func:`~robosched.problems.coalition_offers.offer_teams`
  offers among the robots that last until its earliest finish: the :data:`RESTRICTED_K`
  cheapest and one around each robot that none of them uses, so every robot that can take
  part appears in some choice.

Where every task is listed in full the models are exactly as before. A restricted model
claims ``optimal`` only where its schedule meets a valid bound over all teams
(:func:`robosched.analysis.coalition_bounds.objective_lower_bound`), and never
``infeasible``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from robosched.analysis.coalition import earliest_starts, failure_times
from robosched.errors import InputError
from robosched.formulations.deadline import Deadline
from robosched.problems.coalition import CoalitionProblem
from robosched.problems.coalition_offers import offer_teams
from robosched.result import Result, Status

Team = tuple[str, ...]
#: a requirement with more minimal teams than this is "large" (the screen's search bound)
SCREEN_TEAMS = 2_000
#: the most team choices a full model lists before it is restricted
MAX_MODEL_TEAMS = 1_000_000
#: the cheapest teams offered per task in a restricted model (teams around the other robots come on top)
RESTRICTED_K = 16


@dataclass(frozen=True)
class ModelTeams:
    """The team choices per task; ``restricted``: not every minimal team is among them
    (``reason`` says why)."""

    teams: dict[str, tuple[Team, ...]]
    restricted: bool = False
    reason: str = ""


def model_teams(problem: CoalitionProblem, deadline: Deadline | None = None) -> ModelTeams:
    """The team choices of the full models for ``problem`` (see the module docstring)."""
    dl = deadline or Deadline(None)
    large: list[str] = []
    listed = 0
    for t in problem.tasks:
        dl.check()
        if problem.few_teams(t.id, SCREEN_TEAMS):
            listed += len(problem.feasible_teams(t.id))
        else:
            large.append(t.id)
    if listed + SCREEN_TEAMS * len(large) > MAX_MODEL_TEAMS:
        return _restricted(problem, dl, f"{len(large)} tasks have more than {SCREEN_TEAMS} minimal teams each, "
                           f"more than {MAX_MODEL_TEAMS} team choices in all")
    for tid in large:
        dl.check()
        if problem.many_teams(tid):
            return _restricted(problem, dl, f"task {tid!r} has more minimal teams than the exact models list")
    try:
        return ModelTeams({t.id: problem.feasible_teams(t.id) for t in problem.tasks})
    except InputError as exc:  # a search past its node bound: not listable
        return _restricted(problem, dl, str(exc))


def _restricted(problem: CoalitionProblem, dl: Deadline, reason: str) -> ModelTeams:
    """Offered teams for every task, among the robots lasting until its earliest finish."""
    est = earliest_starts(problem)
    fail = failure_times(problem)
    robots = [r.id for r in problem.robots]
    cache: dict[tuple[tuple[int, int], tuple[str, ...]], tuple[Team, ...]] = {}
    teams: dict[str, tuple[Team, ...]] = {}
    for t in problem.tasks:
        dl.check()
        finish = est[t.id] + t.duration
        lasting = tuple(r for r in robots if fail.get(r, finish) >= finish)
        key = (problem._requirement(t.id), lasting if fail else ())
        if key not in cache:
            cache[key] = tuple(offer_teams(problem, t.id, lasting, k=RESTRICTED_K, around=True))
        teams[t.id] = cache[key]
    return ModelTeams(teams, True, "restricted team sets from offer_teams (" + reason + ")")




def valid_bound(problem: CoalitionProblem, time_limit: float) -> float:
    """A lower bound on the optimum over all teams (the restricted models' only bound)."""
    from robosched.analysis.coalition_bounds import objective_lower_bound

    return objective_lower_bound(problem, time_limit=max(0.05, time_limit)).value


def restricted_result(result: Result, bound: float | None, reason: str) -> Result:
    """``result`` of a restricted model, with only the claims a restricted model can make:
    its solver's bound and infeasibility hold for the restricted teams alone, so the bound
    is ``bound`` (valid over all teams; none for a custom objective), ``optimal`` only
    where the objective meets it, ``infeasible`` becomes ``unknown``."""
    from robosched.contract import proves_optimal

    custom = result.metrics.get("objective_source") == "custom"
    bound = None if custom else bound
    notes = [result.message, reason]
    status, schedule, objective = result.status, result.schedule, result.objective
    if status is Status.INFEASIBLE:
        status, schedule, objective = Status.UNKNOWN, None, None
        notes.append("no schedule exists among the restricted team sets, which proves nothing about all teams")
    elif status.has_schedule:
        met = proves_optimal(replace(result, bound=bound))
        if status is Status.OPTIMAL and not met:
            notes.append("optimal among the restricted team sets only")
        status = Status.OPTIMAL if met else Status.FEASIBLE
    trace = tuple(replace(p, bound=bound) for p in result.trace)
    metrics = {**dict(result.metrics), "restricted_teams": True}
    return replace(result, status=status, schedule=schedule, objective=objective, bound=bound, trace=trace,
                   metrics=metrics, message="; ".join(x for x in notes if x))


__all__ = [
    "MAX_MODEL_TEAMS", "RESTRICTED_K", "SCREEN_TEAMS", "ModelTeams", "model_teams", "restricted_result", "valid_bound",
]
