"""Method ``dispatch+lns``: the learned dispatcher's schedule as the start of the CP-SAT
neighbourhood search (``cpsat-lns``), optionally with the dispatcher's regrets steering
which neighbourhoods it re-optimises (:mod:`.steer`).

Why: at warehouse sizes the dispatcher's greedy rollout gives a better first schedule in a
few seconds than the list rules (see docs/studies/temporal-dispatch.md), and the search
only ever improves what it starts from. The decisions the policy was least sure of are
where the search may look first (``-O steer=true``; off by default: on ``t1k-r50`` and
``t2k-r100`` at 60 s it did not lower the primal integral against the same start with the
engine's own adaptive choice, see docs/studies/temporal-lns-learned.md). Where the dispatcher has no schedule (a
dead end, or its share of the limit ran out), the search starts from ``priority`` as
``cpsat-lns`` does, unsteered, and the message says so.

The result is ``cpsat-lns``'s: validated, never worse than its start, the bound of
:func:`robosched.analysis.temporal_bounds.makespan_lower_bound`, the trace on this
method's clock (the dispatcher's point first).

The search's modules (CP-SAT, scipy's LP for the bound) are imported after the
dispatcher's rollout, not with this module: the method's clock starts before its
module's import, and in a fresh process their import takes about as long as the rollout
at 1,000 tasks, so the dispatcher's schedule comes that much sooner.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

from robosched.docstrings import shared
from robosched.errors import InputError, closest
from robosched.learning.temporal import dispatch_policy
from robosched.problems.temporal import TemporalProblem
from robosched.result import Result, TracePoint
from robosched.settings import SolveSettings

METHOD = "dispatch+lns"
#: the most of the limit the dispatcher may take (its greedy rollout takes a few seconds at 2,000 tasks)
DISPATCH_SHARE = 0.5
FALLBACK_START = "priority"
_LNS_OPTIONS = ("workers", "cluster", "neighbourhood_size", "sub_time_limit")


# registered in robosched.methods; the call is robosched.methods.registry.Method
@shared(note="one thread for the dispatcher; ``seed`` seeds the search and its steering")
def solve(
    problem: TemporalProblem,
    settings: SolveSettings,
    *,
    steer: bool = False,
    dispatch_share: float = DISPATCH_SHARE,
    **options: Any,
) -> Result:
    """The ``dispatch`` method's greedy schedule, then ``cpsat-lns``'s search from it.

    {method}
    steer
        Whether the dispatcher's regrets propose neighbourhoods (:class:`.steer.DoubtChooser`);
        ``False`` (default): the engine's own choice from the same start.
    dispatch_share
        The most of the limit the dispatcher may take.
    **options
        Each stage's own: ``checkpoint`` of the dispatcher (default: the shipped one);
        ``workers``, ``cluster``, ``neighbourhood_size``, ``sub_time_limit`` of ``cpsat-lns``.

    Returns
    -------
    Result
        ``cpsat-lns``'s result under this method's name; ``metrics.start`` says which
        start ran (``dispatch``, or ``priority`` where the dispatcher had none) and
        ``metrics.steered`` how many neighbourhoods the dispatcher proposed.
    """
    _check(problem, steer, dispatch_share, options)
    checkpoint = options.pop("checkpoint", None)
    first, roll = dispatch_policy.best_rollout(problem, replace(settings, time_limit=dispatch_share
                                                                * float(settings.time_limit)),
                                               checkpoint=checkpoint, method=METHOD)
    from robosched import seeded_lns  # after the rollout: see the module docstring
    from robosched.learning.temporal.pipelines.steer import DoubtChooser, doubts

    if roll is None or first.schedule is None:
        res = seeded_lns.solve(problem, settings, start=FALLBACK_START, **options)
        note = f"the dispatcher gave no schedule ({first.message or first.status}); the search started from " \
               f"{FALLBACK_START}"
        return replace(res, method=METHOD, message="; ".join(x for x in (note, res.message) if x),
                       metrics={**dict(res.metrics), "steered": 0, "steer": False})
    chooser = None
    if steer:
        chooser = DoubtChooser(doubts(problem, ((d.task, d.regret) for d in roll.decisions)))
    res = seeded_lns.solve(problem, replace(settings, warm_start=first.schedule), choose=chooser, **options)
    trace = list(res.trace)
    if trace and trace[0].stage == "start:warm_start":
        at = first.trace[0].time if first.trace else trace[0].time
        trace[0] = TracePoint(at, trace[0].objective, trace[0].bound, "start:dispatch")
    metrics = {**dict(res.metrics), "start": "dispatch", "dispatch_s": first.runtime_s,
               "rollout_s": first.metrics.get("rollout_s"), "steer": steer,
               "steered": 0 if chooser is None else chooser.steered}
    return replace(res, method=METHOD, trace=tuple(trace), metrics=metrics)


def _check(problem: Any, steer: Any, share: Any, options: dict[str, Any]) -> None:
    if not isinstance(problem, TemporalProblem):
        raise InputError("kind", "the dispatch+lns method schedules temporal problems only")
    if not isinstance(steer, bool):
        raise InputError("steer", f"must be true or false, got {steer!r}")
    if isinstance(share, bool) or not isinstance(share, int | float) or not 0 < share <= 1:
        raise InputError("dispatch_share", f"must be a number in (0, 1], got {share!r}")
    unknown = sorted(set(options) - {*_LNS_OPTIONS, "checkpoint"})
    if unknown:
        names = (*_LNS_OPTIONS, "checkpoint", "steer", "dispatch_share")
        raise InputError("options", f"unknown dispatch+lns option(s): {', '.join(unknown)}{closest(unknown[0], names)}")


__all__ = ["METHOD", "solve"]
