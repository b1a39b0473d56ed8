"""Method ``hopnet+cpsat``: the hop policy's schedule at once, then CP-SAT hinted with it.

Like ``dqn+cpsat`` (:mod:`.pipelines`): the policy answers first; CP-SAT (the transport
model, its instance bound included) starts from that incumbent with what is left of the
limit, and the policy's schedule stands unless CP-SAT beats it. Buffers: CP-SAT's default
model has no buffer visits, so a policy schedule that parks jobs in buffers cannot be its
hint as it is. By default (``buffers="hint"``) the model then offers exactly the buffer
visits the policy's schedule makes (cpsat's ``hint_visits``: one optional visit per park,
so the model holds the complete hint at little more than the buffer-free model's size,
rather than hinting a buffer-free schedule that is much worse). ``-O buffers=false``: the
policy rolls out once more in the cell planned without its buffers and that schedule is
the hint (the default model); ``-O buffers=true``: every buffer visit in the model and the
policy's own schedule as the hint. ``metrics["hint"]`` says which. Option ``samples``: the policy's
sampled rollouts before CP-SAT (see :mod:`.hop_policy`). On a large robot-free shop on one
worker, CP-SAT runs its LNS neighbourhoods from the policy's schedule
(:mod:`robosched.formulations.cpsat.transport.lns_stages`), as cold ``cpsat`` does from its
own first schedule: a hint alone only pins CP-SAT's single tree search near it.
"""

from __future__ import annotations

import os
import time
from typing import Any

from robosched.formulations.cpsat import transport as cpsat
from robosched.learning import handoff
from robosched.learning.transport import hop_policy
from robosched.learning.transport.pipelines import uses_buffers
from robosched.problems import TransportProblem
from robosched.result import Result
from robosched.settings import SolveSettings

METHOD = "hopnet+cpsat"


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TransportProblem,
    settings: SolveSettings,
    *,
    checkpoint: str | os.PathLike[str] | None = None,
    samples: int = 0,
    **options: Any,
) -> Result:
    """The policy (options ``checkpoint``, ``samples``), then CP-SAT (the other options
    go to the cpsat method) with what is left of the limit."""
    t0 = settings.started
    first = hop_policy.solve(problem, settings.stage(settings.time_limit), checkpoint=checkpoint, samples=samples)
    first_time = time.perf_counter() - t0
    hint = first.schedule if first.schedule is not None else settings.warm_start
    note = "hopnet" if first.schedule is not None else "warm_start" if settings.warm_start is not None else "none"
    buffers = options.pop("buffers", "hint")
    if buffers not in ("hint", True, False, "true", "false"):
        from robosched.errors import InputError

        raise InputError("buffers", f"must be hint, true or false, got {buffers!r}")
    buffers = {"true": True, "false": False}.get(buffers, buffers)  # type: ignore[call-overload]
    if buffers == "hint":  # the model holds the policy's own buffer visits, and only those
        buffered = hint is not None and uses_buffers(problem, hint)
        buffers = buffered
        options.setdefault("hint_visits", buffered)
        note += " (with its buffer visits)" if buffered else ""
    buffers = bool(buffers)
    if hint is not None and not buffers and uses_buffers(problem, hint):
        ep, _ = hop_policy.rollouts(problem, checkpoint, buffers=False, deadline=settings.deadline())
        hint = ep.schedule
        note = ("hopnet without buffers (its own schedule uses buffers, which the model cannot express)"
                if hint is not None else f"dropped: the policy's schedule uses buffers and without them {ep.message}")
    metrics = {"hopnet_s": first_time, "hopnet_objective": first.objective, "buffers": buffers, "hint": note}
    remaining = settings.left()
    if remaining < handoff.EXACT_MIN_S:
        return handoff.without_solver(first, method=METHOD, stage="hopnet", t0=t0, left=remaining, metrics=metrics)
    second = cpsat.solve(problem, settings.stage(remaining, warm_start=hint), buffers=buffers, **options)
    return handoff.join(first, second, method=METHOD, stage="hopnet", t0=t0, first_time=first_time,
                        remaining=remaining, metrics=metrics)
