"""Method ``dqn``: a greedy rollout of the trained Q-network over the legal actions.

The rollout plays :class:`~robosched.learning.transport.env.TransportEnv`, i.e. the rule
dispatcher's core, so the schedule is valid by construction (``solve`` still validates
it). Masked actions are never taken. The rollout runs on one torch thread. Option
``checkpoint``: another trained file (read with ``torch.load(..., weights_only=True)``),
or ``fixed``: the shipped checkpoint of the paper's first regime, trained on the fixed
IFAC cell only (the default one is trained on generated ``ifac-random`` cells). An instance larger than the network's
padded sizes (see :mod:`.state`) is refused as bad input.
"""

from __future__ import annotations

import os
from typing import Any

import torch

from robosched.heuristics.common import heuristic_result
from robosched.heuristics.transport_dispatch import lower_bound
from robosched.learning.transport.network import load_model
from robosched.learning.transport.rollout import greedy
from robosched.problems import Schedule, TransportProblem
from robosched.result import Result
from robosched.settings import SolveSettings

METHOD = "dqn"


# registered in robosched.methods; the call is robosched.methods.registry.Method
def solve(
    problem: TransportProblem,
    settings: SolveSettings,
    *,
    checkpoint: str | os.PathLike[str] | None = None,
) -> Result:
    t0 = settings.started  # the checkpoint's load counts (torch's import does not: it comes with this module)
    net, _info = load_model(checkpoint)
    schedule, _makespan, message = rollout(net, problem, deadline=settings.deadline())
    return heuristic_result(problem, METHOD, schedule, t0, message=message, bound=lower_bound(problem))


def rollout(
    net: Any, problem: TransportProblem, buffers: bool = True, resume: tuple | None = None,
    deadline: float | None = None,
) -> tuple[Schedule | None, int | None, str]:
    """The greedy rollout on one torch thread (a small MLP per step: intra-op threads only
    add contention; see docs/studies/transport-dqn.md); ``buffers=False``: in the cell without its buffers;
    ``resume``: from an executed state; ``deadline``: stop there (see :func:`~.rollout.greedy`)."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return greedy(net, problem, buffers=buffers, resume=resume, deadline=deadline)
    finally:
        torch.set_num_threads(before)
