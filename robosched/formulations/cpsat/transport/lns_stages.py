"""CP-SAT's LNS neighbourhoods on one worker for large transport instances: a staged solve.

Why: with one worker CP-SAT runs a single tree search, which improves a large job shop
a few units at a time (Taillard ta61, 50x20, 120 s: 3411 -> 3235), and a complete hint
only pins that search near it (from the hop policy's 3265 it barely moved). CP-SAT's
``interleave_search`` runs its LNS neighbourhoods on that one worker too, and with them
alone, from a complete schedule, the same 120 s end at 2954 (best known 2868); see
docs/studies/transport-taillard.md (cold) and docs/studies/transport-hopnet.md (from the
hop policy's schedule). As in the temporal model
(:func:`robosched.formulations.cpsat.temporal.first_then_lns`), LNS needs a schedule to
start from, so the solve runs in stages on the one model:

1. cold only: the tree search to its first schedule (``stop_after_first_solution``);
2. the LNS neighbourhoods alone (every full-problem subsolver ignored) from the complete
   hint (the caller's warm start, or stage 1's schedule), for :data:`LNS_SHARE` of what is left;
3. rounds of the interleaved search (neighbourhoods and tree searches in turn, so the
   bound can still rise and prove), each hinted with the incumbent and the makespan capped
   at it: with one worker CP-SAT's interleaved search may end early without a proof.

Only where it pays and was measured (:func:`lns_pays`): from :data:`LNS_FROM_OPERATIONS`
operations, one worker, a limit of :data:`LNS_MIN_LIMIT_S` or more, no search parameter
of the caller's. Robot cells of that size are left out: their model is dominated by the
robot routes and was not measured this way.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

from robosched import progress
from robosched.formulations.cpsat.stage_join import join_stage
from robosched.formulations.cpsat.subsolvers import lns_alone_options
from robosched.formulations.cpsat.transport.solution import add_hint
from robosched.formulations.cpsat.transport.solving import solve_model
from robosched.formulations.cpsat.transport.variables import TransportCpModel
from robosched.problems.schedule import Schedule
from robosched.problems.transport import TransportProblem
from robosched.result import Result, Status
from robosched.settings import SolveSettings
from robosched.threads import resolve_threads

#: from this many operations (Taillard 20x20 and up). At 60 s, one worker: 20x15 (300
#: operations) even (ta11 1396 against 1404, ta12 1421 against 1420), 20x20 1.3-2.7%
#: lower, 30x15 5.4-5.7% lower, and more from 30x20 up; 15x15 keeps the tree search, which
#: proves its optima
LNS_FROM_OPERATIONS = 400
#: the shortest limit the stages are used with
LNS_MIN_LIMIT_S = 10.0
#: the part of the time left after the first schedule in which the neighbourhoods run alone
LNS_SHARE = 0.8
#: at most this many interleaved rounds after the neighbourhoods alone
MAX_ROUNDS = 4
#: the parameters by which a caller chooses the search: then the stages stay out of it
CHOSEN = frozenset({"interleave_search", "stop_after_first_solution", "num_workers", "num_search_workers",
                    "subsolvers", "ignore_subsolvers", "extra_subsolvers"})


def lns_pays(problem: TransportProblem, threads: int | None, options: dict[str, Any], time_limit: float) -> bool:
    """Whether ``problem`` is solved in stages (see the module): a robot-free shop of at
    least :data:`LNS_FROM_OPERATIONS` operations, one worker, a limit of at least
    :data:`LNS_MIN_LIMIT_S`, and no search parameter among ``options``."""
    n_ops = sum(len(job.operations) for job in problem.jobs)
    return (not problem.has_transport and n_ops >= LNS_FROM_OPERATIONS and resolve_threads(threads) == 1
            and time_limit >= LNS_MIN_LIMIT_S and not CHOSEN & set(options))


def staged_solve(cm: TransportCpModel, settings: SolveSettings, *, lower_bound: int | None, hint: Schedule | None,
                 options: dict[str, Any]) -> Result:
    """The stages of the module on ``cm`` within ``settings``' limit; ``hint``: the complete
    valid schedule the model is hinted with (``None``: cold, stage 1 first). The result
    joins the stages: the best schedule, the highest bound, one trace on the first
    stage's clock, ``metrics["cpsat_search"]`` the stages that ran."""
    t_first = time.perf_counter()
    stages: list[str] = []
    best: Result | None = None
    if hint is None:
        best = solve_model(cm, settings.rest(0.01), lower_bound=lower_bound,
                           **{**options, "stop_after_first_solution": True})
        stages.append("first solution")
        if best.schedule is None or best.status is not Status.FEASIBLE or progress.stop_requested():
            return _with_stages(best, stages)
        hint = best.schedule
    incumbent = hint
    rounds = 0
    while rounds <= MAX_ROUNDS:
        left = settings.left()
        if left < 1.0 or progress.stop_requested():  # Ctrl-C or SIGTERM: no further stage
            break
        alone = rounds == 0
        add_hint(cm, incumbent)
        if best is not None and best.objective is not None:
            cm.model.add(cm.makespan <= round(best.objective))
            cm.keep_as_built()  # robosched's own cap, not a user's row
        extra = {**lns_alone_options(), "interleave_search": True} if alone else {"interleave_search": True}
        t_round = time.perf_counter()
        got = solve_model(cm, settings.stage(LNS_SHARE * left if alone else left), lower_bound=lower_bound,
                          **{**options, **extra})
        rounds += 1
        kind = "LNS alone" if alone else "interleaved"
        if not stages or stages[-1] != kind:
            stages.append(kind)
        best = join_stage(best, got, t_round - t_first)
        if best.status is Status.OPTIMAL or best.status is Status.INFEASIBLE:
            break
        if best.schedule is not None:
            incumbent = best.schedule
    assert best is not None
    return _with_stages(best, stages)


def _with_stages(res: Result, stages: list[str]) -> Result:
    return replace(res, metrics={**dict(res.metrics), "cpsat_search": ", then ".join(stages)})


__all__ = ["LNS_FROM_OPERATIONS", "LNS_MIN_LIMIT_S", "LNS_SHARE", "lns_pays", "staged_solve"]
