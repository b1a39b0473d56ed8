"""Method ``dqn+cpsat``: the DQN schedule at once, then CP-SAT with it as a complete hint.

Like ``dbgm+cpsat``: the policy answers in milliseconds; CP-SAT (the transport model,
its instance bound included) starts from that incumbent. The DQN may park jobs in
buffers, which the default CP-SAT model cannot express (buffer visits are off by
default). With buffer visits on, the DQN's schedule is a complete hint (with its values
fixed the model accepts it), but that model is slow and barely improves it, while the
default model from its own serial plan does much better (see
docs/studies/transport-dqn.md). So by default (``buffers=false``) a DQN
schedule that uses buffers is not the hint: the DQN rolls out once more with its buffer
actions masked and deadlock avoidance planned without buffers (:func:`no_buffer_hint`,
one more rollout of ~15 ms), and that schedule, which the default model can hold, is the
complete hint; should that rollout fail, CP-SAT starts from its serial plan. The DQN's own schedule stands unless CP-SAT beats
it. ``-O buffers=true`` switches buffer visits on and hints the complete DQN schedule.
``metrics["hint"]`` says which (``"dqn"``, ``"dqn without buffers ..."``, or
``"dropped: ..."``), ``metrics["buffers"]`` whether the model had buffer visits. The
trace has both stages on one clock (a ``dqn`` point, then CP-SAT's points); the time
limit covers both.
The result is never worse than the DQN's: should CP-SAT return nothing better in the
time left, the DQN schedule stands. If the DQN rollout fails, CP-SAT runs cold (with a
caller's ``warm_start`` if given).
"""

from __future__ import annotations

import os
import time
from typing import Any

from robosched.formulations.cpsat import transport as cpsat
from robosched.learning import handoff
from robosched.learning.transport import policy
from robosched.problems import Schedule, TransportProblem
from robosched.result import Result
from robosched.settings import SolveSettings

METHOD = "dqn+cpsat"


def uses_buffers(problem: TransportProblem, schedule: Schedule) -> bool:
    buffers = {b.id for b in problem.buffers}
    return any(m.destination in buffers for m in schedule.moves)


def no_buffer_hint(
    problem: TransportProblem, checkpoint: str | os.PathLike[str] | None, deadline: float | None = None,
) -> tuple[Schedule | None, str]:
    """(hint, note): the DQN's greedy rollout in the cell without its buffers, a schedule
    the default model can hold (None only if the rollout fails, which the core's deadlock
    avoidance rules out, or ``deadline`` passes)."""
    from robosched.learning.transport.network import load_model

    net, _ = load_model(checkpoint)
    schedule, _, why = policy.rollout(net, problem, buffers=False, deadline=deadline)
    if schedule is None:
        return None, f"dropped: the DQN schedule uses buffers (the model has none) and without them {why.split('rollout ')[-1]}"
    return schedule, "dqn without buffers (the DQN's own schedule uses buffers, which the model cannot express)"


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TransportProblem,
    settings: SolveSettings,
    *,
    checkpoint: str | os.PathLike[str] | None = None,
    **options: Any,
) -> Result:
    """DQN (option ``checkpoint``), then CP-SAT (the other options go to the cpsat method)
    with what is left of the limit (not started with less than
    :data:`~robosched.learning.handoff.EXACT_MIN_S`)."""
    t0 = settings.started
    first = policy.solve(problem, settings.stage(settings.time_limit), checkpoint=checkpoint)
    dqn_time = time.perf_counter() - t0
    hint = first.schedule if first.schedule is not None else settings.warm_start
    hint_note = "dqn" if first.schedule is not None else "warm_start" if settings.warm_start is not None else "none"
    buffers = bool(options.pop("buffers", False))
    if hint is not None and not buffers and uses_buffers(problem, hint):
        hint, hint_note = no_buffer_hint(problem, checkpoint, deadline=settings.deadline())
    metrics = {"dqn_s": dqn_time, "dqn_objective": first.objective, "buffers": buffers, "hint": hint_note}
    remaining = settings.left()
    if remaining < handoff.EXACT_MIN_S:
        return handoff.without_solver(first, method=METHOD, stage="dqn", t0=t0, left=remaining, metrics=metrics)
    second = cpsat.solve(
        problem, settings.stage(remaining, warm_start=hint), buffers=buffers,
        **options,
    )
    return handoff.join(
        first, second, method=METHOD, stage="dqn", t0=t0, first_time=dqn_time, remaining=remaining,
        metrics=metrics,
    )
