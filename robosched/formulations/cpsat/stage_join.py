"""One solve made of several CP-SAT stages on the same model: how a stage joins the rest.

Why a module of its own: the temporal model's LNS rounds
(:mod:`robosched.formulations.cpsat.temporal`) and the transport model's LNS stages
(:mod:`robosched.formulations.cpsat.transport.lns_stages`) both run CP-SAT again on one
model, hinted with the incumbent and the makespan capped at it, and report one result.
The rule for that result is the same for both, so it is written once.
"""

from __future__ import annotations

from dataclasses import replace

from robosched.result import Result, Status


def join_stage(so_far: Result | None, stage: Result, offset: float) -> Result:
    """``stage`` (started ``offset`` s after the first stage) joined to the stages ``so_far``:
    the better schedule, the highest bound, one trace on the first stage's clock, and
    ``optimal`` only where the bound meets the objective (then, if the earlier schedule
    stands, with the proving stage's message). A stage with no schedule leaves the status
    of what is kept, so a joined result never claims a schedule it does not hold."""
    shifted = tuple(replace(p, time=p.time + offset) for p in stage.trace)
    if so_far is None:
        return replace(stage, trace=shifted)
    better = stage.schedule is not None and stage.objective is not None and (
        so_far.objective is None or stage.objective < so_far.objective)
    chosen = stage if better else so_far
    bounds = [b for b in (so_far.bound, stage.bound) if b is not None]
    bound = max(bounds) if bounds else None
    status = chosen.status
    if bound is not None and chosen.objective is not None and bound >= chosen.objective - 1e-9:
        status = Status.OPTIMAL
    if status is Status.OPTIMAL and chosen is so_far:
        chosen = replace(so_far, message=stage.message)
    return replace(chosen, status=status, bound=bound, trace=(*so_far.trace, *shifted))


__all__ = ["join_stage"]
